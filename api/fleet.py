"""GET /fleet: the RQ workers, the queue and its failed jobs, from RQ's own registries.

A worker is suspect when its job makes no progress: a coordinator flagged the job as a
straggler (far past its run's expected time; a backup of it was sent), or the worker is
busy but its heartbeats stopped (stopped or killed, it stays "busy" until its key expires).
"""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Any

from fastapi import APIRouter

from api.deps import SessionDep, SettingsDep
from api.exceptions import Unavailable
from api.queries import evaluations_by_worker
from api.schemas import FailedJobOut, errors
from api.schemas_fleet import FleetOut, WorkerOut
from dispatch.interfaces import last_line
from dispatch.queue import STRAGGLER_META

__all__ = ["FAILED_SHOWN", "SILENT_SECONDS", "fleet_status", "router", "suspicion"]

router = APIRouter(tags=["fleet"])

FAILED_SHOWN = 20

# A busy worker beats every few seconds (`gaitlab worker`: every 5 s); silent this long
# (DispatchConfig.stale_seconds' default), it is stopped or dead.
SILENT_SECONDS = 30.0


def _aware(value: datetime | None) -> datetime | None:
    if value is None:
        return None
    return value if value.tzinfo is not None else value.replace(tzinfo=UTC)


def suspicion(
    *,
    state: str,
    last_heartbeat: datetime | None,
    job: Any | None,
    now: datetime,
) -> dict[str, Any]:
    """A worker's suspect, suspect_reason and job_seconds, from its RQ state and the RQ job
    it is working on (None when idle)."""
    started = _aware(getattr(job, "started_at", None))
    seconds = None if started is None else max((now - started).total_seconds(), 0.0)
    flag = (getattr(job, "meta", None) or {}).get(STRAGGLER_META)
    if isinstance(flag, dict):
        running = "" if seconds is None else f"has run {seconds:.0f} s, "
        limit = float(flag.get("limit_seconds") or 0.0)
        reason = f"its job {running}past the {limit:.0f} s its run expects; a backup was sent"
        return {"suspect": True, "suspect_reason": reason, "job_seconds": seconds}
    beat = _aware(last_heartbeat)
    if state == "busy" and beat is not None:
        silent = (now - beat).total_seconds()
        if silent > SILENT_SECONDS:
            reason = f"busy, but no heartbeat for {silent:.0f} s"
            return {"suspect": True, "suspect_reason": reason, "job_seconds": seconds}
    return {"suspect": False, "suspect_reason": None, "job_seconds": seconds}


def fleet_status(redis_url: str, queue_name: str, session: Any) -> FleetOut:
    """Workers serving `queue_name`, its depth and failed jobs; Unavailable if Redis is down."""
    from redis.exceptions import RedisError
    from rq import Worker
    from rq.registry import FailedJobRegistry, StartedJobRegistry

    from dispatch.connection import fetch_jobs, job_queue, redis_connection

    connection = redis_connection(redis_url, role="api")
    try:
        queue = job_queue(connection, queue_name)
        workers = Worker.all(queue=queue)
        failed = FailedJobRegistry(queue=queue)
        failed_ids = failed.get_job_ids(0, FAILED_SHOWN - 1)
        failed_jobs = [job for job in fetch_jobs(connection, failed_ids) if job is not None]
        depth = queue.count
        started = StartedJobRegistry(queue=queue).count
        failed_count = failed.count
        current = [w.get_current_job_id() for w in workers]
        busy = [job_id for job_id in current if job_id]
        jobs = dict(zip(busy, fetch_jobs(connection, busy), strict=True))
        now = datetime.now(UTC)
        rows = []
        for w, job_id in zip(workers, current, strict=True):
            state = str(w.get_state())
            rows.append(
                {
                    "name": w.name,
                    "state": state,
                    "current_job": job_id,
                    "successful_jobs": int(w.successful_job_count or 0),
                    "failed_jobs": int(w.failed_job_count or 0),
                    "working_seconds": float(w.total_working_time or 0.0),
                    "hostname": w.hostname,
                    "pid": w.pid,
                    "queues": list(w.queue_names()),
                    "last_heartbeat": _aware(w.last_heartbeat),
                    "birth": _aware(w.birth_date),
                    **suspicion(
                        state=state,
                        last_heartbeat=w.last_heartbeat,
                        job=jobs.get(job_id) if job_id else None,
                        now=now,
                    ),
                }
            )
        failures = []
        for job in failed_jobs:
            latest = job.latest_result()
            error = getattr(latest, "exc_string", None)
            failures.append(
                FailedJobOut(
                    id=job.id,
                    description=job.description,
                    error=last_line(error) if error else None,
                    ended_at=_aware(job.ended_at),
                )
            )
    except RedisError as error:
        raise Unavailable(f"redis unreachable at REDIS_URL: {error}") from None
    finally:
        connection.close()
    counts = evaluations_by_worker(session=session, names=[r["name"] for r in rows])
    return FleetOut(
        backend="rq",
        queue=queue_name,
        queue_depth=depth,
        started_jobs=started,
        workers=[WorkerOut(**r, evaluations_done=counts.get(r["name"], 0)) for r in rows],
        failed_count=failed_count,
        failed_jobs=failures,
    )


@router.get("/fleet", response_model=FleetOut, responses=errors(503), summary="Workers and queue")
def fleet(settings: SettingsDep, session: SessionDep) -> FleetOut:
    """RQ's view of the fleet: each worker's state, current job (and how long it has run),
    jobs done (RQ counts jobs, each a batch) and the evaluations the database records under
    its name, last heartbeat, and whether it is suspect (its job makes no progress: flagged
    a straggler by its coordinator, or the worker stopped beating); the queue depth and the
    newest failed jobs with their errors. Without REDIS_URL the backend is "local" and no
    workers are listed."""
    if not settings.redis_url:
        return FleetOut(
            backend="local",
            queue=settings.queue,
            message="REDIS_URL is not set: each coordinator evaluates in its own local "
            "process pool; there are no workers to list",
            queue_depth=0,
            started_jobs=0,
            workers=[],
            failed_count=0,
            failed_jobs=[],
        )
    return fleet_status(settings.redis_url, settings.queue, session)
