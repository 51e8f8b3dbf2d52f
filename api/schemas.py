"""Request and response models of runs, presets, the fleet and health (errors: api.problems)."""

from __future__ import annotations

import json
from datetime import datetime
from typing import Annotated, Any, Literal

from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Discriminator,
    Field,
    JsonValue,
    StringConstraints,
    Tag,
)
from pydantic_core import PydanticCustomError

from api.overrides import config_field
from api.problems import errors
from api.text import StorableJson, StoredText, storable
from core.config import ExperimentConfig
from core.presets import PRESETS
from db.models import RunStatus

__all__ = [
    "CheckOut",
    "FailedJobOut",
    "FleetOut",
    "HealthOut",
    "PresetDetail",
    "PresetName",
    "PresetSummary",
    "RunCreate",
    "RunFromConfig",
    "RunFromPreset",
    "RunDetail",
    "RunList",
    "RunSummary",
    "RunUpdate",
    "RunsDeleted",
    "RunsDelete",
    "Tag",
    "UNION_TAGS",
    "StatusChange",
    "Timings",
    "WorkerOut",
    "errors",
]

PresetName = Literal[tuple(PRESETS)]  # type: ignore[valid-type]
OverrideKey = Annotated[
    str, StringConstraints(min_length=1, max_length=200, pattern=r"^[A-Za-z_][A-Za-z0-9_.]*$")
]


def _json_int(value: Any) -> Any:
    if isinstance(value, bool | str):
        raise PydanticCustomError("int_type", "Input should be a valid integer")
    return value


# An integer as JSON Schema has it: 7 or 7.0, never true or "7" (which lax pydantic takes).
JsonInt = Annotated[int, BeforeValidator(_json_int)]


# The config's own seed field, bounds and all, read as JsonInt reads.
Seed = Annotated[config_field(ExperimentConfig, "seed"), BeforeValidator(_json_int)]


class _In(BaseModel):
    model_config = ConfigDict(extra="forbid")


class _Out(BaseModel):
    model_config = ConfigDict(from_attributes=True)


# -- runs --------------------------------------------------------------------------------
class _RunOptions(_In):
    overrides: dict[OverrideKey, StorableJson] = Field(
        default_factory=dict,
        max_length=100,
        description="dotted paths to values, applied to the config or the preset; "
        "programs.*, sync.*, coevolution.*, gait.* and generations mean evolution.*",
    )
    seed: Seed | None = Field(None, description="overrides the config's seed")  # type: ignore[valid-type]
    name: StoredText | None = Field(None, min_length=1, max_length=200)


class RunFromPreset(_RunOptions):
    """A new run from a preset with dotted overrides (as `gaitlab run --set`)."""

    preset: PresetName = Field(description="the preset to start from")

    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={
            "examples": [
                {
                    "preset": "crab-walk",
                    "overrides": {"programs.population": 80, "generations": 30},
                    "seed": 7,
                    "name": "crab, small",
                },
                {"preset": "demo"},
            ]
        },
    )


def _integral(value: Any) -> Any:
    if isinstance(value, float) and value.is_integer():
        return int(value)  # JSON Schema's integer: 7.0 is one
    if isinstance(value, dict):
        return {k: _integral(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_integral(v) for v in value]
    return value


def _strict_config(value: Any) -> Any:
    """A config from JSON read by JSON Schema's types: `false` is no integer and "7" no
    number (pydantic's lax mode, which the rest of the system uses on configs it wrote
    itself, would take both), while 7.0 is the integer 7."""
    if isinstance(value, dict):
        text = json.dumps(_integral(value))
        return ExperimentConfig.model_validate_json(text, strict=True)
    return value


class RunFromConfig(_RunOptions):
    """A new run from a whole experiment config (GET /presets/{name} gives one to edit)."""

    config: Annotated[
        ExperimentConfig, BeforeValidator(_strict_config), BeforeValidator(storable)
    ] = Field(description="the whole experiment config")


def _run_source(value: Any) -> str:
    has_config = "config" in value if isinstance(value, dict) else hasattr(value, "config")
    return "from-config" if has_config else "from-preset"


# A body with "config" is a RunFromConfig, anything else a RunFromPreset: errors then
# speak of one model, not of every member of the union.
RunCreate = Annotated[
    Annotated[RunFromPreset, Tag("from-preset")] | Annotated[RunFromConfig, Tag("from-config")],
    Discriminator(_run_source),
    Field(description="a preset with overrides, or a whole config"),
]
UNION_TAGS = frozenset({"from-preset", "from-config"})


Tag = Annotated[
    str,
    StringConstraints(min_length=1, max_length=40, pattern=r"^[A-Za-z0-9_.:+-]+$"),
    Field(description="a short label: letters, digits and _ . : + -", examples=["seeds"]),
]


class RunUpdate(_In):
    """The run's labels: what is given is replaced, what is left out stays."""

    tags: list[Tag] | None = Field(
        None, max_length=20, description="the run's tags (replaces them; repeats dropped)"
    )
    note: StoredText | None = Field(
        None, max_length=4000, description="free text; null removes the note"
    )

    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={"examples": [{"tags": ["seeds", "crab"], "note": "the baseline"}]},
    )


class RunsDelete(_In):
    ids: list[Annotated[int, Field(ge=1, le=2**31 - 1)]] = Field(
        min_length=1, max_length=1000, description="the runs to delete"
    )


