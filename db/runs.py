"""Run rows: creation, listing, the status-transition table, and coordinator leases."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from datetime import datetime, timedelta
from typing import Any, Literal, cast

from sqlalchemy import (
    ColumnElement,
    Select,
    Table,
    and_,
    delete,
    exists,
    func,
    inspect,
    literal_column,
    or_,
    select,
    true,
    update,
)
from sqlalchemy.dialects.postgresql import JSONB
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from db._sql import locked_run, now_or, rowcount
from db.exceptions import IllegalTransition
from db.models import Run, RunIds, RunStatus

__all__ = [
    "TERMINAL_STATUSES",
    "TRANSITIONS",
    "Action",
    "RunFilter",
    "claim_run",
    "count_runs",
    "create_run",
    "create_run_once",
    "delete_run",
    "delete_runs",
    "get_run",
    "get_run_by_idempotency_key",
    "list_runs",
    "release_run",
    "renew_lease",
    "request_status_change",
    "runs_by_status",
    "set_run_labels",
]

Action = Literal["pause", "resume", "cancel"]

# action -> (statuses it applies to, status it leads to). Anything else is illegal.
TRANSITIONS: dict[str, tuple[frozenset[RunStatus], RunStatus]] = {
    "pause": (frozenset({RunStatus.QUEUED, RunStatus.RUNNING}), RunStatus.PAUSED),
    "resume": (frozenset({RunStatus.PAUSED}), RunStatus.QUEUED),
    "cancel": (
        frozenset({RunStatus.QUEUED, RunStatus.RUNNING, RunStatus.PAUSED}),
        RunStatus.CANCELLED,
    ),
}

TERMINAL_STATUSES = frozenset({RunStatus.CANCELLED, RunStatus.FINISHED, RunStatus.FAILED})


def _forget_run(session: Session, run_id: int) -> None:
    # The database cascaded the delete; drop the run's rows from the identity map too.
    # Read loaded state only: touching an expired attribute would reload a deleted row.
    for obj in list(session.identity_map.values()):
        state = inspect(obj)
        owner = state.identity[0] if isinstance(obj, Run) else state.dict.get("run_id")
        if owner == run_id:
            session.expunge(obj)


def create_run(
    *,
    session: Session,
    name: str,
    config: dict[str, Any],
    generations_total: int,
    preset: str | None = None,
    idempotency_key: str | None = None,
    idempotency_digest: str | None = None,
    now: datetime | None = None,
) -> Run:
    """A new run, queued for a coordinator to claim."""
    now = now_or(now)
    run = Run(
        id=_next_run_id(session),
        name=name,
        preset=preset,
        config=config,
        idempotency_key=idempotency_key,
        idempotency_digest=idempotency_digest,
        status=RunStatus.QUEUED,
        generation=0,
        generations_total=generations_total,
        evaluations_done=0,
        cache_hits=0,
        eval_seconds=0.0,
        created_at=now,
        updated_at=now,
        tags=[],
    )
    session.add(run)
    session.flush()
    return run


def _next_run_id(session: Session) -> int | None:
    """The id of the run about to be inserted, above every id ever given (SQLite), or
    None to let PostgreSQL's sequence choose (it never reuses one).

    SQLite gives a rowid table's new row the largest id present + 1, so the newest run's
    id would come back after its delete. The run_ids row remembers the largest id given;
    it is read and advanced in the insert's own transaction (BEGIN IMMEDIATE holds the
    write lock), so two creators cannot take the same one.
    """
    if session.get_bind().dialect.name != "sqlite":
        return None
    present = session.scalar(select(func.max(Run.id))) or 0
    marked = session.scalar(select(RunIds.high_water).where(RunIds.id == 1))
    next_id = max(int(present), int(marked or 0)) + 1
    if marked is None:  # a database made from the models, not by the migrations
        session.add(RunIds(id=1, high_water=next_id))
    else:
        session.execute(update(RunIds).where(RunIds.id == 1).values(high_water=next_id))
    return next_id


@dataclass(frozen=True, slots=True)
class RunFilter:
    """What GET /runs narrows the list to; None (or empty) leaves a criterion out."""

    status: RunStatus | None = None
    name: str | None = None  # a substring of the name, case-insensitive
    preset: str | None = None
    task: str | None = None  # the config's task_name
    robot: str | None = None  # the config's robot.kind
    tag: str | None = None
    created_after: datetime | None = None  # inclusive
    created_before: datetime | None = None  # exclusive

    def where(self, session: Session) -> list[ColumnElement[bool]]:
        """The SQL conditions of this filter, for `session`'s dialect."""
        conditions: list[ColumnElement[bool]] = []
        if self.status is not None:
            conditions.append(Run.status == self.status)
        if self.name:
            escaped = self.name.replace("\\", "\\\\").replace("%", "\\%").replace("_", "\\_")
            conditions.append(Run.name.ilike(f"%{escaped}%", escape="\\"))
        if self.preset:
            conditions.append(Run.preset == self.preset)
        if self.task:
            conditions.append(Run.config["task_name"].as_string() == self.task)
        if self.robot:
            conditions.append(Run.config["robot"]["kind"].as_string() == self.robot)
        if self.tag:
            conditions.append(_has_tag(session, self.tag))
        if self.created_after is not None:
            conditions.append(Run.created_at >= self.created_after)
        if self.created_before is not None:
            conditions.append(Run.created_at < self.created_before)
        return conditions


