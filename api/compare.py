"""GET /compare: several runs (or one experiment's seeds) side by side, with their spread."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Annotated, Any

from fastapi import APIRouter, Query

from api.deps import SessionDep
from api.exceptions import NotFound
from api.schemas import errors
from api.schemas_pairs import (
    ChampionSide,
    CompareRun,
    Comparison,
    ConfigRow,
    RunSeries,
    Spread,
)
from api.videos import KIND as VIDEO_KIND
from core.config import flatten_overrides
from db import queries
from db.models import ArtifactStatus, Run

__all__ = ["METRICS", "config_rows", "router", "spread", "step_at"]

router = APIRouter(tags=["runs"])

METRICS = ("best_f", "mean_f", "tree_size_mean", "evaluations")
MAX_RUNS = 20
GRID = 100  # points of the evaluations axis
# Keys that name a run rather than configure it: an experiment is the rest.
_IDENTITY = frozenset({"seed", "name"})


def config_rows(configs: Sequence[Mapping[str, Any]]) -> list[ConfigRow]:
    """Every dotted key of the configs with each run's value; differs when they are not
    all equal (a key missing from one run differs too)."""
    flats = [flatten_overrides(c) for c in configs]
    keys = sorted(set().union(*flats)) if flats else []
    rows = []
    for key in keys:
        values = [f.get(key) for f in flats]
        rows.append(ConfigRow(key=key, values=values, differs=any(v != values[0] for v in values)))
    return rows


def step_at(xs: Sequence[float], ys: Sequence[float | None], x: float) -> float | None:
    """A per-generation curve's value at `x`: the last point at or before it (None before)."""
    value = None
    for xi, yi in zip(xs, ys, strict=True):
        if xi > x:
            break
        value = yi
    return value


def _stats(values: Sequence[float | None]) -> tuple[float | None, ...]:
    present = [v for v in values if v is not None and math.isfinite(v)]
    if not present:
        return None, None, None, None
    mean = sum(present) / len(present)
    sd = math.sqrt(sum((v - mean) ** 2 for v in present) / len(present))
    return mean, sd, min(present), max(present)


def spread(xs: Sequence[float], columns: Sequence[Mapping[str, Sequence[float | None]]]) -> Spread:
    """The mean, sd (population), min and max over runs at each x; `columns[i][metric]` is
    run i's value at each x (None where it has none)."""
    out: dict[str, dict[str, list[float | None]]] = {k: {} for k in ("mean", "sd", "min", "max")}
    counts = [
        sum(1 for c in columns if c[METRICS[0]][i] is not None or c[METRICS[-1]][i] is not None)
        for i in range(len(xs))
    ]
    for metric in METRICS:
        for name in out:
            out[name][metric] = []
        for i in range(len(xs)):
            for name, value in zip(
                ("mean", "sd", "min", "max"), _stats([c[metric][i] for c in columns]), strict=True
            ):
                out[name][metric].append(value)
    return Spread(x=list(xs), n=counts, **out)


def _series(session: Any, run: Run) -> RunSeries:
    from api.views import generation_out

    rows = [generation_out(r) for r in queries.generations_since(session=session, run_id=run.id)]
    total, cumulative = 0, []
    for row in rows:
        total += row.evaluations
        cumulative.append(total)
    return RunSeries(
        run_id=run.id,
        generation=[r.generation for r in rows],
        evaluations_cumulative=cumulative,
        best_f=[r.best_f for r in rows],
        mean_f=[r.mean_f for r in rows],
        tree_size_mean=[r.tree_size_mean for r in rows],
        evaluations=[r.evaluations for r in rows],
    )


def _by_generation(series: Sequence[RunSeries]) -> Spread:
    xs = sorted(set().union(*(s.generation for s in series))) if series else []
    columns = []
    for s in series:
        at = dict(zip(s.generation, range(len(s.generation)), strict=True))
        columns.append(
            {
                m: [getattr(s, m)[at[x]] if x in at else None for x in xs]  # type: ignore[misc]
                for m in METRICS
            }
        )
    return spread([float(x) for x in xs], columns)


