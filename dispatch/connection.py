"""The one place that opens a Redis connection and an RQ queue with the JSON serializer."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from redis import Redis
from rq import Queue
from rq.job import Job
from rq.serializers import JSONSerializer

__all__ = ["JOB_SERIALIZER", "fetch_jobs", "job_queue", "redis_connection"]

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
