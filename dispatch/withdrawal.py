"""Withdrawn RQ jobs: off the queue and out of Redis, or stopped on their worker first."""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from redis import Redis
    from rq import Queue

__all__ = ["STOP_WATCH_SECONDS", "Withdrawal"]

# How long a stopped job is watched for its worker to let go of it before it is deleted.
STOP_WATCH_SECONDS = 120.0


class Withdrawal:
    """Jobs a coordinator takes back, and the stopped ones it waits to delete.

    A queued job is deleted from Redis; a started one is stopped (RQ's stop-job command:
    its worker kills the work horse and takes the next job), then deleted once its worker
    has let go of it, so the failed-job registry keeps real failures only.
    """

    def __init__(self, connection: Redis, queue: Queue, serializer: Any) -> None:
        self.connection = connection
        self.queue = queue
        self.serializer = serializer
        self.stopping: dict[str, float] = {}  # withdrawn started jobs -> when stopped

    def withdraw(self, ids: list[str]) -> None:
        """Take the jobs back: queued ones deleted, started ones stopped (then deleted)."""
        from rq.command import send_stop_job_command
        from rq.exceptions import InvalidJobOperation
        from rq.job import JobStatus

        from dispatch.connection import fetch_jobs

        # Off the queue list first, each removal atomic: a job removed there was taken by
        # no worker, and never starts. One a worker took meanwhile is handled as it is
        # found next: stopped if it started, deleted if not (a worker then skips it).
        with self.connection.pipeline(transaction=False) as pipe:
            for job_id in ids:
                pipe.lrem(self.queue.key, 0, job_id)
            removed = pipe.execute()
        waiting = (JobStatus.QUEUED, JobStatus.SCHEDULED, JobStatus.DEFERRED)
        for job_id, job, off_queue in zip(
            ids, fetch_jobs(self.connection, ids), removed, strict=True
        ):
            if job is None:
                continue
            try:
                status = job.get_status(refresh=not off_queue)
            except InvalidJobOperation:
                continue  # gone meanwhile
            if off_queue or status in waiting:
                job.delete(remove_from_queue=False)  # out of Redis: it never starts
            elif status == JobStatus.STARTED:
                try:
                    send_stop_job_command(self.connection, job_id, serializer=self.serializer)
                except InvalidJobOperation:
                    continue  # on no worker yet, or just finished: left to end unread
                self.stopping[job_id] = time.monotonic()

    def clear_stopped(self) -> None:
        # A stopped job lands in the failed-job registry: it is deleted once its worker
        # has let go of it, so that registry keeps real failures only.
        from rq.job import JobStatus

        from dispatch.connection import fetch_jobs

        ended = (JobStatus.STOPPED, JobStatus.FAILED, JobStatus.FINISHED, JobStatus.CANCELED)
        ids = list(self.stopping)
        now = time.monotonic()
        for job_id, job in zip(ids, fetch_jobs(self.connection, ids), strict=True):
            if job is None:
                del self.stopping[job_id]
            elif job.get_status(refresh=False) in ended:
                job.delete()
                del self.stopping[job_id]
            elif now - self.stopping[job_id] > STOP_WATCH_SECONDS:
                del self.stopping[job_id]