def _has_tag(session: Session, tag: str) -> ColumnElement[bool]:
    if session.get_bind().dialect.name == "postgresql":
        return Run.tags.cast(JSONB).contains([tag])
    each = func.json_each(Run.tags).table_valued("value")
    return exists(select(literal_column("1")).select_from(each).where(each.c.value == tag))


def _filtered(stmt: Select[Any], session: Session, where: RunFilter | None) -> Select[Any]:
    return stmt.where(*where.where(session)) if where is not None else stmt


def get_run(*, session: Session, run_id: int) -> Run | None:
    return session.get(Run, run_id)


def get_run_by_idempotency_key(*, session: Session, key: str) -> Run | None:
    """The run a submission with this Idempotency-Key created, if any."""
    return session.scalar(select(Run).where(Run.idempotency_key == key))


def create_run_once(
    *,
    session: Session,
    idempotency_key: str,
    idempotency_digest: str,
    name: str,
    config: dict[str, Any],
    generations_total: int,
    preset: str | None = None,
    now: datetime | None = None,
) -> tuple[Run, bool]:
    """(run, created): a new run under `idempotency_key`, or the one already made under it.

    The caller compares the found run's `idempotency_digest` with its own. Race-safe by the
    unique index: of two transactions inserting one key, the second waits for the first
    and fails on the index (PostgreSQL; SQLite's BEGIN IMMEDIATE serialises them before
    that), its insert is rolled back to a savepoint, and the first one's run is returned.
    """
    found = get_run_by_idempotency_key(session=session, key=idempotency_key)
    if found is not None:
        return found, False
    try:
        with session.begin_nested():
            run = create_run(
                session=session,
                name=name,
                config=config,
                generations_total=generations_total,
                preset=preset,
                idempotency_key=idempotency_key,
                idempotency_digest=idempotency_digest,
                now=now,
            )
    except IntegrityError:
        found = get_run_by_idempotency_key(session=session, key=idempotency_key)
        if found is None:  # another constraint failed: not a race on the key
            raise
        return found, False
    return run, True


def list_runs(
    *,
    session: Session,
    status: RunStatus | None = None,
    where: RunFilter | None = None,
    offset: int = 0,
    limit: int = 50,
) -> list[Run]:
    """Runs matching `where` (and `status`), newest first."""
    stmt = select(Run).order_by(Run.id.desc()).offset(offset).limit(limit)
    if status is not None:
        stmt = stmt.where(Run.status == status)
    return list(session.scalars(_filtered(stmt, session, where)))


def count_runs(
    *, session: Session, status: RunStatus | None = None, where: RunFilter | None = None
) -> int:
    stmt = select(func.count()).select_from(Run)
    if status is not None:
        stmt = stmt.where(Run.status == status)
    return int(session.scalar(_filtered(stmt, session, where)) or 0)


def set_run_labels(
    *,
    session: Session,
    run_id: int,
    tags: Sequence[str] | None = None,
    note: str | None = None,
    clear_note: bool = False,
    now: datetime | None = None,
) -> Run | None:
    """Replace the run's tags (when given, kept in the given order without repeats) and
    its note (when given; `clear_note` removes it); None if there is no such run."""
    run = locked_run(session, run_id)
    if run is None:
        return None
    if tags is not None:
        run.tags = list(dict.fromkeys(tags))
    if clear_note:
        run.note = None
    elif note is not None:
        run.note = note
    run.updated_at = now_or(now)
    session.flush()
    return run


def runs_by_status(*, session: Session) -> dict[RunStatus, int]:
    """How many runs are in each status (every status present, 0 included)."""
    counts = dict.fromkeys(RunStatus, 0)
    for status, count in session.execute(select(Run.status, func.count()).group_by(Run.status)):
        counts[RunStatus(status)] = int(count)
    return counts


def delete_run(*, session: Session, run_id: int) -> bool:
    """Delete a run and (by ON DELETE CASCADE) all it owns; False if there is no such run.

    A running run is refused (IllegalTransition): pause or cancel it first.
    """
    result = session.execute(
        delete(Run)
        .where(Run.id == run_id, Run.status != RunStatus.RUNNING)
        .execution_options(synchronize_session=False)
    )
    if rowcount(result):
        _forget_run(session, run_id)
        return True
    status = session.scalar(select(Run.status).where(Run.id == run_id))
    if status is None:
        return False
    raise IllegalTransition(run_id, status, "delete")


