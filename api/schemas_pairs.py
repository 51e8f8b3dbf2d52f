"""Models of pairs and their measurements: generations, evaluations, champion, /evaluate."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any, Literal

from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Discriminator,
    Field,
    JsonValue,
    StringConstraints,
    Tag,
)

from api.overrides import Period, RobotKind, SimOverrides
from api.text import NoNulPattern, storable
from db.models import ArtifactStatus, EvaluationStatus, RunStatus
from evolution.config import GaitConfig
from sim.tasks import TASKS

__all__ = [
    "ArenaOut",
    "ChampionOut",
    "ChampionSide",
    "Comparison",
    "CompareRun",
    "ConfigRow",
    "RunSeries",
    "Spread",
    "EvaluateRequest",
    "EvaluateResult",
    "EvaluationOut",
    "EvaluationPage",
    "GenerationOut",
    "GenerationSeries",
    "LegName",
    "LegSync",
    "RENDER_PROBLEM",
    "RenderPending",
    "RenderState",
    "Trajectory",
]

LegName = Literal["FL", "FR", "BL", "BR"]
# A failed render is a 502 problem (RenderFailedProblem), never a RenderPending body; every
# other state of the video's artifact is one.
RENDER_PROBLEM = ArtifactStatus.FAILED
RenderState = Literal[tuple(s.value for s in ArtifactStatus if s is not RENDER_PROBLEM)]  # type: ignore[valid-type]
TaskName = Literal[tuple(TASKS)]  # type: ignore[valid-type]
# One segment program; a tree at the engine's limits (2000 nodes) prints well under this.
ProgramText = Annotated[
    str,
    StringConstraints(min_length=1, max_length=20_000),
    AfterValidator(storable),
    NoNulPattern(),
]
# evolution.sync's grammar: "dir:phase" per leg, dir + or -, phase a fraction or a decimal.
# A phase out of [0, 1) or a zero denominator matches and is refused by the parser (422).
_PHASE = r"(?:[0-9]+/[0-9]+|(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?)"
_SYNC_ITEM = rf" *[+-]:{_PHASE} *"
SYNC_PATTERN = rf"^{_SYNC_ITEM}(?:,{_SYNC_ITEM}){{3}}$"
SyncSpecText = Annotated[str, StringConstraints(min_length=7, max_length=200, pattern=SYNC_PATTERN)]

_SYNC_EXAMPLE = [
    {"leg": "FL", "reversed": False, "phase": 0.0},
    {"leg": "FR", "reversed": False, "phase": 0.5},
    {"leg": "BL", "reversed": True, "phase": 0.25},
    {"leg": "BR", "reversed": True, "phase": 0.75},
]


class LegSync(BaseModel):
    """One leg's synchronisation: direction and phase shift in [0, 1) (thesis 5.2)."""

    model_config = ConfigDict(extra="forbid")

    leg: LegName
    reversed: bool = Field(description="the leg runs its gait backwards")
    phase: float = Field(ge=0, lt=1, description="phase shift, in periods")


# -- generations and evaluations -----------------------------------------------------------
class GenerationOut(BaseModel):
    model_config = ConfigDict(from_attributes=True)

    generation: int = Field(description="0-based")
    best_f: float | None = Field(None, description="EA-f (programs) fitness, lower is better")
    mean_f: float | None = None
    worst_f: float | None = None
    best_s: float | None = Field(None, description="EA-s (sync) fitness")
    mean_s: float | None = None
    worst_s: float | None = None
    # mean_s/worst_s average in the orphans' penalised fitness (remembered best + 1000):
    # these leave them out, computed from the generation's stored populations.
    mean_s_linked: float | None = Field(
        None, description="EA-s mean over the genomes an EA-f individual links to (no orphans)"
    )
    worst_s_linked: float | None = Field(None, description="EA-s worst over the linked genomes")
    orphans_s: int | None = Field(None, description="EA-s genomes no EA-f individual links to")
    tree_size_mean: float | None = Field(None, description="mean nodes per segment tree")
    evaluations: int
    cache_hits: int
    seconds: float = Field(description="wall time of the generation, s")
    created_at: datetime
    stats: dict[str, float | int | None] = Field(description="every statistic of the engine")