def _by_evaluations(series: Sequence[RunSeries]) -> Spread:
    reached = [s for s in series if s.evaluations_cumulative]
    if not reached:
        return spread([], [])
    low = min(s.evaluations_cumulative[0] for s in reached)
    top = min(s.evaluations_cumulative[-1] for s in reached)  # every run gets that far
    top = max(top, low)
    steps = max(min(GRID, int(top - low) + 1), 1)
    xs = [low + (top - low) * i / max(steps - 1, 1) for i in range(steps)]
    columns = [
        {m: [step_at(s.evaluations_cumulative, getattr(s, m), x) for x in xs] for m in METRICS}
        for s in reached
    ]
    return spread(xs, columns)


def _champion(session: Any, run_id: int) -> ChampionSide | None:
    from api.views import champion_out

    champion = queries.get_champion(session=session, run_id=run_id)
    if champion is None:
        return None
    out = champion_out(champion)
    video = queries.get_artifact(session=session, run_id=run_id, kind=VIDEO_KIND)
    rendered = (
        video is not None
        and video.status == ArtifactStatus.READY
        and video.updated_at >= champion.updated_at
    )
    return ChampionSide(
        run_id=run_id,
        generation=out.generation,
        fitness=out.fitness,
        terms=out.terms,
        distance=out.distance,
        mean_height=out.mean_height,
        video=rendered,
    )


def _experiment(session: Any, run_id: int) -> list[Run]:
    """The run and every other with its preset and its config but for seed and name."""
    base = queries.get_run(session=session, run_id=run_id)
    if base is None:
        raise NotFound(f"no run {run_id}")
    wanted = {k: v for k, v in base.config.items() if k not in _IDENTITY}
    found = []
    for run in queries.list_runs(session=session, limit=1000):
        same = {k: v for k, v in run.config.items() if k not in _IDENTITY} == wanted
        if same and run.preset == base.preset:
            found.append(run)
    return sorted(found, key=lambda r: r.id)[:MAX_RUNS]


RunIds = Annotated[
    str | None,
    Query(
        pattern=r"^[0-9]{1,9}(,[0-9]{1,9}){0,19}$",
        max_length=200,
        description=f"run ids, comma-separated (at most {MAX_RUNS})",
        examples=["1,2,3"],
    ),
]


@router.get(
    "/compare",
    response_model=Comparison,
    responses=errors(404),
    summary="Compare runs",
)
def compare_runs(
    session: SessionDep,
    runs: RunIds = None,
    experiment: Annotated[
        int | None,
        Query(
            ge=1,
            le=2**31 - 1,
            description="a run: compare it with every run of the same "
            "preset and config but for the seed and the name",
        ),
    ] = None,
) -> Comparison:
    """Several runs side by side (`runs`, the runs of `experiment`, or both; none gives an
    empty comparison): each one's series per generation (and per evaluations
    so far), their mean, sd, min and max at each generation and along the evaluations,
    their configs key by key with what differs, and their champions."""
    picked = _experiment(session, experiment) if experiment is not None else []
    for run_id in dict.fromkeys(int(v) for v in (runs or "").split(",") if v):
        if any(r.id == run_id for r in picked):
            continue
        run = queries.get_run(session=session, run_id=run_id)
        if run is None:
            raise NotFound(f"no run {run_id}")
        picked.append(run)
    picked = picked[:MAX_RUNS]
    series = [_series(session, run) for run in picked]
    rows = config_rows([run.config for run in picked])
    return Comparison(
        runs=[
            CompareRun(
                id=r.id,
                name=r.name,
                preset=r.preset,
                seed=r.seed,
                status=r.status,
                generation=r.generation,
                generations_total=r.generations_total,
            )
            for r in picked
        ],
        series=series,
        by_generation=_by_generation(series),
        by_evaluations=_by_evaluations(series),
        differing=[row.key for row in rows if row.differs],
        config=rows,
        champions=[_champion(session, r.id) for r in picked],
    )