class RunsDeleted(BaseModel):
    deleted: list[int] = Field(description="the runs removed, with all they owned")
    running: list[int] = Field(description="refused: running (pause or cancel them first)")
    missing: list[int] = Field(description="ids that name no run")


class StatusChange(_In):
    reason: StoredText | None = Field(None, max_length=500, description="kept in the run's reason")


class Timings(BaseModel):
    created_at: datetime
    started_at: datetime | None = None
    finished_at: datetime | None = None
    updated_at: datetime | None = None
    duration_seconds: float | None = Field(
        None, description="started to finished (or to now while it runs), s"
    )
    driving_seconds: float = Field(
        0.0, description="wall time of the committed generations (what a coordinator spent), s"
    )


class RunSummary(BaseModel):
    id: int
    name: str
    preset: str | None = None
    status: RunStatus
    reason: str | None = None
    seed: int
    generation: int = Field(description="generations completed")
    generations_total: int
    evaluations_budget: int | None = Field(
        None,
        description="evolution.max_evaluations: the run ends at the first generation end at "
        "or past this many evaluations, usually long before generations_total",
    )
    best_fitness: float | None = Field(None, description="lower is better")
    evaluations_done: int = Field(description="pair evaluations, cache hits included")
    cache_hits: int
    eval_seconds: float = Field(description="simulator time summed over the evaluations, s")
    evaluations_per_second: float | None = Field(
        None, description="evaluations_done / driving_seconds (cache hits included)"
    )
    simulated_per_second: float | None = Field(
        None,
        description="(evaluations_done - cache_hits) / driving_seconds: evaluations actually "
        "simulated per second",
    )
    timings: Timings
    tags: list[str] = Field(default_factory=list)
    note: str | None = None

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "id": 7,
                    "name": "crab, small",
                    "preset": "crab-walk",
                    "status": "running",
                    "reason": None,
                    "seed": 7,
                    "generation": 12,
                    "generations_total": 30,
                    "best_fitness": 1.84,
                    "evaluations_done": 1056,
                    "cache_hits": 40,
                    "eval_seconds": 3200.5,
                    "evaluations_per_second": 3.3,
                    "simulated_per_second": 3.2,
                    "timings": {
                        "created_at": "2026-03-01T10:00:00Z",
                        "started_at": "2026-03-01T10:00:02Z",
                        "finished_at": None,
                        "updated_at": "2026-03-01T10:05:20Z",
                        "duration_seconds": 318.0,
                        "driving_seconds": 318.0,
                    },
                    "tags": ["seeds"],
                    "note": None,
                }
            ]
        }
    )


class RunDetail(RunSummary):
    config: ExperimentConfig
    lease_owner: str | None = Field(None, description="the coordinator driving it, if any")


class RunList(BaseModel):
    items: list[RunSummary]
    total: int = Field(description="runs matching the filter")
    offset: int
    limit: int


# -- presets -----------------------------------------------------------------------------
class PresetSummary(BaseModel):
    name: str
    summary: str
    task_name: str
    robot: str
    generations: int
    programs_population: int
    sync_population: int
    sync_enabled: bool
    settings: dict[str, JsonValue] = Field(description="the overrides the preset applies")

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "name": "demo",
                    "summary": "crab-walk shrunk to finish in minutes on a laptop.",
                    "task_name": "crab-walk",
                    "robot": "crab",
                    "generations": 8,
                    "programs_population": 24,
                    "sync_population": 8,
                    "sync_enabled": True,
                    "settings": {"programs.population": 24, "generations": 8},
                }
            ]
        }
    )


class PresetDetail(PresetSummary):
    config: ExperimentConfig


# -- fleet and health -----------------------------------------------------------------------
class WorkerOut(BaseModel):
    name: str
    state: str = Field(description="RQ worker state: idle, busy, suspended, ...")
    current_job: str | None = None
    successful_jobs: int = Field(description="RQ's count of jobs (each a batch of evaluations)")
    failed_jobs: int
    evaluations_done: int = Field(
        description="pair evaluations recorded in the database under this worker's name"
    )
    working_seconds: float
    hostname: str | None = None
    pid: int | None = None
    queues: list[str]
    last_heartbeat: datetime | None = None
    birth: datetime | None = None


class FailedJobOut(BaseModel):
    id: str
    description: str | None = None
    error: str | None = Field(None, description="the last line of the job's traceback")
    ended_at: datetime | None = None


class FleetOut(BaseModel):
    backend: Literal["rq", "local"]
    queue: str
    message: str | None = None
    queue_depth: int = Field(description="jobs waiting on the queue")
    started_jobs: int = Field(description="jobs being worked on")
    workers: list[WorkerOut]
    failed_count: int
    failed_jobs: list[FailedJobOut] = Field(description="the newest failed jobs (at most 20)")

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "backend": "local",
                    "queue": "gaitlab",
                    "message": "REDIS_URL is not set: each coordinator evaluates in its own "
                    "process pool; there are no workers to list",
                    "queue_depth": 0,
                    "started_jobs": 0,
                    "workers": [],
                    "failed_count": 0,
                    "failed_jobs": [],
                }
            ]
        }
    )


class CheckOut(BaseModel):
    ok: bool
    configured: bool = True
    detail: str | None = None


class HealthOut(BaseModel):
    status: Literal["ok", "failing"]
    database: CheckOut
    redis: CheckOut

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "status": "ok",
                    "database": {"ok": True, "configured": True, "detail": "sqlite"},
                    "redis": {"ok": True, "configured": False, "detail": "REDIS_URL not set"},
                }
            ]
        }
    )