class GenerationSeries(BaseModel):
    run_id: int
    since: int | None = Field(description="the `since` asked for; rows are numbered above it")
    items: list[GenerationOut]
    last_generation: int | None = Field(description="the newest row returned; poll with it")


class EvaluationOut(BaseModel):
    id: str
    generation: int
    request_id: str
    status: EvaluationStatus
    cached: bool
    fitness: float | None = None
    attempts: int
    worker: str | None = None
    error: str | None = None
    seconds: float | None = None
    enqueued_at: datetime | None = None
    finished_at: datetime | None = None
    programs: list[str]
    function_set: str
    sync: list[LegSync]
    result: dict[str, JsonValue] | None = Field(None, description="measurements (no trajectory)")


class EvaluationPage(BaseModel):
    items: list[EvaluationOut]
    total: int
    offset: int
    limit: int


# -- the champion --------------------------------------------------------------------------
class ChampionOut(BaseModel):
    run_id: int
    generation: int = Field(description="the EA-f generation it was found in")
    fitness: float = Field(description="lower is better")
    function_set: str
    programs: list[str] = Field(description="one LISP s-expression per leg segment")
    sync: list[LegSync]
    sync_spec: str = Field(description='the same as "dir:phase" text, legs FL,FR,BL,BR')
    representation: str | None = Field(None, description="EA-s genome: rational or binary")
    terms: dict[str, float] = Field(description="the fitness modifiers, each on its own")
    status: str | None = Field(None, description="ok, or unstable")
    distance: float | None = Field(None, description="covered along the course, m")
    distance_straight: float | None = Field(None, description="start to end on the floor, m")
    mean_height: float | None = None
    flipped: bool | None = None
    updated_at: datetime

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "run_id": 7,
                    "generation": 11,
                    "fitness": 1.84,
                    "function_set": "gaitlab-1",
                    "programs": ["(sin x)", "(* 0.5 (cos x))", "(- x 1.0)"],
                    "sync": _SYNC_EXAMPLE,
                    "sync_spec": "+:0,+:1/2,-:1/4,-:3/4",
                    "representation": "rational",
                    "terms": {"distance": 1.7, "posture": 0.14},
                    "status": "ok",
                    "distance": 1.2,
                    "distance_straight": 1.25,
                    "mean_height": 0.12,
                    "flipped": False,
                    "updated_at": "2026-03-01T10:05:20Z",
                }
            ]
        }
    )


class ArenaOut(BaseModel):
    """The desk of the run's config: walls with their inner faces at ±half_size."""

    half_size: float = Field(description="m from the centre to a wall's inner face")
    wall_height: float = Field(description="m; 0: no walls")
    wall_thickness: float = Field(description="m")


class Trajectory(BaseModel):
    run_id: int
    columns: list[str] = Field(description="of each point: t (s), x, y, z (m)")
    points: list[list[float]] = Field(description="the centre block, sampled")
    distance: list[list[float]] = Field(description="[t, m from the start on the floor]")
    tip_points: list[list[float]] = Field(description="[t, x, y, z per active tip], if any")
    episode_seconds: float | None = Field(None, description="the run's sim.duration, s")
    arena: ArenaOut | None = Field(None, description="the run's arena")
    target: list[float] | None = Field(
        None, description="[x, y] of a walk task's target in the world, m (as `eval --plot`)"
    )


# -- POST /evaluate --------------------------------------------------------------------------
def _sync_form(value: Any) -> str:
    return "sync-text" if isinstance(value, str) else "sync-legs"


# Text, or anything else read as the list: errors then speak of one form, not of both.
SyncInput = Annotated[
    Annotated[SyncSpecText, Tag("sync-text")]
    | Annotated[Annotated[list[LegSync], Field(min_length=4, max_length=4)], Tag("sync-legs")],
    Discriminator(_sync_form),
]


