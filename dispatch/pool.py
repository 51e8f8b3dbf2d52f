"""The local backend: a pool of spawned processes that run job functions by dotted name."""

from __future__ import annotations

import importlib
import logging
import multiprocessing
import os
import threading
import time
import traceback
from collections.abc import Iterable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures import TimeoutError as FutureTimeout
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from dispatch.exceptions import ChildJobError, JobFailed, JobTimeout
from dispatch.functions import EVALUATE_BATCH
from dispatch.interfaces import Backend, JobState, Outcome, last_line

__all__ = ["WARM_UP", "LocalDispatcher", "call_by_name", "error_text"]

log = logging.getLogger("gaitlab.dispatch")

WARM_UP = EVALUATE_BATCH.rpartition(".")[0]  # the module (and pybullet) a child imports first


def call_by_name(name: str, payload: dict[str, Any]) -> dict[str, Any]:
    """`name(payload)` for a dotted function name; any failure comes back as ChildJobError."""
    module, _, function = name.rpartition(".")
    try:
        result: dict[str, Any] = getattr(importlib.import_module(module), function)(payload)
    except Exception as error:  # noqa: BLE001 - every failure goes back as text
        raise ChildJobError("".join(traceback.format_exception(error)).strip()) from None
    return result


def error_text(error: BaseException) -> str:
    """A failed future's error as text: the child's traceback, or the pool's own error."""
    if isinstance(error, ChildJobError):
        return str(error)
    return "".join(traceback.format_exception(error)).strip()


ORPHAN_CHECK_SECONDS = 1.0  # how often a child looks whether its parent still lives
CLOSE_SECONDS = 10.0  # how long close() waits for the pool's manager thread to end


def _child_start(parent: int, module: str | None) -> None:
    """Each pool process's first act: watch for its parent's death, then import the job's
    module (and pybullet) once per process, not per job."""
    threading.Thread(target=_exit_when_orphaned, args=(parent,), daemon=True).start()
    if module is not None:
        importlib.import_module(module)


def _exit_when_orphaned(parent: int) -> None:
    # A pool process holds both ends of its call queue's pipe, so a parent killed outright
    # (SIGKILL, OOM) never shows it an end of file: it would wait for work for ever, or
    # finish a job nobody reads. Once its parent is gone it is re-parented, and it leaves.
    while os.getppid() == parent:
        time.sleep(ORPHAN_CHECK_SECONDS)
    os._exit(1)


