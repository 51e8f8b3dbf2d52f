"""The RQ backend: jobs on a Redis queue, JSON-serialised, served by `gaitlab worker`s."""

from __future__ import annotations

import logging
import time
import uuid
from collections.abc import Iterable, Sequence
from contextlib import suppress
from datetime import UTC, datetime
from typing import TYPE_CHECKING, Any

from core.outages import Outage
from dispatch.enqueue import JobShape, JobWriter
from dispatch.exceptions import JobFailed, JobTimeout, QueueUnavailable
from dispatch.functions import EVALUATE_BATCH
from dispatch.inflight import batch_description
from dispatch.interfaces import Backend, JobState, Outcome, last_line
from dispatch.polling import SCAN_SECONDS, JobWatch, exc_text
from dispatch.wake import Wake, ended_key, wake_channel
from dispatch.withdrawal import Withdrawal

if TYPE_CHECKING:
    from rq.job import Job

__all__ = ["SCAN_SECONDS", "STRAGGLER_META", "RQDispatcher"]

log = logging.getLogger("gaitlab.dispatch")

# The job.meta key under which a coordinator notes a straggling job (read by GET /fleet).
STRAGGLER_META = "gaitlab_straggler"

# How long a count of the workers on the queue (RQ's registry) is taken as current.
WORKERS_SECONDS = 10.0

# A job in one of these is adopted, not sent again: queued, running or finished.
_LIVE = frozenset({"queued", "started", "finished", "scheduled", "deferred"})


def _live(job: Job) -> bool:
    """Whether a job is queued, running or finished: one to adopt, not to send again."""
    status = job.get_status(refresh=False)
    return getattr(status, "value", status) in _LIVE