def delete_runs(*, session: Session, run_ids: Sequence[int]) -> tuple[list[int], list[int]]:
    """Delete several runs: (deleted ids, running ids refused); ids that name no run are
    in neither list. All in the caller's one transaction."""
    wanted = sorted(set(run_ids))
    if not wanted:
        return [], []
    running = list(
        session.scalars(select(Run.id).where(Run.id.in_(wanted), Run.status == RunStatus.RUNNING))
    )
    deletable = list(
        session.scalars(select(Run.id).where(Run.id.in_(wanted), Run.status != RunStatus.RUNNING))
    )
    if deletable:
        session.execute(
            delete(Run)
            .where(Run.id.in_(deletable), Run.status != RunStatus.RUNNING)
            .execution_options(synchronize_session=False)
        )
        for run_id in deletable:
            _forget_run(session, run_id)
    return sorted(deletable), sorted(running)


def request_status_change(
    *,
    session: Session,
    run_id: int,
    action: Action,
    reason: str | None = None,
    now: datetime | None = None,
) -> Run | None:
    """Apply a user's pause/resume/cancel; None if there is no such run.

    Pausing or cancelling a running run clears its lease: the coordinator notices at its
    next renew_lease() (False) or commit_generation() (LeaseLost) and stops.
    """
    if action not in TRANSITIONS:
        raise ValueError(f"unknown action {action!r}; expected one of {sorted(TRANSITIONS)}")
    now = now_or(now)
    run = locked_run(session, run_id)
    if run is None:
        return None
    allowed, target = TRANSITIONS[action]
    if run.status not in allowed:
        raise IllegalTransition(run_id, run.status, action)
    run.status = target
    run.reason = reason
    run.updated_at = now
    run.lease_owner = None
    run.lease_expires_at = None
    if target in TERMINAL_STATUSES:
        run.finished_at = now
    session.flush()
    return run


def claim_run(
    *,
    session: Session,
    owner: str,
    lease_seconds: float,
    run_id: int | None = None,
    now: datetime | None = None,
) -> Run | None:
    """Take the oldest queued run, or a running run whose lease expired; None if none.

    With `run_id`, only that run is considered (`gaitlab run` drives the run it created).
    Call it in a write_session: on SQLite its BEGIN IMMEDIATE serialises claimers, on
    PostgreSQL FOR UPDATE SKIP LOCKED lets them pass each other. The claim holds once the
    session commits.
    """
    now = now_or(now)
    expired = and_(
        Run.status == RunStatus.RUNNING,
        or_(Run.lease_expires_at.is_(None), Run.lease_expires_at < now),
    )
    stmt = (
        select(Run)
        .where(or_(Run.status == RunStatus.QUEUED, expired))
        .where(true() if run_id is None else Run.id == run_id)
        .order_by(Run.created_at, Run.id)
        .limit(1)
        .with_for_update(skip_locked=True)
        .execution_options(populate_existing=True)
    )
    run = session.scalar(stmt)
    if run is None:
        return None
    run.status = RunStatus.RUNNING
    run.lease_owner = owner
    run.lease_expires_at = now + timedelta(seconds=lease_seconds)
    run.started_at = run.started_at or now
    run.updated_at = now
    session.flush()
    return run


def renew_lease(
    *,
    session: Session,
    run_id: int,
    owner: str,
    lease_seconds: float,
    now: datetime | None = None,
) -> bool:
    """Extend the lease; False if `owner` lost it or the run no longer runs (stop then).

    A lease that expired but that nobody took over yet is still the owner's to renew.
    """
    now = now_or(now)
    runs = cast(Table, Run.__table__)  # Core: no ORM session synchronisation to evaluate
    result = session.execute(
        update(runs)
        .where(runs.c.id == run_id, runs.c.lease_owner == owner, runs.c.status == RunStatus.RUNNING)
        .values(lease_expires_at=now + timedelta(seconds=lease_seconds), updated_at=now)
    )
    return rowcount(result) == 1


def release_run(
    *,
    session: Session,
    run_id: int,
    owner: str,
    status: RunStatus,
    reason: str | None = None,
    now: datetime | None = None,
) -> bool:
    """The owner lets go of a running run, leaving it in `status`; False if not the owner.

    `status` is where the run goes: finished/failed/cancelled end it, queued hands it
    back for another coordinator (a clean shutdown), paused parks it.
    """
    if status == RunStatus.RUNNING:
        raise ValueError("release_run: a released run cannot stay running")
    now = now_or(now)
    values: dict[str, Any] = {
        "status": status,
        "reason": reason,
        "lease_owner": None,
        "lease_expires_at": None,
        "updated_at": now,
    }
    if status in TERMINAL_STATUSES:
        values["finished_at"] = now
    result = session.execute(
        update(Run)
        .where(Run.id == run_id, Run.lease_owner == owner, Run.status == RunStatus.RUNNING)
        .values(**values)
    )
    return rowcount(result) == 1
