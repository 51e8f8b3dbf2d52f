"""Worker jobs the API starts itself (/evaluate, video rendering): on RQ, or a local pool.

With REDIS_URL the jobs go to the gaitlab queue like the coordinator's, by dotted name.
Without it they run in a small process pool inside the API (spawned children, so the API
process itself never imports pybullet).
"""

from __future__ import annotations

import importlib
import multiprocessing
import threading
import time
import traceback
import uuid
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures import TimeoutError as FutureTimeout
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Any, Literal, Protocol

from api.exceptions import JobFailed, JobTimeout, Unavailable

__all__ = ["JobState", "Jobs", "LocalJobs", "RQJobs", "last_line"]


@dataclass(frozen=True)
class JobState:
    kind: Literal["running", "finished", "failed", "missing"]
    result: dict[str, Any] | None = None
    error: str | None = None


class Jobs(Protocol):
    backend: Literal["rq", "local"]

    def run(self, function: str, payload: dict[str, Any], timeout: float) -> dict[str, Any]: ...

    def start(
        self, job_id: str, function: str, payload: dict[str, Any], timeout: float
    ) -> None: ...

    def poll(self, job_id: str) -> JobState: ...

    def close(self) -> None: ...


def last_line(text: str) -> str:
    lines = [line for line in text.strip().splitlines() if line.strip()]
    return lines[-1].strip() if lines else "job failed"


class ChildJobError(Exception):
    """A job's failure in a pool child, as its traceback text.

    Re-raised as plain text because the job's own exception may not survive pickling
    back to the parent (one whose __init__ takes keyword-only arguments does not), and
    an unpicklable result breaks the whole pool.
    """


def call_by_name(name: str, payload: dict[str, Any]) -> dict[str, Any]:
    module, _, function = name.rpartition(".")
    try:
        result: dict[str, Any] = getattr(importlib.import_module(module), function)(payload)
    except Exception as error:  # noqa: BLE001 - every failure goes back as text
        raise ChildJobError("".join(traceback.format_exception(error)).strip()) from None
    return result


def _error_text(error: BaseException) -> str:
    if isinstance(error, ChildJobError):
        return str(error)
    return "".join(traceback.format_exception(error)).strip()


class LocalJobs:
    """A lazily started process pool; background jobs are kept by id until they are read."""

    backend: Literal["rq", "local"] = "local"

    def __init__(self, workers: int = 1) -> None:
        self.workers = workers
        self._pool: ProcessPoolExecutor | None = None
        self._lock = threading.Lock()
        self._futures: dict[str, Future[dict[str, Any]]] = {}

    def _submit(self, function: str, payload: dict[str, Any]) -> Future[dict[str, Any]]:
        with self._lock:
            if self._pool is None:
                context = multiprocessing.get_context("spawn")
                self._pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=context)
            try:
                return self._pool.submit(call_by_name, function, payload)
            except BrokenProcessPool:  # a child died hard: start a fresh pool
                self._pool = None
        return self._submit(function, payload)

    def run(self, function: str, payload: dict[str, Any], timeout: float) -> dict[str, Any]:
        future = self._submit(function, payload)
        try:
            return future.result(timeout=timeout)
        except FutureTimeout:
            future.cancel()  # a job already running finishes in the background, unread
            raise JobTimeout(f"the job did not finish within {timeout:g} s") from None
        except Exception as error:  # noqa: BLE001 - the job's own failure, reported
            raise JobFailed(f"the job failed: {last_line(_error_text(error))}") from None

    def start(self, job_id: str, function: str, payload: dict[str, Any], timeout: float) -> None:
        with self._lock:
            if job_id in self._futures:
                return
        future = self._submit(function, payload)
        with self._lock:
            self._futures.setdefault(job_id, future)

    def poll(self, job_id: str) -> JobState:
        with self._lock:
            future = self._futures.get(job_id)
            if future is None:
                return JobState("missing")
            if not future.done():
                return JobState("running")
            del self._futures[job_id]
        error = future.exception()
        if error is None:
            return JobState("finished", result=future.result())
        return JobState("failed", error=_error_text(error))

    def close(self) -> None:
        with self._lock:
            if self._pool is not None:
                self._pool.shutdown(wait=False, cancel_futures=True)
                self._pool = None
            self._futures.clear()


class RQJobs:
    """Jobs on the RQ queue the fleet's workers serve (JSON serializer, as the coordinator)."""

    backend: Literal["rq", "local"] = "rq"

    def __init__(self, redis_url: str, *, queue: str, result_ttl: int = 3600) -> None:
        from redis import Redis
        from rq import Queue
        from rq.serializers import JSONSerializer

        self.connection = Redis.from_url(redis_url, socket_timeout=10, socket_connect_timeout=5)
        self.serializer = JSONSerializer
        self.queue = Queue(queue, connection=self.connection, serializer=self.serializer)
        self.result_ttl = result_ttl

    def _enqueue(self, job_id: str, function: str, payload: dict[str, Any], timeout: float) -> Any:
        from redis.exceptions import RedisError

        try:
            return self.queue.enqueue_call(
                function,
                args=(payload,),
                job_id=job_id,
                timeout=max(int(timeout), 1),
                result_ttl=self.result_ttl,
                failure_ttl=self.result_ttl,
                description=f"gaitlab api {function}",
            )
        except RedisError as error:
            raise Unavailable(f"redis unreachable: {error}") from None

    def _fetch(self, job_id: str) -> Any:
        from redis.exceptions import RedisError
        from rq.job import Job

        try:
            return Job.fetch_many([job_id], connection=self.connection, serializer=self.serializer)[
                0
            ]
        except RedisError as error:
            raise Unavailable(f"redis unreachable: {error}") from None

    def run(self, function: str, payload: dict[str, Any], timeout: float) -> dict[str, Any]:
        job_id = f"gaitlab-api-{uuid.uuid4().hex}"
        self._enqueue(job_id, function, payload, timeout)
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

        job = self._fetch(job_id)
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
        from rq.job import JobStatus

        job = self._fetch(job_id)
        if job is not None:
            live = (
                JobStatus.QUEUED,
                JobStatus.STARTED,
                JobStatus.FINISHED,
                JobStatus.SCHEDULED,
                JobStatus.DEFERRED,
            )
            if job.get_status(refresh=False) in live:
                return
            job.delete()
        self._enqueue(job_id, function, payload, timeout)

    def poll(self, job_id: str) -> JobState:
        from rq.job import JobStatus

        job = self._fetch(job_id)
        if job is None:
            return JobState("missing")
        status = job.get_status(refresh=False)
        if status == JobStatus.FINISHED:
            result = job.return_value()
            if not isinstance(result, dict):
                return JobState("missing")  # its result expired: do it again
            return JobState("finished", result=result)
        if status == JobStatus.FAILED:
            latest = job.latest_result()
            return JobState("failed", error=str(getattr(latest, "exc_string", "") or "job failed"))
        if status in (JobStatus.STOPPED, JobStatus.CANCELED):
            return JobState("failed", error=f"job {status}")
        return JobState("running")

    def close(self) -> None:
        self.connection.close()
