"""GET /coordinators: which coordinators are alive, by the leases the database records,
and which runs no coordinator takes.

A coordinator records itself only through the lease of the run it drives, renewed every
heartbeat; an idle `gaitlab scheduler` holds none, but claims a queued run within a poll
(a second by default). So a run queued for a whole lease period (GAITLAB_LEASE_SECONDS),
or running on a lease expired that long, while no scheduler holds a live lease, has no
coordinator to take it: the dashboard warns of exactly that.
"""

from __future__ import annotations

from datetime import UTC, datetime, timedelta

from fastapi import APIRouter
from sqlalchemy.orm import Session

from api.deps import SessionDep, SettingsDep
from api.queries import live_leases, unclaimed_runs
from api.schemas_fleet import CoordinatorsOut, LeaseOut, WaitingRunOut
from db.models import Run, RunStatus, utcnow

__all__ = ["QUEUE_ROLE", "coordinators_status", "router"]

router = APIRouter(tags=["fleet"])

# gaitlab.wiring.owner_id(role) names a lease's owner "role:host:pid:suffix"; only the
# `gaitlab scheduler` role claims queued runs (`run` and `reproduce` drive their own).
QUEUE_ROLE = "scheduler"


def _aware(value: datetime) -> datetime:
    return value if value.tzinfo is not None else value.replace(tzinfo=UTC)


def _waited_since(run: Run) -> datetime:
    if run.status == RunStatus.RUNNING and run.lease_expires_at is not None:
        return _aware(run.lease_expires_at)
    return _aware(run.updated_at)


def _detail(alive: list[LeaseOut], waiting: list[WaitingRunOut], stalled: bool) -> str:
    if not waiting:
        return f"{len(alive)} coordinator lease(s) alive; no run waits for one."
    first = waiting[0]
    more = f" (and {len(waiting) - 1} more)" if len(waiting) > 1 else ""
    if stalled:
        return (
            f"No coordinator is alive to take runs: run {first.id} has waited "
            f"{first.seconds:.0f} s{more}; start one with `gaitlab scheduler`."
        )
    busy = ", ".join(str(lease.run_id) for lease in alive if lease.serves_queue)
    return f"Run {first.id} waits{more} for a coordinator: those alive drive runs {busy}."


def coordinators_status(
    session: Session, grace_seconds: float, now: datetime | None = None
) -> CoordinatorsOut:
    """The leases alive, the runs waiting longer than `grace_seconds`, and whether they
    are stalled (no scheduler alive to take them)."""
    now = now or utcnow()
    alive = [
        LeaseOut(
            owner=str(run.lease_owner),
            run_id=run.id,
            lease_expires_at=_aware(run.lease_expires_at),  # type: ignore[arg-type]
            serves_queue=str(run.lease_owner).split(":", 1)[0] == QUEUE_ROLE,
        )
        for run in live_leases(session=session, now=now)
    ]
    waiting = []
    for run in unclaimed_runs(session=session, before=now - timedelta(seconds=grace_seconds)):
        since = _waited_since(run)
        waiting.append(
            WaitingRunOut(
                id=run.id,
                name=run.name,
                status=run.status,
                since=since,
                seconds=max((now - since).total_seconds(), 0.0),
            )
        )
    stalled = bool(waiting) and not any(lease.serves_queue for lease in alive)
    return CoordinatorsOut(
        alive=alive,
        waiting=waiting,
        grace_seconds=grace_seconds,
        stalled=stalled,
        detail=_detail(alive, waiting, stalled),
    )


@router.get(
    "/coordinators", response_model=CoordinatorsOut, summary="Coordinators and waiting runs"
)
def coordinators(settings: SettingsDep, session: SessionDep) -> CoordinatorsOut:
    """The coordinators alive (the leases not expired, and whether each one is a
    `gaitlab scheduler`, which claims queued runs), the runs no coordinator has taken for
    longer than GAITLAB_LEASE_SECONDS (queued, or running on an expired lease), and
    `stalled` when such runs wait and no scheduler is alive to take them."""
    return coordinators_status(session, settings.lease_seconds)
