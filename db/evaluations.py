"""Pair evaluations of a run, their results, and the result cache shared by all runs."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from datetime import datetime
from typing import Any, cast

from sqlalchemy import Table, func, or_, select, update
from sqlalchemy.orm import Session

from db._sql import chunked, dialect_insert, locked_run, now_or, rowcount
from db.bulk import driver, whole_or_none
from db.models import (
    SUMMARY_COLUMNS,
    CacheEntry,
    Evaluation,
    EvaluationStatus,
    RunStatus,
    summary_of,
    summary_values,
)

__all__ = [
    "OPEN_STATUSES",
    "add_evaluations",
    "cache_fitness_many",
    "cache_get_many",
    "cache_put_many",
    "cache_replace_many",
    "close_open_evaluations",
    "count_evaluations",
    "evaluations_of_run",
    "fail_evaluation",
    "mark_enqueued",
    "open_ask",
    "outstanding_evaluations",
    "record_results",
]

# Core tables, not ORM entities, in the statements besides db.bulk's: no ORM row objects
# or bulk-persistence bookkeeping.
_EVALUATIONS = cast(Table, Evaluation.__table__)
_CACHE = cast(Table, CacheEntry.__table__)

# Statuses that still wait for a result; done and failed are final, and so is cancelled
# unless the ask is asked again (a paused run resumed).
OPEN_STATUSES = (EvaluationStatus.PENDING, EvaluationStatus.QUEUED)


def _evaluation_row(row: Mapping[str, Any]) -> dict[str, Any]:
    # Every row gets every column, so the insert batches as one executemany.
    fitness = row.get("fitness")
    return {
        "id": str(row["id"]),
        "run_id": int(row["run_id"]),
        "generation": int(row["generation"]),
        "request_id": str(row["request_id"]),
        "cache_key": str(row["cache_key"]),
        "payload": row["payload"],
        "status": EvaluationStatus(row.get("status", EvaluationStatus.PENDING)),
        "cached": bool(row.get("cached", False)),
        "fitness": None if fitness is None else float(fitness),
        "result": row.get("result"),
        "attempts": int(row.get("attempts", 0)),
        "worker": row.get("worker"),
        "error": row.get("error"),
        "enqueued_at": row.get("enqueued_at"),
        "finished_at": row.get("finished_at"),
        "seconds": row.get("seconds"),
    }


def add_evaluations(*, session: Session, rows: Iterable[Mapping[str, Any]]) -> list[str]:
    """Insert the evaluations whose id is new, and reopen those that were cancelled;
    returns the ids inserted, then the ids reopened.

    A row: id, run_id, generation, request_id, cache_key, payload; optionally status
    (default pending), cached, fitness, result... for one served from the cache at once.
    An id already recorded keeps its row; a cancelled one (its run was paused and is now
    resumed, asking the same ask again) is pending again, its attempts kept.
    """
    inserted, reopened = _insert_or_reopen(session, rows)
    return inserted + reopened


def _insert_or_reopen(
    session: Session, rows: Iterable[Mapping[str, Any]]
) -> tuple[list[str], list[str]]:
    unique: dict[str, dict[str, Any]] = {}
    for row in rows:  # the first of duplicate ids wins
        if str(row["id"]) not in unique:
            unique[str(row["id"])] = _evaluation_row(row)
    if not unique:
        return [], []
    statements = driver(session)
    present = statements.existing_evaluations(session, unique)
    inserted = [i for i in unique if i not in present]
    statements.insert_evaluations(session, [unique[i] for i in inserted])
    if not present:
        return inserted, []
    new = set(inserted)
    reopened: list[str] = []
    for chunk in chunked(sorted(i for i in unique if i not in new)):
        reopened.extend(
            session.execute(
                update(_EVALUATIONS)
                .where(
                    _EVALUATIONS.c.id.in_(chunk),
                    _EVALUATIONS.c.status == EvaluationStatus.CANCELLED,
                )
                .values(status=EvaluationStatus.PENDING, error=None, finished_at=None)
                .returning(_EVALUATIONS.c.id)
            ).scalars()
        )
    return inserted, sorted(reopened)


def open_ask(
    *,
    session: Session,
    rows: Iterable[Mapping[str, Any]],
    send: bool = False,
    now: datetime | None = None,
) -> dict[str, float]:
    """Record an ask's evaluations and settle at once each one the cache holds; returns
    the cached fitness by cache key.

    Rows as add_evaluations takes them; one whose cache key is cached goes in done,
    cached, with that fitness and no result (the row of the evaluation that computed it
    has the result), the others pending. With `send`, the first row of each key the cache
    lacks goes in as sent (queued, one attempt: as mark_enqueued would leave it), which is
    what the coordinator sends at once; its twins wait for its result. An evaluation
    already recorded keeps its row, but one the cache holds is settled from it if it is
    open (a resumed run), and one to send is marked sent.
    """
    now = now_or(now)
    listed = list(rows)
    hits = cache_fitness_many(session=session, keys={str(r["cache_key"]) for r in listed})
    first: set[str] = set()
    served: list[Mapping[str, Any]] = []
    for row in listed:
        key = str(row["cache_key"])
        fitness = hits.get(key)
        if fitness is not None:
            done = {"status": EvaluationStatus.DONE, "cached": True, "finished_at": now}
            served.append({**row, **done, "fitness": fitness, "result": None})
        elif send and key not in first:
            first.add(key)
            sent = {"status": EvaluationStatus.QUEUED, "attempts": 1, "enqueued_at": now}
            served.append({**row, **sent})
        else:
            served.append(row)
    inserted, _ = _insert_or_reopen(session, served)
    new = set(inserted)
    old = [row for row in served if str(row["id"]) not in new]
    settle = [
        {"id": row["id"], "fitness": row["fitness"], "cached": True}
        for row in old
        if row.get("cached")
    ]
    if settle:
        record_results(session=session, results=settle, now=now)
    resend = [str(row["id"]) for row in old if row.get("status") == EvaluationStatus.QUEUED]
    if resend:
        mark_enqueued(session=session, ids=resend, now=now)
    return hits


def record_results(
    *, session: Session, results: Iterable[Mapping[str, Any]], now: datetime | None = None
) -> list[str]:
    """Ingest worker results; returns the ids newly ingested, in id order.

    A result: id, fitness; optionally result (measurements), worker, seconds, cached,
    status ('done', the default, or 'failed' with error). A result for an evaluation that
    is already done or failed, or that was never added, is ignored: redelivered jobs and
    duplicate results count once.
    """
    now = now_or(now)
    by_id: dict[str, Mapping[str, Any]] = {}
    for result in results:
        by_id.setdefault(str(result["id"]), result)
    statements = driver(session)
    open_ids = statements.lock_open(session, by_id)
    if not open_ids:
        return []
    rows = []
    for evaluation_id in open_ids:
        result = by_id[evaluation_id]
        status = EvaluationStatus(result.get("status", EvaluationStatus.DONE))
        if status not in (EvaluationStatus.DONE, EvaluationStatus.FAILED):
            raise ValueError(f"evaluation {evaluation_id}: a result cannot be {status}")
        fitness = result.get("fitness")
        seconds = result.get("seconds")
        rows.append(
            {
                "id": evaluation_id,
                "status": status,
                "fitness": None if fitness is None else float(fitness),
                "result": result.get("result"),
                "worker": result.get("worker"),
                "seconds": None if seconds is None else float(seconds),
                "cached": bool(result.get("cached", False)),
                "error": result.get("error"),
                "finished_at": now,
            }
        )
    statements.update_results(session, rows)  # one executemany
    return open_ids


def mark_enqueued(*, session: Session, ids: Iterable[str], now: datetime | None = None) -> int:
    """Mark open evaluations as sent to the queue (attempts + 1); returns how many."""
    now = now_or(now)
    marked = 0
    for chunk in chunked(ids):
        result = session.execute(
            update(Evaluation)
            .where(Evaluation.id.in_(chunk), Evaluation.status.in_(OPEN_STATUSES))
            .values(
                status=EvaluationStatus.QUEUED,
                attempts=Evaluation.attempts + 1,
                enqueued_at=now,
            )
            .execution_options(synchronize_session=False)
        )
        marked += rowcount(result)
    return marked


def outstanding_evaluations(
    *, session: Session, run_id: int, enqueued_before: datetime
) -> list[Evaluation]:
    """Evaluations still open that were enqueued before `enqueued_before` or never were.

    What a coordinator re-dispatches after a timeout, or after a restart.
    """
    stmt = (
        select(Evaluation)
        .where(
            Evaluation.run_id == run_id,
            Evaluation.status.in_(OPEN_STATUSES),
            or_(Evaluation.enqueued_at.is_(None), Evaluation.enqueued_at < enqueued_before),
        )
        .order_by(Evaluation.id)
    )
    return list(session.scalars(stmt))


def close_open_evaluations(
    *, session: Session, run_id: int, owner: str, now: datetime | None = None
) -> int:
    """Settle a run's open evaluations once its coordinator stopped driving it and withdrew
    its jobs; returns how many changed.

    The run's status (read under its row lock) says what happened: paused, cancelled,
    failed or finished, they end cancelled; queued again (handed back) or still held by
    `owner`, they are pending (on no queue, to be sent by the next driver); held by another
    coordinator, they are its own and left alone.
    """
    run = locked_run(session, run_id)
    if run is None:
        return 0
    if run.status == RunStatus.RUNNING and run.lease_owner != owner:
        return 0
    stmt = update(Evaluation).where(Evaluation.run_id == run_id)
    if run.status in (RunStatus.QUEUED, RunStatus.RUNNING):
        stmt = stmt.where(Evaluation.status == EvaluationStatus.QUEUED).values(
            status=EvaluationStatus.PENDING
        )
    else:
        stmt = stmt.where(Evaluation.status.in_(OPEN_STATUSES)).values(
            status=EvaluationStatus.CANCELLED, finished_at=now_or(now)
        )
    return rowcount(session.execute(stmt.execution_options(synchronize_session=False)))


def fail_evaluation(
    *, session: Session, evaluation_id: str, error: str, now: datetime | None = None
) -> bool:
    """Mark an open evaluation failed; False if unknown or already done/failed."""
    result = session.execute(
        update(Evaluation)
        .where(Evaluation.id == evaluation_id, Evaluation.status.in_(OPEN_STATUSES))
        .values(status=EvaluationStatus.FAILED, error=error, finished_at=now_or(now))
    )
    return rowcount(result) == 1


def evaluations_of_run(
    *,
    session: Session,
    run_id: int,
    generation: int | None = None,
    offset: int = 0,
    limit: int = 100,
) -> list[Evaluation]:
    """A run's evaluations in id order (ids sort by generation, then request)."""
    stmt = select(Evaluation).where(Evaluation.run_id == run_id)
    if generation is not None:
        stmt = stmt.where(Evaluation.generation == generation)
    return list(session.scalars(stmt.order_by(Evaluation.id).offset(offset).limit(limit)))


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
    now: datetime | None = None,
    count: bool = True,
) -> int:
    """Cache results (key, fitness, result); keys already cached are left as they are.

    Returns how many keys were new; with `count=False`, 0 (the statement then goes out as
    a plain executemany, without RETURNING: what the coordinator's writes use).
    """
    created_at = now_or(now)
    unique: dict[str, dict[str, Any]] = {}
    for row in rows:  # the first of duplicate keys wins, as in the table
        key = str(row["key"])
        if key not in unique:
            unique[key] = {
                "key": key,
                "fitness": float(row["fitness"]),
                "result": row.get("result"),
                "created_at": created_at,
            }
    if not unique:
        return 0
    statements = driver(session)
    new = 0
    if count:
        new = len(unique) - len(statements.cache_fitness(session, unique))
    statements.insert_cache(session, list(unique.values()))
    return new


def cache_replace_many(
    *, session: Session, rows: Iterable[Mapping[str, Any]], now: datetime | None = None
) -> int:
    """Cache results (key, fitness, result) whole: a key cached before gets this result in
    place of the one it had, its fitness kept (a champion's trajectory, simulated once
    more, joins its summary). Returns how many rows were written."""
    created_at = now_or(now)
    unique = {
        str(row["key"]): {
            "key": str(row["key"]),
            "fitness": float(row["fitness"]),
            "result": whole_or_none(row.get("result")),
            "created_at": created_at,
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
