"""`gaitlab worker` (dispatch.worker.ResilientWorker) and a Redis that goes away: the outage
is told once with a capped backoff; an idle worker, one started before its Redis, and one
stopped during an outage all behave; the worker is seen again once Redis is back."""

from __future__ import annotations

import logging
import signal
import subprocess
import time
import uuid
from pathlib import Path

import pytest

from dispatch.worker import Outage
from tests.scheduler.fleet import (
    GAITLAB,
    PrivateRedis,
    env_for,
    private_redis,
    wait_for,
    worker_fleet,
)

OUTAGE = 5.0  # s Redis stays down once the worker has noticed: several backoff rounds


def test_an_outage_is_told_once_and_its_backoff_doubles_to_the_cap(
    caplog: pytest.LogCaptureFixture,
) -> None:
    slept: list[float] = []
    log = logging.getLogger("test.outage")
    outage = Outage("Worker w", log, first=0.5, cap=3.0, sleep=slept.append)
    assert outage.end() is False  # no outage: nothing to tell
    with caplog.at_level(logging.INFO, logger="test.outage"):
        for _ in range(5):
            outage.begin(ConnectionError("Error 111 connecting\n to 127.0.0.1:1."))
            outage.pause()
        assert outage.end() is True
        assert outage.end() is False
        outage.begin(ConnectionError("again"))
        outage.pause()
    assert slept == [0.5, 1.0, 2.0, 3.0, 3.0, 0.5]  # a new outage starts from `first`
    lines = [r.getMessage() for r in caplog.records]
    assert lines[0] == (
        "Worker w: Redis unreachable (Error 111 connecting to 127.0.0.1:1.); "
        "waiting for it, retrying every 3 s at most"
    )
    assert lines[1].startswith("Worker w: Redis answers again after ")
    assert lines[2].startswith("Worker w: Redis unreachable (again)")
    assert len(lines) == 3


def _log(tmp_path: Path) -> str:
    return (tmp_path / "worker-0.log").read_text(errors="replace")


def _registered(redis_url: str, queue: str) -> set[int]:
    from redis import Redis
    from rq import Queue, Worker

    connection = Redis.from_url(redis_url)
    try:
        return {int(w.pid) for w in Worker.all(queue=Queue(queue, connection=connection)) if w.pid}
    finally:
        connection.close()


def _health(env: dict[str, str], cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [GAITLAB, "health", "--role", "worker"],
        env=env,
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=60,
    )


def _echoed(redis_url: str, queue: str) -> bool:
    """A job enqueued now is run by the worker."""
    from dispatch.connection import job_queue, redis_connection

    connection = redis_connection(redis_url, timeout=5)
    try:
        job = job_queue(connection, queue).enqueue(
            "tests.dispatch.jobs.echo", {"n": 1}, job_id=f"echo-{uuid.uuid4().hex[:8]}"
        )
        wait_for(lambda: job.get_status() == "finished", 60, "the echo job")
        return (job.return_value() or {}).get("echo") == {"n": 1}
    finally:
        connection.close()


@pytest.mark.slow
@pytest.mark.redis
def test_an_idle_worker_outlives_a_redis_restart_and_is_seen_again(
    tmp_path: Path, gaitlab_env: dict[str, str], queue_name: str
) -> None:
    with private_redis(tmp_path) as redis:
        env = env_for(gaitlab_env, REDIS_URL=redis.url, GAITLAB_QUEUE=queue_name)
        with worker_fleet(env, tmp_path, 1) as fleet:
            pid = fleet.procs[0].pid
            wait_for(lambda: _registered(redis.url, queue_name) == {pid}, 60, "the worker")
            redis.kill()
            wait_for(lambda: "Redis unreachable" in _log(tmp_path), 30, "news of the outage")
            assert _health(env, tmp_path).returncode == 1  # no Redis, no healthy worker
            time.sleep(OUTAGE)
            redis.start()  # empty
            wait_for(lambda: _registered(redis.url, queue_name) == {pid}, 30, "registered again")
            health = _health(env, tmp_path)
            assert health.returncode == 0, health.stdout + health.stderr
            assert _echoed(redis.url, queue_name)  # and it still takes jobs
            assert fleet.procs[0].poll() is None
    log = _log(tmp_path)
    assert log.count("Redis unreachable") == 1, log  # however many retries it took
    assert log.count("Redis answers again") == 1, log
    assert "registered again" in log and "could not connect" not in log


@pytest.mark.slow
@pytest.mark.redis
def test_a_worker_started_before_its_redis_waits_for_it(
    tmp_path: Path, gaitlab_env: dict[str, str], queue_name: str
) -> None:
    redis = PrivateRedis(tmp_path)  # not started yet
    try:
        env = env_for(gaitlab_env, REDIS_URL=redis.url, GAITLAB_QUEUE=queue_name)
        with worker_fleet(env, tmp_path, 1) as fleet:
            wait_for(lambda: "Redis unreachable" in _log(tmp_path), 60, "the worker waiting")
            assert fleet.procs[0].poll() is None
            redis.start()
            pid = fleet.procs[0].pid
            wait_for(lambda: _registered(redis.url, queue_name) == {pid}, 30, "the worker")
            assert _echoed(redis.url, queue_name)
    finally:
        redis.kill()


