"""The RQ backend: jobs on a Redis queue, JSON-serialised, served by `gaitlab worker`s."""

from __future__ import annotations

import logging
import time
import uuid
from datetime import UTC, datetime
from typing import TYPE_CHECKING, Any

from dispatch.exceptions import JobFailed, JobTimeout, QueueUnavailable
from dispatch.functions import EVALUATE_BATCH
from dispatch.interfaces import Backend, JobState, Outcome, last_line

if TYPE_CHECKING:
    from rq.job import Job

__all__ = ["RQDispatcher"]

log = logging.getLogger("gaitlab.dispatch")


def _live(job: Job) -> bool:
    """Whether a job is queued, running or finished: one to adopt, not to send again."""
    from rq.job import JobStatus

    live = (
        JobStatus.QUEUED,
        JobStatus.STARTED,
        JobStatus.FINISHED,
        JobStatus.SCHEDULED,
        JobStatus.DEFERRED,
    )
    return job.get_status(refresh=False) in live


def _exc_text(job: Job) -> str:
    return str(getattr(job.latest_result(), "exc_string", None) or "job failed")


class RQDispatcher:
    """Jobs on an RQ queue, for the coordinator's batches and the API's single jobs.

    Job ids are deterministic: a coordinator resuming a run finds the jobs its predecessor
    sent, and the API finds the render it started before. RQ is not trusted to be
    lossless: a batch missing from Redis (a restart lost it), started by a worker that
    stopped sending heartbeats, or taken off the queue and never started is reported
    `lost`, and the coordinator sends its evaluations again under a new id.
    """

    backend: Backend = "rq"

    def __init__(
        self,
        redis_url: str,
        *,
        queue: str = "gaitlab",
        job_timeout: float = 600,
        max_attempts: int = 3,
        stale_seconds: float = 30,
        result_ttl: int = 3600,
        job_function: str = EVALUATE_BATCH,
    ) -> None:
        from dispatch.connection import JOB_SERIALIZER, job_queue, redis_connection

        self.job_function = job_function
        self.connection = redis_connection(redis_url, timeout=10, connect_timeout=5)
        self.serializer = JOB_SERIALIZER
        self.queue = job_queue(self.connection, queue)
        self.job_timeout = int(job_timeout)
        self.max_attempts = max_attempts
        self.stale_seconds = stale_seconds
        self.result_ttl = result_ttl
        self._jobs: dict[str, float] = {}  # job id -> time submitted
        self._unsent: dict[str, dict[str, Any]] = {}  # Redis was down when they were submitted
        self._off_queue: dict[str, float] = {}  # queued jobs seen missing from the queue list

    def _fetch(self, ids: list[str]) -> list[Job | None]:
        from dispatch.connection import fetch_jobs

        return fetch_jobs(self.connection, ids)

    # The coordinator's face: batches of `job_function`, each outcome reported once.

    def submit(self, job_id: str, payload: dict[str, Any]) -> None:
        from redis.exceptions import RedisError

        try:
            self._enqueue(job_id, payload)
        except RedisError as error:
            log.warning("redis unavailable (%s); job %s will be sent later", error, job_id)
            self._unsent[job_id] = payload

    def _enqueue(self, job_id: str, payload: dict[str, Any]) -> None:
        from rq import Retry

        existing = self._fetch([job_id])[0]
        if existing is None or not _live(existing):
            self.queue.enqueue_call(
                self.job_function,
                args=(payload,),
                job_id=job_id,
                timeout=self.job_timeout,
                result_ttl=self.result_ttl,
                failure_ttl=self.result_ttl * 24,
                retry=Retry(max=self.max_attempts - 1) if self.max_attempts > 1 else None,
                description=f"gaitlab batch {job_id} ({len(payload['items'])} evaluations)",
            )
        self._jobs[job_id] = time.monotonic()

    def pending(self) -> int:
        return len(self._jobs) + len(self._unsent)

    def configure(self, dispatch: Any) -> None:
        """Take a run's DispatchConfig (timeout, attempts, stale limit) before driving it."""
        self.job_timeout = int(dispatch.job_timeout)
        self.max_attempts = int(dispatch.max_attempts)
        self.stale_seconds = float(dispatch.stale_seconds)

    def _stale(self, job: Job) -> bool:
        beat = job.last_heartbeat or job.started_at
        if beat is None:
            return False
        if beat.tzinfo is None:
            beat = beat.replace(tzinfo=UTC)
        return (datetime.now(UTC) - beat).total_seconds() > self.stale_seconds

    def collect(self, timeout: float) -> list[Outcome]:
        from redis.exceptions import RedisError

        try:
            outcomes = self._collect()
        except RedisError as error:
            # Redis is down or restarting: keep waiting; what it lost shows up as `lost`
            # (job missing) once it answers again.
            log.warning("redis unavailable: %s", error)
            time.sleep(max(timeout, 1.0))
            return []
        if not outcomes:
            time.sleep(timeout)
        return outcomes

    def _collect(self) -> list[Outcome]:
        for job_id, payload in list(self._unsent.items()):
            self._enqueue(job_id, payload)
            del self._unsent[job_id]
        outcomes: list[Outcome] = []
        ids = list(self._jobs)
        if ids:
            for job_id, job in zip(ids, self._fetch(ids), strict=True):
                outcome = self._outcome(job_id, job)
                if outcome is not None:
                    del self._jobs[job_id]
                    self._off_queue.pop(job_id, None)
                    outcomes.append(outcome)
        return outcomes

    def _outcome(self, job_id: str, job: Job | None) -> Outcome | None:
        from rq.job import JobStatus

        if job is None:
            return Outcome(job_id, "lost", error="job vanished from Redis")
        status = job.get_status(refresh=False)
        if status == JobStatus.FINISHED:
            result = job.return_value()
            if result is None:  # finished but its result expired or was lost
                return Outcome(job_id, "lost", error="result missing")
            return Outcome(job_id, "finished", result=result)
        if status == JobStatus.FAILED:
            return Outcome(job_id, "failed", error=_exc_text(job).strip())
        if status in (JobStatus.STOPPED, JobStatus.CANCELED):
            return Outcome(job_id, "lost", error=f"job {status}")
        if status == JobStatus.STARTED and self._stale(job):
            return Outcome(job_id, "lost", error="worker stopped sending heartbeats")
        if status == JobStatus.QUEUED:
            if self._stranded(job_id):
                return Outcome(job_id, "lost", error="job taken off the queue but never started")
        else:
            self._off_queue.pop(job_id, None)
        return None

    def _stranded(self, job_id: str) -> bool:
        # A worker killed between taking a job and starting it leaves the job "queued" in
        # RQ's intermediate list, where no other worker looks for it.
        if self.connection.lpos(self.queue.key, job_id) is not None:
            self._off_queue.pop(job_id, None)
            return False
        first = self._off_queue.setdefault(job_id, time.monotonic())
        return time.monotonic() - first > self.stale_seconds

    def forget_all(self) -> None:
        self._jobs.clear()
        self._unsent.clear()
        self._off_queue.clear()

    # The API's face: one job waited for, or started by id and polled. Redis errors
    # become QueueUnavailable: the API has no later to send a job in.

    def _fetch_one(self, job_id: str) -> Job | None:
        from redis.exceptions import RedisError

        try:
            return self._fetch([job_id])[0]
        except RedisError as error:
            raise QueueUnavailable(f"redis unreachable: {error}") from None

    def _enqueue_one(
        self, job_id: str, function: str, payload: dict[str, Any], timeout: float
    ) -> None:
        from redis.exceptions import RedisError

        try:
            self.queue.enqueue_call(
                function,
                args=(payload,),
                job_id=job_id,
                timeout=max(int(timeout), 1),
                result_ttl=self.result_ttl,
                failure_ttl=self.result_ttl,
                description=f"gaitlab api {function}",
            )
        except RedisError as error:
            raise QueueUnavailable(f"redis unreachable: {error}") from None

    def run(self, function: str, payload: dict[str, Any], timeout: float) -> dict[str, Any]:
        job_id = f"gaitlab-api-{uuid.uuid4().hex}"
        self._enqueue_one(job_id, function, payload, timeout)
        deadline = time.monotonic() + timeout
        pause = 0.02
        while time.monotonic() < deadline:
            state = self.poll(job_id)
            if state.kind == "finished":
                assert state.result is not None
                return state.result
            if state.kind == "failed":
                raise JobFailed(f"the job failed: {last_line(state.error or '')}")
            if state.kind == "missing":
                raise JobFailed("the job vanished from Redis")
            time.sleep(pause)
            pause = min(pause * 1.5, 0.25)
        self._abandon(job_id)
        raise JobTimeout(f"the job did not finish within {timeout:g} s")

    def _abandon(self, job_id: str) -> None:
        from redis.exceptions import RedisError
        from rq.command import send_stop_job_command
        from rq.exceptions import InvalidJobOperation
        from rq.job import JobStatus

        job = self._fetch_one(job_id)
        if job is None:
            return
        try:
            if job.get_status() == JobStatus.STARTED:
                send_stop_job_command(self.connection, job_id, serializer=self.serializer)
            else:
                job.cancel()
        except (RedisError, InvalidJobOperation):
            pass  # finished meanwhile, or Redis went away: nothing left to stop

    def start(self, job_id: str, function: str, payload: dict[str, Any], timeout: float) -> None:
        """Enqueue `function(payload)` as `job_id`, unless that job is queued, running or done."""
        job = self._fetch_one(job_id)
        if job is not None:
            if _live(job):
                return
            job.delete()
        self._enqueue_one(job_id, function, payload, timeout)

    def poll(self, job_id: str) -> JobState:
        from rq.job import JobStatus

        job = self._fetch_one(job_id)
        if job is None:
            return JobState("missing")
        status = job.get_status(refresh=False)
        if status == JobStatus.FINISHED:
            result = job.return_value()
            if not isinstance(result, dict):
                return JobState("missing")  # its result expired: do it again
            return JobState("finished", result=result)
        if status == JobStatus.FAILED:
            return JobState("failed", error=_exc_text(job))
        if status in (JobStatus.STOPPED, JobStatus.CANCELED):
            return JobState("failed", error=f"job {status}")
        return JobState("running")

    def close(self) -> None:
        self._jobs.clear()
        self.connection.close()
