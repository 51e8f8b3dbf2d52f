"""Database rows turned into response models (the one place that knows both shapes)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from datetime import datetime
from typing import Any

from api.schemas import RunDetail, RunSummary, Timings
from api.schemas_pairs import ChampionOut, EvaluationOut, GenerationOut, LegSync
from body.legs import LEG_NAMES
from db.models import Champion, Evaluation, Generation, Run, utcnow

__all__ = [
    "champion_out",
    "evaluation_out",
    "generation_out",
    "leg_sync",
    "run_detail",
    "run_summary",
]


def _finite(value: Any) -> float | None:
    if value is None:
        return None
    number = float(value)
    return number if math.isfinite(number) else None


def _seconds(start: datetime | None, end: datetime | None) -> float | None:
    if start is None:
        return None
    return max(((end or utcnow()) - start).total_seconds(), 0.0)


def _summary_fields(run: Run, driving: float) -> dict[str, Any]:
    end = run.finished_at
    if end is None and run.status != "running":
        end = run.updated_at  # paused or queued again: the clock stopped there
    return {
        "id": run.id,
        "name": run.name,
        "preset": run.preset,
        "status": run.status,
        "reason": run.reason,
        "seed": run.seed,
        "generation": run.generation,
        "generations_total": run.generations_total,
        "evaluations_budget": run.evaluations_budget,
        "best_fitness": _finite(run.best_fitness),
        "evaluations_done": run.evaluations_done,
        "cache_hits": run.cache_hits,
        "eval_seconds": float(run.eval_seconds or 0.0),
        "evaluations_per_second": (run.evaluations_done / driving) if driving > 0 else None,
        # A cache hit costs no simulation: counted in, one run showed 1,409 evaluations/s.
        "simulated_per_second": (
            (run.evaluations_done - run.cache_hits) / driving if driving > 0 else None
        ),
        "timings": Timings(
            created_at=run.created_at,
            started_at=run.started_at,
            finished_at=run.finished_at,
            updated_at=run.updated_at,
            duration_seconds=_seconds(run.started_at, end),
            driving_seconds=driving,
        ),
        "tags": [str(t) for t in (run.tags or [])],
        "note": run.note,
    }


def run_summary(run: Run, driving: float = 0.0) -> RunSummary:
    return RunSummary(**_summary_fields(run, driving))


def run_detail(run: Run, driving: float = 0.0) -> RunDetail:
    return RunDetail(
        **_summary_fields(run, driving), config=run.config, lease_owner=run.lease_owner
    )


def leg_sync(reversed_: Sequence[Any], phases: Sequence[Any]) -> list[LegSync]:
    return [
        LegSync(leg=leg, reversed=bool(r), phase=float(p))  # type: ignore[arg-type]
        for leg, r, p in zip(LEG_NAMES, reversed_, phases, strict=False)
    ]


def champion_out(champion: Champion) -> ChampionOut:
    from evolution.records import Pair

    sync = champion.sync or {}
    pair = Pair.from_champion(champion)
    reversed_, phases = list(pair.reversed), list(pair.phases)
    result: Mapping[str, Any] = champion.result or {}
    terms = {str(k): float(v) for k, v in (result.get("terms") or {}).items()}
    flipped = result.get("flipped")
    return ChampionOut(
        run_id=champion.run_id,
        generation=champion.generation,
        fitness=champion.fitness,
        function_set=champion.function_set,
        programs=list(champion.programs),
        sync=leg_sync(reversed_, phases),
        sync_spec=str(sync.get("spec") or pair.sync_spec),
        representation=sync.get("representation"),
        terms=terms,
        status=result.get("status"),
        distance=_finite(result.get("distance")),
        distance_straight=_finite(result.get("distance_straight")),
        mean_height=_finite(result.get("mean_height")),
        flipped=None if flipped is None else bool(flipped),
        updated_at=champion.updated_at,
    )


def _linked_s(
    row: Generation, stats: Mapping[str, Any], linked: tuple[float, float] | None
) -> tuple[int | None, float | None, float | None]:
    """(orphans, mean, worst) of EA-s without its orphans: from the stored populations, or,
    with none stored, the whole-population values when the engine counted no orphan."""
    orphans = stats.get("s_orphans")
    orphans = int(orphans) if isinstance(orphans, int | float) else None
    if linked is not None:
        return orphans, _finite(linked[0]), _finite(linked[1])
    if orphans == 0:
        return 0, _finite(row.mean_s), _finite(row.worst_s)
    return orphans, None, None  # not knowable: better a gap than the penalty's average


def generation_out(row: Generation, linked: tuple[float, float] | None = None) -> GenerationOut:
    """`linked`: (mean, worst) of the EA-s genomes linked in this generation
    (api.queries.linked_sync_stats), if its populations are stored."""
    stats = {
        str(k): (v if isinstance(v, int) and not isinstance(v, bool) else _finite(v))
        for k, v in (row.stats or {}).items()
        if isinstance(v, int | float) or v is None
    }
    orphans, mean_linked, worst_linked = _linked_s(row, stats, linked)
    return GenerationOut(
        generation=row.generation,
        best_f=_finite(row.best_f),
        mean_f=_finite(row.mean_f),
        worst_f=_finite(row.worst_f),
        best_s=_finite(row.best_s),
        mean_s=_finite(row.mean_s),
        worst_s=_finite(row.worst_s),
        mean_s_linked=mean_linked,
        worst_s_linked=worst_linked,
        orphans_s=orphans,
        tree_size_mean=_finite(row.tree_size_mean),
        evaluations=row.evaluations,
        cache_hits=row.cache_hits,
        seconds=float(row.seconds or 0.0),
        created_at=row.created_at,
        stats=stats,
    )


def evaluation_out(row: Evaluation) -> EvaluationOut:
    payload = row.payload or {}
    return EvaluationOut(
        id=row.id,
        generation=row.generation,
        request_id=row.request_id,
        status=row.status,  # type: ignore[arg-type]
        cached=bool(row.cached),
        fitness=_finite(row.fitness),
        attempts=row.attempts,
        worker=row.worker,
        error=row.error,
        seconds=_finite(row.seconds),
        enqueued_at=row.enqueued_at,
        finished_at=row.finished_at,
        programs=[str(p) for p in payload.get("programs", [])],
        function_set=str(payload.get("function_set", "")),
        sync=leg_sync(payload.get("reversed", []), payload.get("phases", [])),
        result=row.result,
    )