class RQDispatcher:
    """Jobs on an RQ queue, for the coordinator's batches and the API's single jobs.

    Job ids are deterministic: a coordinator resuming a run finds the jobs its predecessor
    sent, and the API finds the render it started before. RQ is not trusted to be
    lossless: a batch missing from Redis (a restart lost it), started by a worker that
    stopped sending heartbeats, or taken off the queue and never started is reported
    `lost`, and the coordinator sends its evaluations again under a new id.

    Polls are cheap and paced (`collect`): at most one per `timeout`, each taking the
    ids the workers pushed on this dispatcher's list of ends with their statuses and
    results (one script call; RQ's finished and failed registries are read as well only
    while jobs adopted from another dispatcher are out), and every SCAN_SECONDS the queue
    list and the status fields of the jobs not on it (dispatch.polling.JobWatch).
    A batch of jobs goes out in one pipeline (`submit_many`), each job's hash written as
    RQ's enqueue writes it, at a fraction of its cost (dispatch.enqueue).

    A withdrawn batch is deleted from Redis if it is still queued; a started one is
    stopped (RQ's stop-job command: its worker kills the work horse and takes the next
    job), then deleted once its worker has let go of it, so the failed-job registry
    keeps real failures only.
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
        self.connection = redis_connection(redis_url, role="coordinator")
        self.serializer = JOB_SERIALIZER
        self.queue = job_queue(self.connection, queue)
        self.job_timeout = int(job_timeout)
        self.max_attempts = max_attempts
        self.stale_seconds = stale_seconds
        self.result_ttl = result_ttl
        self.wake = Wake(redis_url, wake_channel())  # the ends its workers announce
        self.watch = JobWatch(
            self.connection,
            self.queue,
            stale_seconds=stale_seconds,
            ended_key=ended_key(self.wake.channel),
        )
        self._jobs = self.watch.jobs  # job id -> time submitted, until reported
        self._unsent: dict[str, dict[str, Any]] = {}  # Redis was down when they were submitted
        self.writer = JobWriter(self.queue)
        self.withdrawal = Withdrawal(self.connection, self.queue, self.serializer)
        self._stopping = self.withdrawal.stopping  # withdrawn started jobs -> when stopped
        self._polled = -1e9  # monotonic time of the last poll
        self._workers = (0, -WORKERS_SECONDS)  # (count, monotonic time it was read)
        # Logged when it starts and when it ends, not at every poll that finds Redis away.
        self.outage = Outage("Redis", log)

    def _fetch(self, ids: list[str]) -> list[Job | None]:
        from dispatch.connection import fetch_jobs

        return fetch_jobs(self.connection, ids)

    # The coordinator's face: batches of `job_function`, each outcome reported once.

    def submit(self, job_id: str, payload: dict[str, Any]) -> None:
        self.submit_many([(job_id, payload)])

    def submit_many(self, jobs: Sequence[tuple[str, dict[str, Any]]]) -> None:
        from redis.exceptions import RedisError

        try:
            self._enqueue(jobs)
        except RedisError as error:
            self.outage.failed(error, "jobs are sent once it answers")
            for job_id, payload in jobs:
                self._unsent[job_id] = payload
        else:
            self.outage.answered()

    def _enqueue(self, jobs: Sequence[tuple[str, dict[str, Any]]]) -> None:
        """Send the jobs Redis holds no live copy of, in one pipeline; adopt the others."""
        from dispatch.connection import fetch_jobs, job_fields

        if not jobs:
            return
        self.wake.listen()  # before any of them can end
        ids = [job_id for job_id, _ in jobs]
        for job_id in ids:
            self._stopping.pop(job_id, None)  # sent again (a resumed run): not to be deleted
        states = job_fields(self.connection, ids)
        dead = [
            i for i, f in zip(ids, states, strict=True) if f is not None and f.status not in _LIVE
        ]
        for job in fetch_jobs(self.connection, dead):
            if job is not None:
                job.delete()  # stopped or failed before: out of its registry first
        shape = JobShape(
            self.job_function,
            timeout=self.job_timeout,
            result_ttl=self.result_ttl,
            failure_ttl=self.result_ttl * 24,
            retries=max(0, self.max_attempts - 1),
            wake=self.wake.channel,
        )
        fresh = [
            (job_id, payload, batch_description(job_id, len(payload["items"])))
            for (job_id, payload), f in zip(jobs, states, strict=True)
            if f is None or f.status not in _LIVE
        ]
        # Before they are written: a worker may end one at once. No job out: a new round.
        self.wake.expect([job_id for job_id, _, _ in fresh], new_round=not self._jobs)
        self.writer.write(self.connection, shape, fresh)
        sent = {job_id for job_id, _, _ in fresh}
        # Adopted (another dispatcher's, or ours sent before): their ends go to the list
        # their meta names, so the polls look for them in RQ's registries too.
        self.watch.add(ids, silent=[job_id for job_id in ids if job_id not in sent])
        for job_id in ids:
            self._unsent.pop(job_id, None)

    def pending(self) -> int:
        return len(self._jobs) + len(self._unsent)

    def workers(self) -> int:
        """The workers registered on the queue (RQ's registry), read every WORKERS_SECONDS."""
        from redis.exceptions import RedisError
        from rq import Worker

        count, read = self._workers
        now = time.monotonic()
        if now - read >= WORKERS_SECONDS:
            with suppress(RedisError):  # Redis is away: the count last read stands
                count = Worker.count(connection=self.connection, queue=self.queue)
            self._workers = (count, now)
        return max(1, count)

    def configure(self, dispatch: Any) -> None:
        """Take a run's DispatchConfig (timeout, attempts, stale limit) before driving it."""
        self.job_timeout = int(dispatch.job_timeout)
        self.max_attempts = int(dispatch.max_attempts)
        self.stale_seconds = float(dispatch.stale_seconds)
        self.watch.stale_seconds = self.stale_seconds

    def collect(self, timeout: float) -> list[Outcome]:
        """What ended since the last poll; polls are `timeout` apart at least, results or
        not, so that what ends meanwhile comes in as one lot (a poll costs about the same
        for one finished job as for a hundred, and so does the coordinator's write). The
        wait ends sooner once the round's last job out has announced its end (dispatch.wake):
        a round's last job is read as it ends, not at the next poll."""
        from redis.exceptions import RedisError

        wait = self._polled + timeout - time.monotonic()
        if wait > 0:
            self.wake.wait(wait, self._jobs)
        self._polled = time.monotonic()
        try:
            outcomes = self._collect()
        except RedisError as error:
            # Redis is down or restarting: keep waiting; what it lost shows up as `lost`
            # (job missing) once it answers again.
            self.outage.failed(error, "the coordinator waits; what it lost is sent again")
            time.sleep(max(timeout, 1.0))
            return []
        self.outage.answered()
        return outcomes

    def _collect(self) -> list[Outcome]:
        if self._unsent:
            self._enqueue(list(self._unsent.items()))
        if self._stopping:
            self.withdrawal.clear_stopped()
        return self.watch.poll()

    def _drop(self, job_id: str) -> None:
        self.watch.drop(job_id)
        self._unsent.pop(job_id, None)

    def running(self) -> dict[str, float]:
        return self.watch.running()

    def mark_straggler(self, job_id: str, *, limit_seconds: float) -> None:
        from redis.exceptions import RedisError
        from rq.job import JobStatus

        try:
            job = self._fetch([job_id])[0]
            # Only a job still running: meta written to a finished job's expired hash
            # would leave a stray key behind.
            if job is None or job.get_status(refresh=False) != JobStatus.STARTED:
                return
            job.meta[STRAGGLER_META] = {
                "limit_seconds": round(limit_seconds, 3),
                "flagged_at": datetime.now(UTC).isoformat(),
            }
            job.save_meta()
        except RedisError as error:
            self.outage.failed(error, f"straggler {job_id} not flagged")

    def cancel(self, job_ids: Iterable[str]) -> None:
        from redis.exceptions import RedisError

        ids = [i for i in dict.fromkeys(job_ids) if i in self._jobs or i in self._unsent]
        sent = [i for i in ids if i in self._jobs]
        for job_id in ids:
            self._drop(job_id)
        if not sent:
            return
        self.wake.forget(sent)
        try:
            self.withdrawal.withdraw(sent)
        except RedisError as error:
            # What could not be withdrawn runs to its end unread: it counts nowhere.
            if not self.outage.failed(error, f"{len(sent)} jobs not withdrawn"):
                log.info("%d jobs not withdrawn: Redis is unreachable", len(sent))

    def forget_all(self) -> None:
        self.cancel([*self._jobs, *self._unsent])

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
            return JobState("failed", error=exc_text(job))
        if status in (JobStatus.STOPPED, JobStatus.CANCELED):
            return JobState("failed", error=f"job {status}")
        return JobState("running")

    def close(self) -> None:
        from redis.exceptions import RedisError

        if self._stopping:
            with suppress(RedisError):  # Redis is gone: nothing left to tidy there
                self.withdrawal.clear_stopped()
        self._jobs.clear()
        self._unsent.clear()
        self.wake.shut()
        self.connection.close()
