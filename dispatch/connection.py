"""The one place that opens a Redis connection and an RQ queue with the JSON serializer."""

from __future__ import annotations

from base64 import b64decode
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
    "JobResult",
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
    """What a coordinator's poll needs of a job: its status and when it last showed life
    (RQ's timestamps, parsed only when asked: only a started job's are)."""

    status: str
    started: bytes | None = None
    heartbeat: bytes | None = None

    @property
    def started_at(self) -> datetime | None:
        return str_to_date(self.started) if self.started else None

    @property
    def last_heartbeat(self) -> datetime | None:
        return str_to_date(self.heartbeat) if self.heartbeat else None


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
    return [
        None if status is None else JobFields(status.decode(), started or None, beat or None)
        for status, started, beat in replies
    ]


@dataclass(frozen=True)
class JobResult:
    """A job's latest result as RQ's result stream holds it: its type and return value."""

    type: Result.Type
    return_value: Any = None

    @property
    def successful(self) -> bool:
        return self.type == Result.Type.SUCCESSFUL


def latest_results(connection: Redis, ids: Sequence[str]) -> list[JobResult | None]:
    """Each job's latest result (RQ's result stream), in one round trip; None where the
    stream is gone (the result expired, or Redis lost it).

    Decoded as rq.results.Result.restore decodes an entry (its type; its return value,
    base64 of the serializer's bytes), without building the Result: that resolves the
    serializer against a runtime Protocol twice per result, most of a poll's CPU for a
    finished job. tests/dispatch checks the two readings agree on RQ's own entries.
    """
    if not ids:
        return []
    with connection.pipeline(transaction=False) as pipe:
        for job_id in ids:
            pipe.xrevrange(Result.get_key(job_id), "+", "-", count=1)
        replies = pipe.execute()
    found: list[JobResult | None] = []
    for reply in replies:
        if not reply:
            found.append(None)
            continue
        _, payload = reply[0]
        value = payload.get(b"return_value")
        found.append(
            JobResult(
                Result.Type(int(payload[b"type"])),
                None if value is None else JOB_SERIALIZER.loads(b64decode(value)),
            )
        )
    return found
