"""GET /fleet: the RQ workers, the queue and its failed jobs, from RQ's own registries."""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Any

from fastapi import APIRouter

from api.deps import SessionDep, SettingsDep
from api.exceptions import Unavailable
from api.queries import evaluations_by_worker
from api.schemas import FailedJobOut, FleetOut, WorkerOut, errors
from dispatch.interfaces import last_line

__all__ = ["FAILED_SHOWN", "fleet_status", "router"]

router = APIRouter(tags=["fleet"])

FAILED_SHOWN = 20


def _aware(value: datetime | None) -> datetime | None:
    if value is None:
        return None
    return value if value.tzinfo is not None else value.replace(tzinfo=UTC)


def fleet_status(redis_url: str, queue_name: str, session: Any) -> FleetOut:
    """Workers serving `queue_name`, its depth and failed jobs; Unavailable if Redis is down."""
    from redis.exceptions import RedisError
    from rq import Worker
    from rq.registry import FailedJobRegistry, StartedJobRegistry

    from dispatch.connection import fetch_jobs, job_queue, redis_connection

    connection = redis_connection(redis_url, timeout=5, connect_timeout=3)
    try:
        queue = job_queue(connection, queue_name)
        workers = Worker.all(queue=queue)
        failed = FailedJobRegistry(queue=queue)
        failed_ids = failed.get_job_ids(0, FAILED_SHOWN - 1)
        failed_jobs = [job for job in fetch_jobs(connection, failed_ids) if job is not None]
        depth = queue.count
        started = StartedJobRegistry(queue=queue).count
        failed_count = failed.count
        rows = []
        for w in workers:
            rows.append(
                {
                    "name": w.name,
                    "state": str(w.get_state()),
                    "current_job": w.get_current_job_id(),
                    "successful_jobs": int(w.successful_job_count or 0),
                    "failed_jobs": int(w.failed_job_count or 0),
                    "working_seconds": float(w.total_working_time or 0.0),
                    "hostname": w.hostname,
                    "pid": w.pid,
                    "queues": list(w.queue_names()),
                    "last_heartbeat": _aware(w.last_heartbeat),
                    "birth": _aware(w.birth_date),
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
    """RQ's view of the fleet: each worker's state, current job, jobs done (RQ counts jobs,
    each a batch) and the evaluations the database records under its name, last heartbeat;
    the queue depth and the newest failed jobs with their errors. Without REDIS_URL the
    backend is "local" and no workers are listed."""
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
