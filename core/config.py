"""The experiment config: robot, arena, task, simulation, evolution and dispatch in one model."""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from body.exceptions import GaitlabError
from evolution.config import EvolutionConfig
from sim.config import ArenaConfig, RobotConfig, SimConfig, TaskConfig

__all__ = [
    "EVALUATION_VERSION",
    "ConfigError",
    "DispatchConfig",
    "ExperimentConfig",
    "OverrideError",
    "OverrideProblem",
    "apply_overrides",
    "flatten_overrides",
    "parse_override",
]


# Part of every evaluation-cache key: bump it whenever the physics, the fitness or the
# target construction changes what a given pair scores, so stale results are never reused.
EVALUATION_VERSION = "gaitlab-eval-1"


class ConfigError(GaitlabError, ValueError):
    """An override names no field or gives a value the field can't take."""


class _Frozen(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class DispatchConfig(_Frozen):
    """How evaluations are cut into jobs and how long a job may take before it is redone.

    A job running far past its expected time (the median seconds per evaluation of the
    run's finished jobs × its evaluations × `backup_factor`, never less than
    `backup_floor`) is sent again under a new id, a backup task (Dean & Ghemawat 2004,
    MapReduce, section 3.6); the first result wins. Results are pure functions of the
    payload, so this changes nothing but the wait.
    """

    batch_size: int = Field(4, ge=1, le=1000, description="pair evaluations per job")
    job_timeout: float = Field(600.0, ge=5, le=86_400, description="s a job may run")
    max_attempts: int = Field(3, ge=1, le=20, description="tries before an evaluation fails")
    stale_seconds: float = Field(
        30.0, ge=1, le=86_400, description="a started job silent this long is presumed lost"
    )
    backup_tasks: int = Field(
        1, ge=0, le=5, description="backups a straggling job may get (0 turns them off)"
    )
    backup_factor: float = Field(
        4.0, ge=1.5, le=1000, description="times its expected time a job runs before a backup"
    )
    backup_floor: float = Field(
        10.0, ge=1, le=86_400, description="s any job may run before it counts as a straggler"
    )


class ExperimentConfig(_Frozen):
    """Everything that defines a run; with the seed it determines the run bit for bit."""

    name: str = Field("experiment", min_length=1, max_length=200)
    task_name: str = Field("crab-walk", min_length=1, max_length=64)
    seed: int = Field(1, ge=0, le=2**63 - 1)
    robot: RobotConfig = RobotConfig()
    arena: ArenaConfig = ArenaConfig()
    task: TaskConfig = TaskConfig()
    sim: SimConfig = SimConfig()
    evolution: EvolutionConfig = EvolutionConfig()
    dispatch: DispatchConfig = DispatchConfig()

    def run_fields(self, preset: str | None = None) -> dict[str, Any]:
        """The keyword arguments of db.queries.create_run for a run of this config."""
        return {
            "name": self.name,
            "preset": preset,
            "config": self.model_dump(mode="json"),
            "generations_total": self.evolution.generations,
        }


_EVOLUTION_KEYS = frozenset(EvolutionConfig.model_fields)
_TOP_KEYS = frozenset(ExperimentConfig.model_fields)


def parse_override(text: str) -> tuple[str, Any]:
    """`key.path=value` → (path, value); the value is JSON when it parses, else a string."""
    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ConfigError(f"override {text!r}: expected KEY=VALUE, e.g. programs.population=80")
    raw = raw.strip()
    try:
        value: Any = json.loads(raw)
    except json.JSONDecodeError:
        value = raw
    return key, value


def flatten_overrides(overrides: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """{dotted key: value} of nested overrides or a whole config (lists stay values)."""
    flat: dict[str, Any] = {}
    for key, value in overrides.items():
        path = f"{prefix}{key}"
        if isinstance(value, Mapping) and value:
            flat.update(flatten_overrides(value, f"{path}."))
        else:
            flat[path] = value
    return flat


def _resolve(path: str) -> list[str]:
    parts = path.split(".")
    # Shorthand: `programs.population` means `evolution.programs.population`.
    if parts[0] not in _TOP_KEYS and parts[0] in _EVOLUTION_KEYS:
        parts = ["evolution", *parts]
    return parts


@dataclass(frozen=True)
class OverrideProblem:
    """One override that the config refuses: which override (None: the config as a whole),
    what is wrong, and the kind of error (pydantic's type, or config_error)."""

    override: str | None
    message: str
    kind: str = "config_error"


class OverrideError(ConfigError):
    """Overrides the config refuses, each problem filed under the override that causes it."""

    def __init__(self, problems: list[OverrideProblem]) -> None:
        self.problems = tuple(problems)
        super().__init__("; ".join(p.message for p in self.problems))


def _place(data: dict[str, Any], path: str, parts: list[str], value: Any) -> str | None:
    """Set `value` at `parts` in `data`; the reason when the path names no field."""
    node: Any = data
    model: type[BaseModel] | None = ExperimentConfig
    for depth, part in enumerate(parts):
        fields = model.model_fields if model is not None else {}
        if part not in fields:
            known = ", ".join(sorted(fields))
            where = ".".join(parts[:depth]) or "the config"
            return f"override {path!r}: {where} has no field {part!r} ({known})"
        if depth == len(parts) - 1:
            node[part] = value
            return None
        node = node.setdefault(part, {})
        if not isinstance(node, dict):
            return f"override {path!r}: {part!r} is not a section"
        annotation = fields[part].annotation
        model = (
            annotation
            if isinstance(annotation, type) and issubclass(annotation, BaseModel)
            else None
        )
    return None


def _culprit(loc: tuple[int | str, ...], placed: Mapping[str, tuple[str, ...]]) -> str | None:
    """The override whose path is the nearest to an error's location (prefix either way)."""
    best: tuple[int, str] | None = None
    for key, parts in placed.items():
        n = min(len(parts), len(loc))
        if tuple(str(p) for p in loc[:n]) == parts[:n] and (best is None or n > best[0]):
            best = (n, key)
    return None if best is None else best[1]


def apply_overrides(base: Mapping[str, Any], overrides: Mapping[str, Any]) -> ExperimentConfig:
    """A config from a base dict and dotted (or nested) overrides, validated once, as a whole.

    Every refused override is reported, each under its own key (OverrideError.problems):
    a path that names no field, and each value the validation refuses.
    """
    data: dict[str, Any] = json.loads(json.dumps(dict(base)))
    problems: list[OverrideProblem] = []
    placed: dict[str, tuple[str, ...]] = {}
    for path, value in flatten_overrides(overrides).items():
        parts = _resolve(path)
        reason = _place(data, path, parts, value)
        if reason is None:
            placed[path] = tuple(parts)
        else:
            problems.append(OverrideProblem(path, reason))
    try:
        config = ExperimentConfig.model_validate(data)
    except ValidationError as error:
        for item in error.errors():
            where = ".".join(str(p) for p in item["loc"]) or "config"
            problems.append(
                OverrideProblem(
                    _culprit(item["loc"], placed), f"{where}: {item['msg']}", item["type"]
                )
            )
    if problems:
        raise OverrideError(problems)
    return config