class LocalDispatcher:
    """A process pool here, for the coordinator's batches and the API's single jobs.

    Children are spawned, never forked: they inherit no threads or sockets, and the parent
    (the API, the coordinator) never imports pybullet. A child that dies breaks the pool;
    the next job starts a new one. Failed batches are retried up to `max_attempts`.
    """

    backend: Backend = "local"

    def __init__(
        self,
        workers: int = 0,
        *,
        max_attempts: int = 3,
        job_function: str = EVALUATE_BATCH,
        warm_up: str | None = WARM_UP,
    ) -> None:
        self.size = workers or os.cpu_count() or 1
        self.max_attempts = max_attempts
        self.job_function = job_function
        self.warm_up = warm_up
        self._lock = threading.Lock()  # the API calls from several threads
        self._pool: ProcessPoolExecutor | None = None
        self._batches: dict[Future[dict[str, Any]], tuple[str, dict[str, Any], int]] = {}
        self._seen_running: dict[Future[dict[str, Any]], float] = {}  # -> first seen running
        self._started: dict[str, Future[dict[str, Any]]] = {}  # single jobs, until read

    def _new_pool(self) -> ProcessPoolExecutor:
        return ProcessPoolExecutor(
            max_workers=self.size,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_child_start,
            initargs=(os.getpid(), self.warm_up),
        )

    def _call(self, function: str, payload: dict[str, Any]) -> Future[dict[str, Any]]:
        with self._lock:
            if self._pool is None:
                self._pool = self._new_pool()
            try:
                return self._pool.submit(call_by_name, function, payload)
            except BrokenProcessPool:
                # A pool process died (killed, or a crash in the physics): the executor is
                # unusable, so a new one takes over. The jobs it held failed with
                # BrokenProcessPool: batches come back as attempts, single jobs as failed.
                log.warning("local pool broken; starting a new one")
                self._pool.shutdown(wait=False, cancel_futures=True)
                self._pool = self._new_pool()
                return self._pool.submit(call_by_name, function, payload)

    # The coordinator's face: batches of `job_function`, each outcome reported once.

    def submit(self, job_id: str, payload: dict[str, Any]) -> None:
        self._submit(job_id, payload, 1)

    def submit_many(self, jobs: Sequence[tuple[str, dict[str, Any]]]) -> None:
        for job_id, payload in jobs:
            self._submit(job_id, payload, 1)

    def _submit(self, job_id: str, payload: dict[str, Any], attempt: int) -> None:
        self._batches[self._call(self.job_function, payload)] = (job_id, payload, attempt)

    def pending(self) -> int:
        return len(self._batches)

    def workers(self) -> int:
        return self.size

    def configure(self, dispatch: Any) -> None:
        """Take a run's DispatchConfig (attempts) before driving it."""
        self.max_attempts = int(dispatch.max_attempts)

    def collect(self, timeout: float) -> list[Outcome]:
        if not self._batches:
            time.sleep(min(timeout, 0.05))
            return []
        done, _ = wait(list(self._batches), timeout=timeout, return_when=FIRST_COMPLETED)
        outcomes: list[Outcome] = []
        for future in done:
            job_id, payload, attempt = self._batches.pop(future)
            self._seen_running.pop(future, None)
            error = future.exception()
            if error is None:
                outcomes.append(Outcome(job_id, "finished", result=future.result()))
            elif attempt < self.max_attempts:
                self._submit(job_id, payload, attempt + 1)
            else:
                outcomes.append(Outcome(job_id, "failed", error=error_text(error)))
        return outcomes

    def running(self) -> dict[str, float]:
        # The executor marks a future running when it moves to the call queue, which holds
        # one job more than there are children: a job may look started a little early.
        now = time.monotonic()
        seen: dict[str, float] = {}
        for future, (job_id, _, _) in self._batches.items():
            if future.running():
                first = self._seen_running.setdefault(future, now)
                seen[job_id] = max(seen.get(job_id, 0.0), now - first)
        return seen

    def mark_straggler(self, job_id: str, *, limit_seconds: float) -> None:
        log.warning("job %s has run past its %.1f s: a straggler", job_id, limit_seconds)

    def cancel(self, job_ids: Iterable[str]) -> None:
        """Cancel the jobs' futures: one not started never runs; a running child cannot be
        stopped from here, so it finishes and its result is dropped unread."""
        wanted = set(job_ids)
        for future, (job_id, _, _) in list(self._batches.items()):
            if job_id in wanted:
                future.cancel()
                del self._batches[future]
                self._seen_running.pop(future, None)

    def forget_all(self) -> None:
        self.cancel([job_id for job_id, _, _ in self._batches.values()])

    # The API's face: one job waited for, or started by id and polled until read.

    def run(self, function: str, payload: dict[str, Any], timeout: float) -> dict[str, Any]:
        future = self._call(function, payload)
        try:
            return future.result(timeout=timeout)
        except FutureTimeout:
            future.cancel()  # a job already running finishes in the background, unread
            raise JobTimeout(f"the job did not finish within {timeout:g} s") from None
        except Exception as error:  # noqa: BLE001 - the job's own failure, reported
            raise JobFailed(f"the job failed: {last_line(error_text(error))}") from None

    def start(self, job_id: str, function: str, payload: dict[str, Any], timeout: float) -> None:
        """Start `function(payload)` as `job_id`, unless a job of that id is still unread."""
        with self._lock:
            if job_id in self._started:
                return
        future = self._call(function, payload)
        with self._lock:
            self._started.setdefault(job_id, future)

    def poll(self, job_id: str) -> JobState:
        """The job's state; a finished or failed job is forgotten once reported."""
        with self._lock:
            future = self._started.get(job_id)
            if future is None:
                return JobState("missing")
            if not future.done():
                return JobState("running")
            del self._started[job_id]
        error = future.exception()
        if error is None:
            return JobState("finished", result=future.result())
        return JobState("failed", error=error_text(error))

    def close(self) -> None:
        """Stop the pool: jobs not started are cancelled, and a child still running one is
        terminated (nobody will read its result, and the process that closes would wait for
        it at exit: an API shutting down mid-video, a coordinator stopped mid-batch)."""
        with self._lock:
            if self._pool is not None:
                # ProcessPoolExecutor has no public way to stop its children before 3.14's
                # terminate_workers(); its _processes map is what that method walks.
                children = list((getattr(self._pool, "_processes", None) or {}).values())
                manager = getattr(self._pool, "_executor_manager_thread", None)
                self._pool.shutdown(wait=False, cancel_futures=True)
                for child in children:
                    if child.is_alive():
                        child.terminate()
                # Its manager thread closes the pool's wake-up pipe once it has seen the
                # children go. A process that exited before that would race it: CPython's
                # exit hook writes to that pipe unlocked ("Bad file descriptor" at exit).
                if manager is not None and manager is not threading.current_thread():
                    manager.join(timeout=CLOSE_SECONDS)
                self._pool = None
            self._batches.clear()
            self._seen_running.clear()
            self._started.clear()