@pytest.mark.slow
@pytest.mark.redis
def test_a_worker_stopped_during_an_outage_stops_cleanly(
    tmp_path: Path, gaitlab_env: dict[str, str], queue_name: str
) -> None:
    with private_redis(tmp_path) as redis:
        env = env_for(gaitlab_env, REDIS_URL=redis.url, GAITLAB_QUEUE=queue_name)
        with worker_fleet(env, tmp_path, 1) as fleet:
            proc = fleet.procs[0]
            wait_for(lambda: _registered(redis.url, queue_name) == {proc.pid}, 60, "the worker")
            redis.kill()
            wait_for(lambda: "Redis unreachable" in _log(tmp_path), 30, "news of the outage")
            proc.send_signal(signal.SIGTERM)
            assert proc.wait(timeout=30) == 0, _log(tmp_path)
    assert "its key expires by itself" in _log(tmp_path)


@pytest.mark.slow
@pytest.mark.redis
def test_a_result_finished_during_an_outage_is_delivered_when_redis_comes_back_with_its_data(
    tmp_path: Path, gaitlab_env: dict[str, str], queue_name: str
) -> None:
    from rq.job import Job

    from dispatch.connection import JOB_SERIALIZER, job_queue, redis_connection

    with private_redis(tmp_path) as redis:
        env = env_for(gaitlab_env, REDIS_URL=redis.url, GAITLAB_QUEUE=queue_name)
        with worker_fleet(env, tmp_path, 1) as fleet:
            connection = redis_connection(redis.url, timeout=5)
            job = job_queue(connection, queue_name).enqueue(
                "tests.dispatch.jobs.sleep", {"seconds": 5}, job_id="held-result"
            )
            wait_for(lambda: job.get_status() == "started", 60, "the job to start")
            connection.close()
            redis.save()  # down, its data on disk, while the horse sleeps
            wait_for(
                lambda: "horse of job held-result: Redis unreachable" in _log(tmp_path),
                60,
                "the horse to hold its result",
            )
            redis.start()  # with the job, as it was when Redis went down
            connection = redis_connection(redis.url, timeout=5)
            try:
                job = Job.fetch("held-result", connection=connection, serializer=JOB_SERIALIZER)
                wait_for(lambda: job.get_status() == "finished", 60, "the result")
                assert job.return_value() == {"slept": 5}
            finally:
                connection.close()
            assert fleet.procs[0].poll() is None
    log = _log(tmp_path)
    assert "horse of job held-result: Redis answers again" in log
    assert "dropped" not in log and "stopping its horse" not in log


@pytest.mark.redis
def test_a_worker_unsubscribes_at_once_when_its_pubsub_thread_reads_the_reply_first(
    redis_url: str, queue_name: str
) -> None:
    """The interleaving that held a stopping worker (`docker stop`, `compose --scale` down)
    for RQ's 60 s pubsub sleep: the main thread is descheduled between sending UNSUBSCRIBE
    and stopping the pubsub thread, which reads the reply first and waits for a new
    subscription; redis-py 8's stop() then waits for it without a bound."""
    from dispatch.connection import job_queue, redis_connection
    from dispatch.worker import ResilientWorker

    connection = redis_connection(redis_url, connect_timeout=5)
    worker = ResilientWorker(
        [job_queue(connection, queue_name)], connection=connection, name=f"{queue_name}-w"
    )
    try:
        worker.subscribe()
        assert worker.pubsub is not None and worker.pubsub_thread is not None
        wait_for(lambda: worker.pubsub.subscribed, 10, "the subscription")
        send = worker.pubsub.unsubscribe

        def descheduled(*channels: str) -> None:
            send(*channels)
            time.sleep(0.5)  # the reply reaches the pubsub thread meanwhile

        worker.pubsub.unsubscribe = descheduled  # type: ignore[method-assign]
        began = time.monotonic()
        worker.unsubscribe()
        took = time.monotonic() - began
        assert took < 5, f"unsubscribe took {took:.1f} s"
        assert not worker.pubsub_thread.is_alive()
    finally:
        connection.close()


@pytest.mark.redis
def test_a_stopping_worker_is_not_registered_again_by_its_pubsub_thread(
    redis_url: str, queue_name: str
) -> None:
    """Teardown registers the worker's death, then closes its pubsub connection; the pubsub
    thread, woken by that close with a connection error, must not take it for an outage
    and register the stopped worker again (it stayed listed on /fleet after a scale-down)."""
    from redis.exceptions import ConnectionError as RedisConnectionError
    from rq import Worker

    from dispatch.connection import job_queue, redis_connection
    from dispatch.worker import ResilientWorker

    connection = redis_connection(redis_url, connect_timeout=5)
    queue = job_queue(connection, queue_name)
    worker = ResilientWorker([queue], connection=connection, name=f"{queue_name}-w")
    try:
        worker.register_birth()
        assert [w.name for w in Worker.all(queue=queue)] == [worker.name]
        worker.register_death()
        assert Worker.all(queue=queue) == []
        closed = RedisConnectionError("Connection closed by server.")
        worker._pubsub_exception_handler(closed, None, None)
        worker._answered(check_in=True)
        assert Worker.all(queue=queue) == []
    finally:
        connection.delete(worker.key)
        connection.close()
