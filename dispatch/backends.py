"""Dispatch backends behind one interface: a local process pool, or an RQ queue on Redis."""

from __future__ import annotations

import importlib
import logging
import multiprocessing
import os
import time
import traceback
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Any, Literal, Protocol

from dispatch.functions import EVALUATE_BATCH

__all__ = [
    "JOB_FUNCTION",
    "Dispatcher",
    "LocalDispatcher",
    "Outcome",
    "RQDispatcher",
]

log = logging.getLogger("gaitlab.dispatch")

JOB_FUNCTION = EVALUATE_BATCH  # the default job: a batch of pair evaluations


@dataclass(frozen=True)
class Outcome:
    """What became of a submitted job: its result, its final error, or its loss."""

    job_id: str
    kind: Literal["finished", "failed", "lost"]
    result: dict[str, Any] | None = None
    error: str | None = None


class Dispatcher(Protocol):
    """Submits batch jobs and reports each one's outcome exactly once."""

    def submit(self, job_id: str, payload: dict[str, Any]) -> None: ...

    def collect(self, timeout: float) -> list[Outcome]: ...

    def pending(self) -> int: ...

    def configure(self, dispatch: Any) -> None: ...

    def forget_all(self) -> None: ...

    def close(self) -> None: ...


def _run_by_name(name: str, payload: dict[str, Any]) -> dict[str, Any]:
    module, _, function = name.rpartition(".")
    result: dict[str, Any] = getattr(importlib.import_module(module), function)(payload)
    return result


def _warm_up() -> None:
    # Import the job's module (and pybullet) once per pool process, not per job.
    importlib.import_module(JOB_FUNCTION.rpartition(".")[0])


class LocalDispatcher:
    """The embedded default: a process pool inside the coordinator; retries failed jobs."""

    def __init__(
        self, workers: int = 0, *, max_attempts: int = 3, job_function: str = JOB_FUNCTION
    ) -> None:
        self.workers = workers or os.cpu_count() or 1
        self.max_attempts = max_attempts
        self.job_function = job_function
        self._pool = self._new_pool()
        self._futures: dict[Future[dict[str, Any]], tuple[str, dict[str, Any], int]] = {}

    def _new_pool(self) -> ProcessPoolExecutor:
        context = multiprocessing.get_context("spawn")  # no inherited threads or sockets
        return ProcessPoolExecutor(
            max_workers=self.workers, mp_context=context, initializer=_warm_up
        )

    def submit(self, job_id: str, payload: dict[str, Any]) -> None:
        self._submit(job_id, payload, 1)

    def _submit(self, job_id: str, payload: dict[str, Any], attempt: int) -> None:
        try:
            future = self._pool.submit(_run_by_name, self.job_function, payload)
        except BrokenProcessPool:
            # A pool process died (killed, or a crash in the physics): the executor is
            # unusable, so a new one takes over; the lost jobs come back as attempts.
            log.warning("local pool broken; starting a new one")
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = self._new_pool()
            future = self._pool.submit(_run_by_name, self.job_function, payload)
        self._futures[future] = (job_id, payload, attempt)

    def pending(self) -> int:
        return len(self._futures)

    def configure(self, dispatch: Any) -> None:
        """Take a run's DispatchConfig (attempts) before driving it."""
        self.max_attempts = int(dispatch.max_attempts)

    def collect(self, timeout: float) -> list[Outcome]:
        from concurrent.futures import FIRST_COMPLETED, wait

        if not self._futures:
            time.sleep(min(timeout, 0.05))
            return []
        done, _ = wait(list(self._futures), timeout=timeout, return_when=FIRST_COMPLETED)
        outcomes: list[Outcome] = []
        for future in done:
            job_id, payload, attempt = self._futures.pop(future)
            error = future.exception()
            if error is None:
                outcomes.append(Outcome(job_id, "finished", result=future.result()))
            elif attempt < self.max_attempts:
                self._submit(job_id, payload, attempt + 1)
            else:
                text = "".join(traceback.format_exception(error)).strip()
                outcomes.append(Outcome(job_id, "failed", error=text))
        return outcomes

    def forget_all(self) -> None:
        for future in self._futures:
            future.cancel()
        self._futures.clear()

    def close(self) -> None:
        self._pool.shutdown(wait=False, cancel_futures=True)
        self._futures.clear()