class EvaluateRequest(BaseModel):
    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={
            "examples": [
                {
                    "programs": ["(sin x)", "(* 0.5 (cos x))", "(- x 1.0)"],
                    "sync": "+:0,+:1/2,-:1/4,-:3/4",
                    "task": "crab-walk",
                    "sim": {"duration": 2.0},
                },
                {
                    "programs": ["(sin x)", "(cos x)", "x"],
                    "sync": _SYNC_EXAMPLE,
                    "robot": "lizard",
                    "task": "lizard-walk",
                },
            ]
        },
    )

    programs: list[ProgramText] = Field(
        min_length=1, max_length=3, description="LISP, one s-expression per leg segment"
    )
    function_set: Annotated[
        str,
        StringConstraints(min_length=1, max_length=64),
        AfterValidator(storable),
        NoNulPattern(),
    ] = "gaitlab-1"
    sync: SyncInput = Field(
        description='"dir:phase" per leg (FL,FR,BL,BR), e.g. "+:0,+:1/2,-:1/4,-:3/4", '
        "or a list of 4 {leg, reversed, phase}"
    )
    task: TaskName = Field("crab-walk", description="task preset")
    robot: RobotKind | None = Field(None, description="default: the task's")  # type: ignore[valid-type]
    period: Period = Field(  # type: ignore[valid-type]
        GaitConfig.model_fields["period"].default, description="gait period T, s"
    )
    sim: SimOverrides = Field(default_factory=SimOverrides)  # type: ignore[valid-type]


class EvaluateResult(BaseModel):
    status: str = Field(description="ok, or unstable (with a reason)")
    fitness: float
    terms: dict[str, float]
    distance: float
    distance_straight: float
    mean_height: float
    flipped: bool
    reason: str | None = None
    task: str
    robot: str
    steps: int
    best_time: float
    jump_shift: float
    trajectory: list[list[float]]
    tip_trajectory: list[list[float]]
    programs: list[str] = Field(description="the programs as parsed, in canonical form")
    sync: list[LegSync]
    cached: bool = Field(description="served from the shared evaluation cache")
    seconds: float | None = Field(None, description="simulator wall time, s")
    worker: str | None = None
    backend: Literal["rq", "local"]


class RenderPending(BaseModel):
    """Where the champion's video stands: `rendering` (202; GET it again after `retry_after`
    s) or `ready` (GET it)."""

    status: RenderState = ArtifactStatus.RENDERING.value
    detail: str
    retry_after: int | None = Field(None, ge=1, description="s, while rendering")


# -- comparing runs ------------------------------------------------------------------------
class CompareRun(BaseModel):
    id: int
    name: str
    preset: str | None = None
    seed: int
    status: RunStatus
    generation: int
    generations_total: int


class RunSeries(BaseModel):
    """One run's statistics per generation, with the evaluations summed so far (the other
    x axis)."""

    run_id: int
    generation: list[int]
    evaluations_cumulative: list[int]
    best_f: list[float | None]
    mean_f: list[float | None]
    tree_size_mean: list[float | None]
    evaluations: list[int]


class Spread(BaseModel):
    """The runs' values at each x: their mean, min, max and standard deviation (over the
    runs that reached x; `n` of them)."""

    x: list[float]
    n: list[int]
    mean: dict[str, list[float | None]]
    sd: dict[str, list[float | None]]
    min: dict[str, list[float | None]]
    max: dict[str, list[float | None]]


class ConfigRow(BaseModel):
    key: str = Field(description="a dotted config path, e.g. evolution.programs.population")
    values: list[Any] = Field(description="its value in each run, in the order of `runs`")
    differs: bool


class ChampionSide(BaseModel):
    run_id: int
    generation: int
    fitness: float | None = None
    terms: dict[str, float]
    distance: float | None = None
    mean_height: float | None = None
    video: bool = Field(description="a rendered MP4 of this champion is stored")


class Comparison(BaseModel):
    runs: list[CompareRun]
    series: list[RunSeries]
    by_generation: Spread = Field(description="x: generation")
    by_evaluations: Spread = Field(
        description="x: evaluations so far; each run's value is its last generation's at x"
    )
    differing: list[str] = Field(description="the dotted config keys whose values differ")
    config: list[ConfigRow]
    champions: list[ChampionSide | None] = Field(description="null: no champion yet")
