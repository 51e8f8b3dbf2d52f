"""A worker that runs its jobs in its own process, no fork per job, and is replaced at need."""

from __future__ import annotations

import os
import signal
import sys
import threading
from collections.abc import Callable, Sequence
from contextlib import suppress
from typing import TYPE_CHECKING, Any

from rq.utils import now
from rq.worker import WorkerStatus

from dispatch.worker import REDIS_ERRORS, Outage, ResilientWorker

if TYPE_CHECKING:
    from types import FrameType

    from redis import Redis
    from rq.executions import Execution
    from rq.job import Job
    from rq.queue import Queue

__all__ = ["STOP_GRACE_SECONDS", "InProcessWorker", "replace_process", "resident_mb"]

# How long past its RQ timeout a job may hold the main thread before the process is
# replaced: RQ's alarm (SIGALRM, the main thread's) stops a job that runs Python; only a
# call that never returns to Python (a physics step stuck in C) outlives it.
STOP_GRACE_SECONDS = 10.0


def resident_mb() -> float:
    """This process's resident set size now, in MiB (Linux's /proc; else the peak)."""
    try:
        with open("/proc/self/statm") as statm:
            pages = int(statm.read().split()[1])
        return pages * os.sysconf("SC_PAGE_SIZE") / (1 << 20)
    except (OSError, ValueError, IndexError):
        import resource

        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def replace_process() -> None:
    """Execute this process's own command line again: the same pid, a fresh interpreter."""
    # A signal mask survives exec: a job that blocked SIGALRM must not leave it blocked
    # for RQ's timeouts in the next process.
    signal.pthread_sigmask(signal.SIG_SETMASK, [])
    for stream in (sys.stdout, sys.stderr):
        with suppress(Exception):
            stream.flush()
    os.execv(sys.executable, sys.orig_argv)


