"""Pair evaluations of a run, each written once with its result, and the result cache."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from datetime import datetime
from typing import Any, cast

from sqlalchemy import Table, func, select
from sqlalchemy.orm import Session

from db._sql import chunked, dialect_insert, now_or, rowcount
from db.bulk import driver, whole_or_none
from db.models import (
    SUMMARY_COLUMNS,
    CacheEntry,
    Evaluation,
    EvaluationStatus,
    summary_of,
    summary_values,
)

__all__ = [
    "cache_fitness_many",
    "cache_get_many",
    "cache_put_many",
    "cache_replace_many",
    "count_evaluations",
    "evaluations_of_run",
    "kept_evaluations",
    "record_evaluations",
    "serve_from_cache",
]

# Core tables, not ORM entities, in the statements besides db.bulk's: no ORM row objects
# or bulk-persistence bookkeeping.
_EVALUATIONS = cast(Table, Evaluation.__table__)
_CACHE = cast(Table, CacheEntry.__table__)


def _evaluation_row(row: Mapping[str, Any], now: datetime) -> dict[str, Any]:
    # Every row gets every column, so the insert batches as one executemany.
    fitness = row.get("fitness")
    seconds = row.get("seconds")
    status = EvaluationStatus(row.get("status", EvaluationStatus.DONE))
    return {
        "id": str(row["id"]),
        "run_id": int(row["run_id"]),
        "generation": int(row["generation"]),
        "request_id": str(row["request_id"]),
        "payload": row["payload"],
        "status": status,
        "cached": bool(row.get("cached", False)),
        "fitness": None if fitness is None else float(fitness),
        "result": row.get("result"),
        "attempts": int(row.get("attempts", 1)),
        "worker": row.get("worker"),
        "error": row.get("error"),
        "enqueued_at": row.get("enqueued_at"),
        "finished_at": row.get("finished_at") or now,
        "seconds": None if seconds is None else float(seconds),
    }


def record_evaluations(
    *, session: Session, rows: Iterable[Mapping[str, Any]], now: datetime | None = None
) -> int:
    """Record finished evaluations, each once, with its result or its failure; returns
    how many rows went in.

    A row: id, run_id, generation, request_id, payload, fitness; optionally status (done,
    the default, or failed with error), cached, result (its summary is kept), attempts,
    worker, seconds, finished_at (default `now`); a cache_key is not kept (the payload
    and the run's setup make it again). An evaluation is written once: an id already
    recorded keeps its row (a redelivered job or a result that came twice counts once),
    and an evaluation waiting for its result has no row (it lives in the coordinator's
    flight and on the queue). One executemany, after one look-up of the workers' numbers.
    """
    stamp = now_or(now)
    unique: dict[str, dict[str, Any]] = {}
    for row in rows:  # the first of duplicate ids wins, as in the table
        if str(row["id"]) not in unique:
            unique[str(row["id"])] = _evaluation_row(row, stamp)
    # In key order, so concurrent recorders take the index's locks in one order (PostgreSQL
    # would find a deadlock between two that wait for each other's keys).
    ordered = sorted(unique.values(), key=lambda r: (r["run_id"], r["request_id"]))
    return driver(session).insert_evaluations(session, ordered)


def kept_evaluations(
    *, session: Session, ids: Iterable[str]
) -> dict[str, tuple[float | None, bool, float | None]]:
    """The recorded evaluations among `ids`: (fitness, cached, seconds) by id."""
    return driver(session).kept_evaluations(session, ids)


def serve_from_cache(
    *,
    session: Session,
    rows: Iterable[Mapping[str, Any]],
    now: datetime | None = None,
) -> tuple[dict[str, float], dict[str, tuple[float | None, bool, float | None]]]:
    """Serve an ask from the cache: returns the cached fitness by cache key, and the
    evaluations of the ask already recorded (by id: fitness, cached, seconds).

    Rows as record_evaluations takes them, without fitness, with their cache_key; each one
    whose cache key is
    cached goes in done, cached, with that fitness and no result (the row of the
    evaluation that computed it has the result), unless its id is recorded already (the
    run was interrupted in this generation and asks it again: its row stays as it was,
    and is returned, so the generation counts it as it did the first time). The others
    are not written: they go to the queue, and their rows come with their results.
    """
    stamp = now_or(now)
    listed = list(rows)
    hits = cache_fitness_many(session=session, keys={str(r["cache_key"]) for r in listed})
    served = [row for row in listed if str(row["cache_key"]) in hits]
    if not served:
        return hits, {}
    # A result of the run is cached in the transaction that records it, so its own rows
    # are among the cache's hits.
    kept = kept_evaluations(session=session, ids=[str(r["id"]) for r in served])
    done = {"status": EvaluationStatus.DONE, "cached": True, "result": None, "attempts": 0}
    record_evaluations(
        session=session,
        rows=[
            {**row, **done, "fitness": hits[str(row["cache_key"])]}
            for row in served
            if str(row["id"]) not in kept
        ],
        now=stamp,
    )
    return hits, kept


def evaluations_of_run(
    *,
    session: Session,
    run_id: int,
    generation: int | None = None,
    offset: int = 0,
    limit: int = 100,
) -> list[Evaluation]:
    """A run's evaluations in request id order (by generation, then request)."""
    stmt = select(Evaluation).where(Evaluation.run_id == run_id)
    if generation is not None:
        stmt = stmt.where(Evaluation.generation == generation)
    stmt = stmt.order_by(Evaluation.request_id).offset(offset).limit(limit)
    return list(session.scalars(stmt))


def count_evaluations(
    *, session: Session, run_id: int, status: EvaluationStatus | None = None
) -> int:
    stmt = select(func.count()).select_from(Evaluation).where(Evaluation.run_id == run_id)
    if status is not None:
        stmt = stmt.where(Evaluation.status == status)
    return int(session.scalar(stmt) or 0)


def cache_get_many(
    *, session: Session, keys: Iterable[str]
) -> dict[str, tuple[float, dict[str, Any] | None]]:
    """The cached (fitness, result) of each key found, the result whole where the cache
    keeps it whole, else its summary (None if it has none); missing keys are absent."""
    found: dict[str, tuple[float, dict[str, Any] | None]] = {}
    summary = [_CACHE.c[c] for c in SUMMARY_COLUMNS.values()]
    for chunk in chunked(set(keys)):
        stmt = select(_CACHE.c.key, _CACHE.c.fitness, _CACHE.c.result, *summary).where(
            _CACHE.c.key.in_(chunk)
        )
        for key, fitness, result, *values in session.execute(stmt):
            found[key] = (float(fitness), result if result is not None else summary_of(values))
    return found


def cache_fitness_many(*, session: Session, keys: Iterable[str]) -> dict[str, float]:
    """The cached fitness of each key found (its result left unread); missing keys are
    absent."""
    return driver(session).cache_fitness(session, set(keys))


def cache_put_many(
    *,
    session: Session,
    rows: Iterable[Mapping[str, Any]],
    count: bool = True,
) -> int:
    """Cache results (key, fitness, result); keys already cached are left as they are.

    Returns how many keys were new; with `count=False`, 0 (the statement then goes out as
    a plain executemany, without RETURNING: what the coordinator's writes use).
    """
    unique: dict[str, dict[str, Any]] = {}
    for row in rows:  # the first of duplicate keys wins, as in the table
        key = str(row["key"])
        if key not in unique:
            unique[key] = {
                "key": key,
                "fitness": float(row["fitness"]),
                "result": row.get("result"),
            }
    if not unique:
        return 0
    statements = driver(session)
    new = 0
    if count:
        new = len(unique) - len(statements.cache_fitness(session, unique))
    statements.insert_cache(session, list(unique.values()))
    return new


def cache_replace_many(*, session: Session, rows: Iterable[Mapping[str, Any]]) -> int:
    """Cache results (key, fitness, result) whole: a key cached before gets this result in
    place of the one it had, its fitness kept (a champion's trajectory, simulated once
    more, joins its summary). Returns how many rows were written."""
    unique = {
        str(row["key"]): {
            "key": str(row["key"]),
            "fitness": float(row["fitness"]),
            "result": whole_or_none(row.get("result")),
            **summary_values(row.get("result")),
        }
        for row in rows
    }
    if not unique:
        return 0
    stmt = dialect_insert(session, _CACHE)
    kept = ("result", *SUMMARY_COLUMNS.values())
    stmt = stmt.on_conflict_do_update(
        index_elements=[_CACHE.c.key], set_={c: stmt.excluded[c] for c in kept}
    )
    return rowcount(session.execute(stmt, list(unique.values())))
