"""The one place that opens a Redis connection and an RQ queue with the JSON serializer."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from datetime import datetime
from typing import Any

from redis import Redis
from rq import Queue
from rq.job import Job
from rq.results import Result
from rq.serializers import JSONSerializer
from rq.utils import str_to_date

__all__ = [
    "JOB_SERIALIZER",
    "JobFields",
    "fetch_jobs",
    "job_fields",
    "job_queue",
    "latest_results",
    "redis_connection",
]

# Payloads and results are plain JSON, never pickles: a worker of another version (or
# language) can read them, and nothing in Redis can run code when it is loaded.
JOB_SERIALIZER = JSONSerializer


def redis_connection(
    url: str, *, timeout: float | None = None, connect_timeout: float | None = None
) -> Redis:
    """A client for `url`; timeouts in seconds, None for redis-py's own (none, or the URL's).

    A worker passes none: its blocking dequeue waits longer than any socket timeout.
    """
    options: dict[str, Any] = {}
    if timeout is not None:
        options["socket_timeout"] = timeout
    if connect_timeout is not None:
        options["socket_connect_timeout"] = connect_timeout
    return Redis.from_url(url, **options)


def job_queue(connection: Redis, name: str) -> Queue:
    """The RQ queue `name` on `connection`, JSON-serialised like every gaitlab job."""
    return Queue(name, connection=connection, serializer=JOB_SERIALIZER)


def fetch_jobs(connection: Redis, ids: Sequence[str]) -> list[Job | None]:
    """The jobs with these ids, in order; None for each one Redis no longer holds.

    A job hash without its data (a heartbeat or a meta write that landed after Redis lost
    the job) counts as missing too: rq's fetch_many would raise NoSuchJobError for it.
    """
    from rq.exceptions import NoSuchJobError

    try:
        jobs: list[Job | None] = Job.fetch_many(
            list(ids), connection=connection, serializer=JOB_SERIALIZER
        )
    except NoSuchJobError:
        jobs = []
        for job_id in ids:
            try:
                jobs.extend(
                    Job.fetch_many([job_id], connection=connection, serializer=JOB_SERIALIZER)
                )
            except NoSuchJobError:
                jobs.append(None)
    return jobs


@dataclass(frozen=True)
class JobFields:
    """What a coordinator's poll needs of a job: its status and when it last showed life."""

    status: str
    started_at: datetime | None = None
    last_heartbeat: datetime | None = None


def job_fields(connection: Redis, ids: Sequence[str]) -> list[JobFields | None]:
    """Status, start and last heartbeat of each job, in one round trip (a pipeline of
    HMGETs: the payload is never read); None for a job Redis no longer holds, or holds
    without its status (a heartbeat that landed after Redis lost the job)."""
    if not ids:
        return []
    with connection.pipeline(transaction=False) as pipe:
        for job_id in ids:
            pipe.hmget(
                Job.redis_job_namespace_prefix + job_id, "status", "started_at", "last_heartbeat"
            )
        replies = pipe.execute()
    found: list[JobFields | None] = []
    for status, started, beat in replies:
        if status is None:
            found.append(None)
            continue
        found.append(
            JobFields(
                status.decode(),
                str_to_date(started) if started else None,
                str_to_date(beat) if beat else None,
            )
        )
    return found


def latest_results(connection: Redis, ids: Sequence[str]) -> list[Result | None]:
    """Each job's latest result (RQ's result stream), in one round trip; None where the
    stream is gone (the result expired, or Redis lost it)."""
    if not ids:
        return []
    with connection.pipeline(transaction=False) as pipe:
        for job_id in ids:
            pipe.xrevrange(Result.get_key(job_id), "+", "-", count=1)
        replies = pipe.execute()
    found: list[Result | None] = []
    for job_id, reply in zip(ids, replies, strict=True):
        if not reply:
            found.append(None)
            continue
        result_id, payload = reply[0]
        found.append(
            Result.restore(
                job_id,
                result_id.decode(),
                payload,
                connection=connection,
                serializer=JOB_SERIALIZER,
            )
        )
    return found