class InProcessWorker(ResilientWorker):
    """ResilientWorker without a work horse: RQ's SimpleWorker way, for many jobs a process.

    The job runs in the worker's main thread, as in RQ's SimpleWorker, so RQ's job timeout
    (its SIGALRM) still stops a job that overruns while it runs Python. Beside it, a
    watchdog thread keeps the job's heartbeats (what the forking worker's parent did while
    it waited for its horse), and the process is replaced (`replace`: by default the same
    command executed again, see replace_process) when a job must stop and cannot be
    interrupted cleanly: a stop-job command (a withdrawn batch, a backup that lost), a job
    Redis lost, or a job `STOP_GRACE_SECONDS` past its timeout. The CLI also replaces it
    after `max_jobs` jobs or once its resident memory passes `max_memory_mb`, between jobs
    (`recycle` says why), so whatever an evaluation leaves behind cannot pile up.
    """

    def __init__(
        self,
        queues: Sequence[Queue],
        *,
        connection: Redis,
        max_jobs: int | None = None,
        max_memory_mb: float | None = None,
        replace: Callable[[], None] = replace_process,
        **kwargs: Any,
    ) -> None:
        super().__init__(queues, connection=connection, **kwargs)
        self.max_jobs = max_jobs
        self.max_memory_mb = max_memory_mb
        self.replace = replace
        self.jobs_done = 0
        self.recycle: str | None = None  # why work() returned for the process to be replaced
        self._ending = threading.Lock()  # the job's end: its own, or a stop by the watchdog
        self._ended = False
        self._stop_asked = threading.Event()
        self._current: tuple[Job, Queue, Execution] | None = None
        self._watchdog: threading.Thread | None = None
        self.terminating = False  # told to stop (SIGTERM, SIGINT): never replaced then

    def request_stop(self, signum: int, frame: FrameType | None) -> None:
        self.terminating = True
        super().request_stop(signum, frame)

    @property
    def replaceable(self) -> bool:
        """work() returned for this process to be replaced, not to stop."""
        return self.recycle is not None and not self.terminating

    def execute_job(self, job: Job, queue: Queue) -> None:
        """Prepare the execution (waiting out Redis) and perform the job right here."""
        execution = self._prepared(job)
        if execution is not None:
            self._ended = False
            self._stop_asked.clear()
            self._undelivered = None  # a horse's state, born with each job in the fork kind
            done = threading.Event()
            watchdog = threading.Thread(
                target=self._watch,
                args=(job, queue, execution, done),
                name=f"watchdog-{job.id}",
                daemon=True,
            )
            self._current = (job, queue, execution)
            self._watchdog = watchdog
            watchdog.start()
            try:
                self.perform_job(job, queue, execution)
            finally:
                self._current = None
                done.set()
                watchdog.join()
                self.executions.pop(execution.id, None)
            self.jobs_done += 1
            self._note_recycling()
        self.set_state(WorkerStatus.IDLE)

    def _note_recycling(self) -> None:
        if self.max_jobs is not None and self.jobs_done >= self.max_jobs:
            self.recycle = f"{self.jobs_done} jobs done"
        elif self.max_memory_mb is not None and (rss := resident_mb()) > self.max_memory_mb:
            self.recycle = f"{rss:.0f} MiB resident, over {self.max_memory_mb:g}"
        if self.recycle is not None:
            self.log.info("Worker %s: to be replaced (%s)", self.name, self.recycle)
            self._stop_requested = True  # work() stops before its next dequeue

    # Two outages at once, as a forking worker has: the job's own (the main thread holding
    # its result for Redis, labelled as a horse's) and the worker's (its watchdog's
    # heartbeats, its pubsub thread), each told once.
    _job_outage: Outage | None = None
    _worker_outage: Outage | None = None

    @property  # type: ignore[override]
    def outage(self) -> Outage:
        job_outage = self._job_outage
        if job_outage is not None and threading.current_thread() is threading.main_thread():
            return job_outage
        assert self._worker_outage is not None
        return self._worker_outage

    @outage.setter
    def outage(self, value: Outage) -> None:
        if self._in_job and threading.current_thread() is threading.main_thread():
            self._job_outage = value
        else:
            self._worker_outage = value

    _in_job = False

    def perform_job(self, job: Job, queue: Queue, execution: Execution) -> bool:
        self._in_job = True
        try:
            return super().perform_job(job, queue, execution)
        finally:
            self._in_job = False
            self._job_outage = None

    def handle_execution_ended(self, job: Job, queue: Queue, heartbeat_ttl: int) -> None:
        self._claim_end()
        super().handle_execution_ended(job, queue, heartbeat_ttl)

    def handle_job_failure(self, job: Job, queue: Queue, *args: Any, **kwargs: Any) -> None:
        if threading.current_thread() is threading.main_thread():
            self._claim_end()
        super().handle_job_failure(job, queue, *args, **kwargs)

    def _claim_end(self) -> None:
        # The job ends in the main thread: from here, a stop has nothing left to stop. A
        # watchdog already stopping it holds the lock until the process is replaced.
        with self._ending:
            self._ended = True

    # The watchdog: heartbeats, and the stops a work horse's death used to carry out.

    def _watch(self, job: Job, queue: Queue, execution: Execution, done: threading.Event) -> None:
        interval = self.job_monitoring_interval
        while not done.wait(interval):
            working = (now() - job.started_at).total_seconds() if job.started_at else 0.0
            if job.timeout not in (None, -1) and working > float(job.timeout) + STOP_GRACE_SECONDS:
                self._stop_and_replace(
                    job,
                    queue,
                    execution,
                    f"Job exceeded its timeout of {job.timeout} s by {STOP_GRACE_SECONDS:g} s "
                    "without returning to Python; worker process replaced",
                )
                return
            self.maintain_heartbeats(job, execution)  # may ask for a stop: a job Redis lost
            if self._stop_asked.is_set():
                self._stop_and_replace(job, queue, execution, None)
                return

    def kill_horse(self, sig: Any = None) -> None:
        """What would kill a horse stops this process's job and replaces the process: a
        stop-job command (the pubsub thread's) at once; a job Redis lost (the watchdog's
        heartbeat) once the watchdog has registered this worker again."""
        self._stop_asked.set()
        here = threading.current_thread()
        if here is not threading.main_thread() and here is not self._watchdog:
            self._stop_now()

    def _stop_now(self) -> None:
        current = self._current
        if current is not None:
            self._stop_and_replace(*current, None)

    def _stop_and_replace(
        self, job: Job, queue: Queue, execution: Execution, reason: str | None
    ) -> None:
        """End the job that holds the main thread as stopped (or failed, with `reason`),
        then replace the process. Nothing is stopped once the job ended by itself."""
        if not self._ending.acquire(blocking=False):
            return  # the main thread is ending it, or another thread is stopping it
        if self._ended:
            self._ending.release()
            return
        message = reason or "Job stopped on request; worker process replaced"
        self.log.warning("Worker %s: job %s: %s", self.name, job.id, message)
        with suppress(*REDIS_ERRORS):
            if self.connection.exists(job.key):
                if reason is None:
                    self._stopped_job_id = job.id  # RQ then marks it stopped, not failed
                job.ended_at = now()
                self.handle_job_failure(job, queue=queue, exc_string=message, execution=execution)
        with suppress(*REDIS_ERRORS):
            self.register_death()
        self.replace()
