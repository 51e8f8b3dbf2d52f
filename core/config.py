"""The experiment config: robot, arena, task, simulation, evolution and dispatch in one model."""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

from pydantic import BaseModel, ConfigDict, Field

from evolution.config import EvolutionConfig
from sim.config import ArenaConfig, RobotConfig, SimConfig, TaskConfig

__all__ = [
    "EVALUATION_VERSION",
    "ConfigError",
    "DispatchConfig",
    "ExperimentConfig",
    "apply_overrides",
    "parse_override",
]


# Part of every evaluation-cache key: bump it whenever the physics, the fitness or the
# target construction changes what a given pair scores, so stale results are never reused.
EVALUATION_VERSION = "gaitlab-eval-1"


class ConfigError(ValueError):
    """An override names no field or gives a value the field can't take."""


class _Frozen(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class DispatchConfig(_Frozen):
    """How evaluations are cut into jobs and how long a job may take before it is redone."""

    batch_size: int = Field(4, ge=1, le=1000, description="pair evaluations per job")
    job_timeout: float = Field(600.0, ge=5, le=86_400, description="s a job may run")
    max_attempts: int = Field(3, ge=1, le=20, description="tries before an evaluation fails")
    stale_seconds: float = Field(
        30.0, ge=1, le=86_400, description="a started job silent this long is presumed lost"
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
            "seed": self.seed,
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


def _flatten(overrides: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    flat: dict[str, Any] = {}
    for key, value in overrides.items():
        path = f"{prefix}{key}"
        if isinstance(value, Mapping) and value:
            flat.update(_flatten(value, f"{path}."))
        else:
            flat[path] = value
    return flat


def _resolve(path: str) -> list[str]:
    parts = path.split(".")
    # Shorthand: `programs.population` means `evolution.programs.population`.
    if parts[0] not in _TOP_KEYS and parts[0] in _EVOLUTION_KEYS:
        parts = ["evolution", *parts]
    return parts


def apply_overrides(base: Mapping[str, Any], overrides: Mapping[str, Any]) -> ExperimentConfig:
    """A config from a base dict and dotted (or nested) overrides, validated as a whole."""
    data: dict[str, Any] = json.loads(json.dumps(dict(base)))
    for path, value in _flatten(overrides).items():
        parts = _resolve(path)
        node: Any = data
        model: type[BaseModel] | None = ExperimentConfig
        for depth, part in enumerate(parts):
            fields = model.model_fields if model is not None else {}
            if part not in fields:
                known = ", ".join(sorted(fields))
                where = ".".join(parts[:depth]) or "the config"
                raise ConfigError(f"override {path!r}: {where} has no field {part!r} ({known})")
            annotation = fields[part].annotation
            last = depth == len(parts) - 1
            if last:
                node[part] = value
            else:
                node = node.setdefault(part, {})
                if not isinstance(node, dict):
                    raise ConfigError(f"override {path!r}: {part!r} is not a section")
                model = (
                    annotation
                    if isinstance(annotation, type) and issubclass(annotation, BaseModel)
                    else None
                )
    return ExperimentConfig.model_validate(data)