class RQDispatcher:
    """Batches as RQ jobs on a Redis queue, JSON-serialised, with deterministic ids.

    RQ is not trusted to be lossless: a job missing from Redis (a restart lost it) or a
    started job whose worker stopped sending heartbeats is reported `lost`, and the
    coordinator sends its evaluations again under a new id.
    """

    def __init__(
        self,
        redis_url: str,
        *,
        queue: str = "gaitlab",
        job_timeout: float = 600,
        max_attempts: int = 3,
        stale_seconds: float = 30,
        result_ttl: int = 3600,
        job_function: str = JOB_FUNCTION,
    ) -> None:
        from redis import Redis
        from rq import Queue
        from rq.serializers import JSONSerializer

        self.job_function = job_function
        self.connection = Redis.from_url(redis_url, socket_timeout=10, socket_connect_timeout=5)
        self.serializer = JSONSerializer
        self.queue = Queue(queue, connection=self.connection, serializer=self.serializer)
        self.job_timeout = int(job_timeout)
        self.max_attempts = max_attempts
        self.stale_seconds = stale_seconds
        self.result_ttl = result_ttl
        self._jobs: dict[str, float] = {}  # job id -> time submitted
        self._unsent: dict[str, dict[str, Any]] = {}  # Redis was down when they were submitted
        self._off_queue: dict[str, float] = {}  # queued jobs seen missing from the queue list

    def submit(self, job_id: str, payload: dict[str, Any]) -> None:
        from redis.exceptions import RedisError

        try:
            self._enqueue(job_id, payload)
        except RedisError as error:
            log.warning("redis unavailable (%s); job %s will be sent later", error, job_id)
            self._unsent[job_id] = payload

    def _enqueue(self, job_id: str, payload: dict[str, Any]) -> None:
        from rq import Retry
        from rq.job import Job, JobStatus

        # Job ids are deterministic: a coordinator resuming a run finds the jobs its
        # predecessor sent. One still queued, running or finished is adopted, not redone.
        existing = Job.fetch_many([job_id], connection=self.connection, serializer=self.serializer)[
            0
        ]
        if existing is not None and existing.get_status(refresh=False) in (
            JobStatus.QUEUED,
            JobStatus.STARTED,
            JobStatus.FINISHED,
            JobStatus.SCHEDULED,
            JobStatus.DEFERRED,
        ):
            self._jobs[job_id] = time.monotonic()
            return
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

    def _stale(self, job: Any) -> bool:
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
        from rq.job import Job, JobStatus

        for job_id, payload in list(self._unsent.items()):
            self._enqueue(job_id, payload)
            del self._unsent[job_id]
        outcomes: list[Outcome] = []
        ids = list(self._jobs)
        if ids:
            jobs = Job.fetch_many(ids, connection=self.connection, serializer=self.serializer)
            for job_id, job in zip(ids, jobs, strict=True):
                outcome = self._outcome(job_id, job, JobStatus)
                if outcome is not None:
                    del self._jobs[job_id]
                    self._off_queue.pop(job_id, None)
                    outcomes.append(outcome)
        return outcomes

    def _outcome(self, job_id: str, job: Any, status_enum: Any) -> Outcome | None:
        if job is None:
            return Outcome(job_id, "lost", error="job vanished from Redis")
        status = job.get_status(refresh=False)
        if status == status_enum.FINISHED:
            result = job.return_value()
            if result is None:  # finished but its result expired or was lost
                return Outcome(job_id, "lost", error="result missing")
            return Outcome(job_id, "finished", result=result)
        if status == status_enum.FAILED:
            latest = job.latest_result()
            error = getattr(latest, "exc_string", None) or "job failed"
            return Outcome(job_id, "failed", error=str(error).strip())
        if status in (status_enum.STOPPED, status_enum.CANCELED):
            return Outcome(job_id, "lost", error=f"job {status}")
        if status == status_enum.STARTED and self._stale(job):
            return Outcome(job_id, "lost", error="worker stopped sending heartbeats")
        if status == status_enum.QUEUED:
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

    def close(self) -> None:
        self._jobs.clear()
        self.connection.close()
