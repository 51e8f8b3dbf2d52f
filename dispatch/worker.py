"""An RQ worker that outlives its Redis: it waits out an outage and registers again."""

from __future__ import annotations

import functools
import logging
import time
from collections.abc import Callable, Sequence
from contextlib import suppress
from typing import TYPE_CHECKING, Any, TypeVar

from redis.backoff import NoBackoff
from redis.exceptions import ConnectionError as RedisConnectionError
from redis.exceptions import RedisError
from redis.exceptions import TimeoutError as RedisTimeoutError
from redis.retry import Retry
from rq import worker_registration
from rq.exceptions import DequeueTimeout, InvalidJobOperation, StopRequested
from rq.job import Job, JobStatus
from rq.utils import now
from rq.worker import Worker, WorkerStatus

from core import outages
from dispatch.wake import WAKE_META, announce_end

if TYPE_CHECKING:
    from redis import Redis
    from redis.client import Pipeline
    from rq.executions import Execution
    from rq.queue import Queue
    from rq.registry import StartedJobRegistry

__all__ = ["REDIS_ERRORS", "Outage", "ResilientWorker"]

T = TypeVar("T")

# What a Redis that is down, restarting or cut off raises; anything else is RQ's to handle.
REDIS_ERRORS = (RedisConnectionError, RedisTimeoutError)


class _Undelivered(Exception):  # control flow inside the horse: it never escapes it
    """The horse cannot hand its job's outcome to Redis: the job is gone, or Redis is."""


