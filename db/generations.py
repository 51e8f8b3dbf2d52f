"""A run's progress: the per-generation commit, and reads of generations, champion, state."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from datetime import datetime
from typing import Any

from sqlalchemy import delete, select
from sqlalchemy.orm import Session

from db._sql import locked_run, now_or
from db.bulk import driver
from db.exceptions import GenerationOrderError, LeaseLost
from db.models import (
    Champion,
    EngineState,
    Generation,
    Individual,
    RunStatus,
    decode_state,
    encode_state,
)

__all__ = [
    "GENERATION_COLUMNS",
    "commit_generation",
    "generations_since",
    "get_champion",
    "individuals_of",
    "latest_engine_state",
]

# Generation-row columns copied from `stats`, each from the first key present: the
# column's own name, or the name evolution.stats.generation_stats gives it.
GENERATION_COLUMNS: dict[str, tuple[str, ...]] = {
    "best_f": ("best_f", "f_best"),
    "mean_f": ("mean_f", "f_mean"),
    "worst_f": ("worst_f", "f_worst"),
    "best_s": ("best_s", "s_best"),
    "mean_s": ("mean_s", "s_mean"),
    "worst_s": ("worst_s", "s_worst"),
    "tree_size_mean": ("tree_size_mean", "size_mean"),
}


def _float_or_none(value: Any) -> float | None:
    return None if value is None else float(value)


def _int_or_none(value: Any) -> int | None:
    return None if value is None else int(value)


def _population(value: Any) -> str:
    if value not in ("f", "s"):
        raise ValueError(f"population {value!r}: 'f' (EA-f programs) or 's' (EA-s sync)")
    return str(value)


def _individual_rows(
    run_id: int, generation: int, individuals: Sequence[Mapping[str, Any]]
) -> list[dict[str, Any]]:
    # One key set for every row, so the INSERT goes out as a single batched executemany;
    # int()/float() also turn numpy scalars into what every driver adapts.
    return [
        {
            "run_id": run_id,
            "generation": generation,
            "population": _population(row["population"]),
            "idx": int(row["idx"]),
            "program": str(row["program"]),
            "size": _int_or_none(row.get("size")),
            "depth": _int_or_none(row.get("depth")),
            "fitness": _float_or_none(row.get("fitness")),
            "link": _int_or_none(row.get("link")),
            "birth_generation": _int_or_none(row.get("birth_generation")),
        }
        for row in individuals
    ]


def _upsert_champion(
    session: Session, run_id: int, generation: int, champion: Mapping[str, Any], now: datetime
) -> bool:
    fitness = float(champion["fitness"])
    current = session.scalar(
        select(Champion).where(Champion.run_id == run_id).execution_options(populate_existing=True)
    )
    if current is not None and not fitness < current.fitness:
        return False  # lower is better; a tie keeps the earlier champion
    if current is None:
        current = Champion(run_id=run_id)
        session.add(current)
    current.generation = int(champion.get("generation", generation))
    current.fitness = fitness
    current.programs = list(champion["programs"])
    current.function_set = str(champion["function_set"])
    current.sync = dict(champion["sync"])
    current.result = champion.get("result")
    current.updated_at = now
    return True


def commit_generation(
    *,
    session: Session,
    run_id: int,
    owner: str,
    generation: int,
    stats: Mapping[str, Any],
    individuals: Sequence[Mapping[str, Any]],
    champion: Mapping[str, Any] | None,
    engine_state: dict[str, Any],
    evaluations: int,
    cache_hits: int,
    eval_seconds: float,
    seconds: float,
    keep_states: int | None = None,
    now: datetime | None = None,
) -> bool:
    """Persist one completed generation atomically; False if it was already committed.

    `generation` is the 0-based number of the generation just completed (as in
    evolution's GenerationReport.generation); the run's `generation` (completed count)
    becomes generation + 1. Generations commit in order: a gap raises
    GenerationOrderError. The lease is checked first, under the run's row lock: LeaseLost
    if `owner` no longer holds a running run, with nothing written. The writes run in a
    SAVEPOINT, so a failure part-way leaves the caller's transaction as it was.

    `stats` is stored whole; GENERATION_COLUMNS names the keys that also fill columns
    (evolution's f_best, s_mean, size_mean... included). `individuals` rows: population
    ('f'|'s'), idx, program, size, depth, fitness, link, birth_generation. `champion`
    (fitness, programs, function_set, sync, result, optional generation) replaces the
    stored one only if strictly better (lower). `keep_states` keeps only that many newest
    engine states (None keeps all).
    """
    now = now_or(now)
    with session.begin_nested():
        run = locked_run(session, run_id)
        if run is None or run.status != RunStatus.RUNNING or run.lease_owner != owner:
            raise LeaseLost(run_id, owner)
        exists = session.scalar(
            select(Generation.generation).where(
                Generation.run_id == run_id, Generation.generation == generation
            )
        )
        if exists is not None:
            return False
        if generation != run.generation:
            raise GenerationOrderError(
                f"run {run_id}: generation {generation} committed, {run.generation} expected"
            )
        columns = {
            column: _float_or_none(next((stats[k] for k in keys if k in stats), None))
            for column, keys in GENERATION_COLUMNS.items()
        }
        session.add(
            Generation(
                run_id=run_id,
                generation=generation,
                stats=dict(stats),
                evaluations=evaluations,
                cache_hits=cache_hits,
                seconds=seconds,
                created_at=now,
                **columns,
            )
        )
        # At the driver (db.bulk): no row objects, nor type processing, for a population.
        driver(session).insert_individuals(
            session, _individual_rows(run_id, generation, individuals)
        )
        session.add(
            EngineState(
                run_id=run_id,
                generation=generation,
                state=encode_state(engine_state),
                created_at=now,
            )
        )
        if keep_states is not None:
            session.execute(
                delete(EngineState).where(
                    EngineState.run_id == run_id, EngineState.generation <= generation - keep_states
                )
            )
        candidates = [f for f in (run.best_fitness, columns["best_f"]) if f is not None]
        if champion is not None:
            _upsert_champion(session, run_id, generation, champion, now)
            candidates.append(float(champion["fitness"]))
        run.generation = generation + 1
        run.best_fitness = min(candidates) if candidates else None
        run.evaluations_done += evaluations
        run.cache_hits += cache_hits
        run.eval_seconds += eval_seconds
        run.updated_at = now
        session.flush()
    return True


def latest_engine_state(*, session: Session, run_id: int) -> tuple[int, dict[str, Any]] | None:
    """(generation, state) of the newest stored engine state, or None for a fresh run."""
    row = session.execute(
        select(EngineState.generation, EngineState.state)
        .where(EngineState.run_id == run_id)
        .order_by(EngineState.generation.desc())
        .limit(1)
    ).first()
    if row is None:
        return None
    return int(row.generation), decode_state(row.state)


def generations_since(
    *, session: Session, run_id: int, since: int | None = None, limit: int | None = None
) -> list[Generation]:
    """Generation rows in order; with `since`, only those numbered above it."""
    stmt = select(Generation).where(Generation.run_id == run_id).order_by(Generation.generation)
    if since is not None:
        stmt = stmt.where(Generation.generation > since)
    if limit is not None:
        stmt = stmt.limit(limit)
    return list(session.scalars(stmt))


def get_champion(*, session: Session, run_id: int) -> Champion | None:
    return session.get(Champion, run_id)


def individuals_of(
    *, session: Session, run_id: int, generation: int, population: str | None = None
) -> list[Individual]:
    """A generation's individuals, by population then index."""
    stmt = (
        select(Individual)
        .where(Individual.run_id == run_id, Individual.generation == generation)
        .order_by(Individual.population, Individual.idx)
    )
    if population is not None:
        stmt = stmt.where(Individual.population == population)
    return list(session.scalars(stmt))