class Outage(outages.Outage):
    """The Redis outage one process is riding out, if any: told once (core.outages.Outage,
    as "`label`: Redis"), and the backoff of the calls that wait it out.

    Shared by a worker's main thread, its pubsub thread and its signal handlers.
    """

    def __init__(
        self,
        label: str,
        log: logging.Logger,
        *,
        first: float = 0.5,
        cap: float = 5.0,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        super().__init__(f"{label}: Redis", log)
        self.label = label
        self.cap = cap
        self.sleep = sleep
        self._backoff = outages.Backoff(first, cap)

    @property
    def label(self) -> str:
        return self.service.removesuffix(": Redis")

    @label.setter
    def label(self, value: str) -> None:
        self.service = f"{value}: Redis"

    def begin(self, error: BaseException) -> None:
        """Redis failed us: the first failure of an outage is logged, later ones are not."""
        if self.failed(error, f"waiting for it, retrying every {self.cap:g} s at most"):
            with self._lock:
                self._backoff.reset()  # each outage's waits start from `first`

    def pause(self) -> None:
        """Sleep before the next try: `first` seconds, doubled each time up to `cap`."""
        with self._lock:
            delay = self._backoff.delay()
        self.sleep(delay)

    def end(self) -> bool:
        """Redis answered: True (and logged) when that ended an outage."""
        return self.answered()


def _noting_outage(method: Callable[..., None]) -> Callable[..., None]:
    """The RQ method, its Redis errors noted as an outage instead of raised."""

    @functools.wraps(method)
    def noting(self: ResilientWorker, *args: Any, **kwargs: Any) -> None:
        try:
            method(self, *args, **kwargs)
        except REDIS_ERRORS as error:
            self.outage.begin(error)

    return noting


class ResilientWorker(Worker):
    """RQ's forking Worker, riding out Redis outages instead of quitting.

    RQ's own worker survives an outage only while it waits for a job: busy, it quits on the
    first Redis error, and after a restart that emptied Redis it serves the queue unseen by
    `rq info`, /fleet and `gaitlab health`. This one, otherwise RQ's:
    - waits out every Redis error of its loop with a capped backoff, logged once an outage;
    - registers again (worker key with its birth, state, queue membership) whenever Redis
      has lost it;
    - stops the horse of a job that Redis lost: nobody will read that result;
    - in the horse, holds a result until Redis answers (up to `horse_patience`), and hands
      it over only if the job is still there. A job Redis lost is reported lost by the
      coordinator's dispatcher and sent again under a new id.
    """

    backoff_first = 0.5  # s before the first retry, doubled up to backoff_cap
    backoff_cap = 5.0
    horse_patience = 300.0  # s a horse holds a result for a Redis that does not answer

    def __init__(self, queues: Sequence[Queue], *, connection: Redis, **kwargs: Any) -> None:
        # Our loops do the retrying, with their backoff. redis-py's own retries would hold
        # each call for seconds, and reconnect a blocked dequeue to a restarted, empty Redis
        # without our ever seeing the drop that makes this worker check its registration.
        connection.set_retry(Retry(NoBackoff(), 0))
        self.outage = Outage(
            f"Worker {kwargs.get('name') or '(starting)'}",
            logging.getLogger("rq.worker"),
            first=self.backoff_first,
            cap=self.backoff_cap,
        )
        self._undelivered: str | None = None
        self._dead = False  # register_death ran: nothing may register this worker again
        self._horse_exit: tuple[Any, Any, Any] = (None, None, None)
        while True:  # a worker started before its Redis waits for it (RQ's pings it at once)
            try:
                connection.ping()
                break
            except REDIS_ERRORS as error:
                self.outage.begin(error)
                self.outage.pause()
        self.outage.end()
        super().__init__(queues, connection=connection, **kwargs)
        self.outage.label = f"Worker {self.name}"

    # Waiting for Redis, and finding this worker in it again.

    def _persist(self, call: Callable[[], T], job: Job | None = None) -> T:
        """`call()`, tried again after each backoff while Redis is unreachable; so its
        effects must bear repeating. With `job`, each try first checks that Redis still holds
        the job (_Undelivered if not). The horse gives up after horse_patience; the worker
        waits as long as it takes, unless it is asked to stop."""
        deadline = time.monotonic() + self.horse_patience if self.is_horse else None
        while True:
            try:
                if job is not None and not self.connection.exists(job.key):
                    raise _Undelivered(f"job {job.id} is gone from Redis (restarted empty?)")
                value = call()
            except REDIS_ERRORS as error:
                self.outage.begin(error)
                if deadline is not None and time.monotonic() > deadline:
                    what = f" about job {job.id}" if job is not None else ""
                    raise _Undelivered(
                        f"Redis did not answer{what} for {self.horse_patience:g} s"
                    ) from error
                if self._stop_requested:
                    raise StopRequested() from error
                self.outage.pause()
                continue
            self._answered()
            return value

    def _answered(self, *, check_in: bool = False) -> None:
        """Redis answered the worker: after an outage (or when asked), make sure it still
        knows this worker."""
        if not (self.outage.end() or check_in) or self.is_horse:
            return
        try:
            self._check_in()
        except REDIS_ERRORS as error:
            self.outage.begin(error)

    def _check_in(self) -> None:
        """Register again if Redis has lost this worker (a restart that emptied it); never
        once it has registered its death."""
        if self._dead:
            return
        with self.connection.pipeline(transaction=False) as pipe:
            pipe.hexists(self.key, "birth")
            pipe.sismember(worker_registration.REDIS_WORKER_KEYS, self.key)
            for name in self.queue_names():
                pipe.sismember(worker_registration.WORKERS_BY_QUEUE_KEY % name, self.key)
            if all(pipe.execute()):
                return
        self.register_again()

    def register_again(self) -> None:
        """Write this worker's key (its first birth date, its state) and queue membership
        again, as register_birth did; RQ's heartbeat rewrites the key, never the sets."""
        self.birth_date = self.birth_date or now()
        self.last_heartbeat = now()
        with self.connection.pipeline() as pipe:
            pipe.hset(self.key, mapping={**self.serialize(), "state": self.get_state()})
            worker_registration.register(self, pipe)
            pipe.expire(self.key, self.worker_ttl + 60)
            pipe.execute()
        queues = ", ".join(self.queue_names())
        self.log.info("Worker %s: registered again on %s (Redis had lost it)", self.name, queues)

    # The worker's loop: each Redis call that made RQ quit is waited out instead.

    def register_birth(self) -> None:
        self._persist(super().register_birth)

    def dequeue_job_and_maintain_ttl(
        self, timeout: int | None, max_idle_time: int | None = None
    ) -> tuple[Job, Queue] | None:
        """RQ's, with its Redis-error branch (a log line each retry) replaced by a quiet
        backoff, and a registration check before each blocking dequeue."""
        qnames = ",".join(self.queue_names())
        self.set_state(WorkerStatus.IDLE)
        self.procline("Listening on " + qnames)
        idle_since = now()
        idle_time_left = max_idle_time
        result = None
        while True:
            try:
                self._check_in()
                self.heartbeat()
                if self.should_run_maintenance_tasks:
                    self.run_maintenance_tasks()
                if timeout is not None and idle_time_left is not None:
                    timeout = min(timeout, idle_time_left)
                result = self.queue_class.dequeue_any(
                    self._ordered_queues,
                    timeout,
                    connection=self.connection,
                    job_class=self.job_class,
                    serializer=self.serializer,
                    death_penalty_class=self.death_penalty_class,
                )
                if result is not None:
                    result[0].redis_server_version = self.get_redis_server_version()
            except DequeueTimeout:
                if max_idle_time is not None:
                    idle_time_left = int(max_idle_time - (now() - idle_since).total_seconds())
                    if idle_time_left <= 0:
                        break
                continue
            except REDIS_ERRORS as error:
                self.outage.begin(error)
                self.outage.pause()
                continue
            self._answered()
            break
        if result is not None:
            job, queue = result
            self.reorder_queues(reference_queue=queue)
            what = job.description if self.log_job_description else job.id
            self.log.info("Worker %s: %s: %s (%s)", self.name, queue.name, what, job.id)
        self.heartbeat()
        return result

    def execute_job(self, job: Job, queue: Queue) -> None:
        """RQ's: prepare the execution (waiting out Redis), fork the horse, watch it."""
        execution = self._prepared(job)
        if execution is not None:
            self.fork_work_horse(job, queue)
            self.monitor_work_horse(job, queue, execution)
        self.set_state(WorkerStatus.IDLE)

    def _prepared(self, job: Job) -> Execution | None:
        """The job's execution, prepared while waiting out Redis; None (told) when the job
        was lost before it started."""

        def prepare() -> Execution:
            self.executions.clear()  # a try that failed left its Execution here
            return self.prepare_execution(job)

        try:
            return self._persist(prepare, job=job)
        except _Undelivered as why:
            self.log.warning("Worker %s: %s before it started", self.name, why)
            return None

    def wait_for_horse(self) -> tuple[Any, Any, Any]:
        self._horse_exit = super().wait_for_horse()
        return self._horse_exit

    def monitor_work_horse(self, job: Job, queue: Queue, execution: Execution) -> None:
        try:
            super().monitor_work_horse(job, queue, execution)
        except REDIS_ERRORS as error:
            # The one unguarded Redis call left in RQ's monitor is its last step: the status
            # of a job whose horse died. Take that step again once Redis answers.
            self.outage.begin(error)
            self._persist(lambda: self._settle_dead_horse(job, queue, execution))

    def _settle_dead_horse(self, job: Job, queue: Queue, execution: Execution) -> None:
        """RQ's monitor_work_horse after a horse that did not exit cleanly: fail its job,
        unless the job is done, or gone (the coordinator reports it lost)."""
        try:
            status = job.get_status()
        except InvalidJobOperation:
            return
        if status in (JobStatus.FINISHED, JobStatus.FAILED):
            return
        job.ended_at = now()
        message = f"Work-horse terminated unexpectedly; waitpid returned {self._horse_exit[1]}; "
        self.log.warning("Worker %s: job %s failed (%s)", self.name, job.id, message)
        self.handle_job_failure(job, queue=queue, exc_string=message, execution=execution)

    def maintain_heartbeats(self, job: Job, execution: Execution) -> None:
        try:
            if self.connection.exists(job.key):
                super().maintain_heartbeats(job, execution)
            else:
                self.log.warning(
                    "Worker %s: job %s is gone from Redis (restarted empty?): stopping its "
                    "horse; the coordinator sends the job again",
                    self.name,
                    job.id,
                )
                self.kill_horse()
        except REDIS_ERRORS as error:
            self.outage.begin(error)  # the next beat, a monitoring interval on, tries again
            return
        self._answered(check_in=True)

    def heartbeat(self, timeout: int | None = None, pipeline: Pipeline | None = None) -> None:
        if pipeline is not None:
            return super().heartbeat(timeout, pipeline)
        try:
            super().heartbeat(timeout)
        except REDIS_ERRORS as error:
            self.outage.begin(error)
        else:
            self._answered()

    # Each Redis error of these ended RQ's loop; here it is an outage the next dequeue waits
    # out. set_state keeps the state on the worker, for the next registration to write.
    set_state = _noting_outage(Worker.set_state)
    check_for_suspension = _noting_outage(Worker.check_for_suspension)
    run_maintenance_tasks = _noting_outage(Worker.run_maintenance_tasks)  # not marked done
    set_shutdown_requested_date = _noting_outage(Worker.set_shutdown_requested_date)  # SIGTERM

    def _pubsub_exception_handler(self, exc: Exception, pubsub: Any, pubsub_thread: Any) -> None:
        # RQ's logs each reconnection attempt and lets a timeout end the thread.
        if self._dead:
            # unsubscribe() closed the connection under the thread as the worker stops: an
            # error here is that close, not an outage, and must not register it again.
            return
        if not isinstance(exc, REDIS_ERRORS):
            return super()._pubsub_exception_handler(exc, pubsub, pubsub_thread)
        self.outage.begin(exc)
        time.sleep(min(2.0, self.backoff_cap))
        # This thread is the first to hear Redis again while the main one watches a horse
        # (a heartbeat each monitoring interval): register again now, not at the next beat.
        with suppress(*REDIS_ERRORS):
            self.connection.ping()
            self._answered()

    def register_death(self) -> None:
        # First: a pubsub thread that wakes from the close in unsubscribe() (teardown's next
        # step) would otherwise find the worker missing and register it again, leaving a
        # stopped worker listed (`rq info`, /fleet) until its key expired.
        self._dead = True
        try:
            super().register_death()
        except REDIS_ERRORS as error:
            self.log.warning(
                "Worker %s: Redis unreachable as it stops (%s): its key expires by itself",
                self.name,
                " ".join(str(error).split()),
            )

    def unsubscribe(self) -> None:
        """RQ's, in an order that cannot hold the worker's exit for a minute.

        RQ sends UNSUBSCRIBE, then stops its pubsub thread, and redis-py 8's stop() waits
        for that thread without a bound. A thread that reads the UNSUBSCRIBE reply before
        stop() clears its flag goes round again and waits `sleep_time` (RQ's 60 s) for a
        subscription that never comes: a worker told to stop took 62 s to exit (`docker
        stop`, `compose --scale` down). Here the flag is cleared first, so that reply ends
        the thread, and the wait for it is bounded.
        """
        thread, pubsub = self.pubsub_thread, self.pubsub
        if thread is None or pubsub is None:
            return
        channel = self.pubsub_channel_name
        self.log.info("Worker %s: unsubscribing from channel %s", self.name, channel)
        thread.stop(timeout=0)  # its flag only: the thread leaves at the next message
        with suppress(*REDIS_ERRORS):  # Redis is gone: the subscription went with it
            pubsub.unsubscribe()
        thread.join(timeout=1)
        with suppress(*REDIS_ERRORS):
            pubsub.close()

    # The horse: its job's outcome reaches Redis, or the job is given up as lost.

    def perform_job(self, job: Job, queue: Queue, execution: Execution) -> bool:
        self.outage = Outage(
            f"Worker {self.name}, horse of job {job.id}",
            self.log,
            first=self.backoff_first,
            cap=self.backoff_cap,
        )
        try:
            return bool(super().perform_job(job, queue, execution))
        except _Undelivered as why:
            self.log.warning(
                "Worker %s: %s; its result is dropped, the coordinator sends the job again",
                self.name,
                why,
            )
            return False
        finally:
            self._announce_end(job)

    def _announce_end(self, job: Job) -> None:
        # The job's outcome is stored (or given up): the coordinator waiting on its round's
        # last job may poll now (dispatch.wake). Best effort, and no retries: it polls at
        # its pace anyway.
        channel = job.meta.get(WAKE_META)
        if not channel:
            return
        with suppress(RedisError):  # nothing here may mask the job's own outcome
            announce_end(self.connection, str(channel), job.id)

    def _deliver(self, job: Job, call: Callable[[], T]) -> T:
        if self._undelivered is not None:  # RQ's failure path after a give-up: no second wait
            raise _Undelivered(self._undelivered)
        try:
            return self._persist(call, job=job)
        except _Undelivered as why:
            self._undelivered = str(why)
            raise

    def prepare_job_execution(self, job: Job, remove_from_intermediate_queue: bool = False) -> None:
        prepare = super().prepare_job_execution
        self._deliver(job, lambda: prepare(job, remove_from_intermediate_queue))

    def handle_execution_ended(self, job: Job, queue: Queue, heartbeat_ttl: int) -> None:
        ended = super().handle_execution_ended
        self._deliver(job, lambda: ended(job, queue, heartbeat_ttl))

    def handle_job_success(
        self,
        job: Job,
        queue: Queue,
        started_job_registry: StartedJobRegistry,
        execution: Execution,
    ) -> None:
        # Repeated after a reply lost mid-outage, it counts the job twice in the worker's
        # statistics and stores the same result twice: both harmless.
        succeed = super().handle_job_success
        self._deliver(job, lambda: succeed(job, queue, started_job_registry, execution))
