"""Redis killed and restarted empty while every `gaitlab worker` is busy: the same workers
ride it out, register again, and the run finishes as an undisturbed one does."""

from __future__ import annotations

import logging
import subprocess
import threading
import time
from pathlib import Path
from typing import Any

import pytest

from dispatch.backends import LocalDispatcher, RQDispatcher

from .fleet import (
    GAITLAB,
    GATE_ENV,
    GATED_JOB,
    busy_worker_pids,
    env_for,
    held_at_gate,
    private_redis,
    tiny_config,
    wait_for,
    worker_fleet,
)
from .runs import create_run, drive, make_settings, outcome

pytestmark = [pytest.mark.redis, pytest.mark.slow]  # real redis-server and RQ workers

OUTAGE = 5.0  # s Redis stays down once the workers have noticed: their longest backoff


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """The undisturbed run, on the local backend."""
    tmp = tmp_path_factory.mktemp("reference")
    url = f"sqlite:///{tmp / 'reference.db'}"
    run_id = create_run(url, tiny_config())
    assert drive(url, run_id, LocalDispatcher(2), make_settings(tmp)) == "finished"
    return outcome(url, run_id)


def _log(tmp_path: Path, index: int) -> str:
    return (tmp_path / f"worker-{index}.log").read_text(errors="replace")


def _name(log: str) -> str:
    """`Worker NAME`, as the worker's log lines start."""
    started = next(line for line in log.splitlines() if ": started with PID" in line)
    return "Worker " + started.split("Worker ", 1)[1].split(":", 1)[0]


def _registered(redis_url: str, queue: str) -> set[int]:
    from redis import Redis
    from rq import Queue, Worker

    connection = Redis.from_url(redis_url)
    try:
        return {int(w.pid) for w in Worker.all(queue=Queue(queue, connection=connection)) if w.pid}
    finally:
        connection.close()


def _fleet_pids(tmp_path: Path, database_url: str, redis_url: str, queue: str) -> set[int]:
    """The worker pids GET /fleet lists."""
    from fastapi.testclient import TestClient

    from api.app import create_app
    from api.settings import ApiSettings

    settings = ApiSettings(
        GAITLAB_HOME=str(tmp_path / "home"),
        DATABASE_URL=database_url,
        REDIS_URL=redis_url,
        GAITLAB_QUEUE=queue,
        GAITLAB_API_TOKEN=None,
        GAITLAB_CORS_ORIGINS=None,
    )
    with TestClient(create_app(settings)) as client:
        response = client.get("/fleet")
    assert response.status_code == 200, response.text
    return {int(w["pid"]) for w in response.json()["workers"]}


@pytest.mark.parametrize("horses", ["done-during-the-outage", "running-after-it"])
def test_busy_workers_ride_out_redis_restarted_empty(
    horses: str,
    reference: dict[str, Any],
    tmp_path: Path,
    queue_name: str,
    gaitlab_env: dict[str, str],
    caplog: pytest.LogCaptureFixture,
) -> None:
    """Each busy worker's batch is held by a gate. `done-during-the-outage`: the gate opens
    while Redis is down, so each horse holds a finished result for a Redis that comes back
    without its job, and drops it. `running-after-it`: the horses are still at work when
    Redis is back, and each worker stops the horse of the job Redis lost. Either way the
    coordinator finds its jobs gone, sends them again, and the same workers run them."""
    caplog.set_level(logging.INFO, logger="gaitlab.dispatch")
    url = f"sqlite:///{tmp_path / 'run.db'}"
    config = tiny_config()
    run_id = create_run(url, config)
    gate = tmp_path / "gate"
    gate.touch()
    with private_redis(tmp_path) as redis:
        env = env_for(
            gaitlab_env, REDIS_URL=redis.url, GAITLAB_QUEUE=queue_name, **{GATE_ENV: str(gate)}
        )
        with worker_fleet(env, tmp_path, 2) as fleet:
            pids = {proc.pid for proc in fleet.procs}
            d = config.dispatch
            dispatcher = RQDispatcher(
                redis.url,
                queue=queue_name,
                job_timeout=d.job_timeout,
                max_attempts=d.max_attempts,
                stale_seconds=d.stale_seconds,
                job_function=GATED_JOB,
            )
            finished: list[str] = []
            driver = threading.Thread(
                target=lambda: finished.append(
                    drive(url, run_id, dispatcher, make_settings(tmp_path))
                )
            )
            driver.start()
            try:
                wait_for(lambda: len(held_at_gate(gate)) == 2, 120, "both horses at the gate")
                assert set(busy_worker_pids(redis.url, queue_name)) == pids
                names = [_name(_log(tmp_path, i)) for i in range(2)]
                redis.kill()
                for index, name in enumerate(names):
                    wait_for(
                        lambda i=index, n=name: f"{n}: Redis unreachable" in _log(tmp_path, i),
                        60,
                        f"{name} to notice the outage",
                    )
                if horses == "done-during-the-outage":
                    gate.unlink()
                    for index, name in enumerate(names):
                        wait_for(
                            lambda i=index, n=name: f"{n}, horse of job" in _log(tmp_path, i),
                            60,
                            f"the horse of {name} to hold its result",
                        )
                time.sleep(OUTAGE)  # the fault itself: a few backoff rounds of the workers
                redis.start()  # empty: no job, no queue, no worker is left in it
                wait_for(
                    lambda: _registered(redis.url, queue_name) == pids,
                    60,
                    "both workers registered again",
                )
                if horses == "running-after-it":
                    for index, name in enumerate(names):
                        wait_for(
                            lambda i=index, n=name: (
                                f"{n}: job" in _log(tmp_path, i)
                                and "stopping its horse" in _log(tmp_path, i)
                            ),
                            60,
                            f"{name} to stop the horse of the job Redis lost",
                        )
                gate.unlink(missing_ok=True)
            finally:
                driver.join(timeout=300)
            assert not driver.is_alive(), "the run did not finish"
            assert finished == ["finished"]

            assert [proc.poll() for proc in fleet.procs] == [None, None]  # never restarted
            assert _registered(redis.url, queue_name) == pids
            health = subprocess.run(
                [GAITLAB, "health", "--role", "worker"],
                env=env,
                cwd=tmp_path,
                capture_output=True,
                text=True,
                timeout=60,
            )
            assert health.returncode == 0, health.stdout + health.stderr
            assert f"queue {queue_name!r}" in health.stdout
            names = [_name(_log(tmp_path, i)).removeprefix("Worker ") for i in range(2)]
            info = subprocess.run(
                [str(Path(GAITLAB).with_name("rq")), "info", "--url", redis.url, "-W", queue_name],
                capture_output=True,
                text=True,
                timeout=60,
            )
            assert info.returncode == 0 and "2 workers" in info.stdout, info.stdout
            assert all(name in info.stdout for name in names), info.stdout
            assert _fleet_pids(tmp_path, url, redis.url, queue_name) == pids
    result = outcome(url, run_id)
    assert result["status"] == "finished", result["reason"]
    assert result["stats"] == reference["stats"]
    assert result["champion"] == reference["champion"]
    assert result["evaluations"] == reference["evaluations"]
    assert result["not_done"] == 0
    # The coordinator, too, tells the outage once each way, not at every poll that failed.
    told = [r.getMessage() for r in caplog.records if r.name == "gaitlab.dispatch"]
    assert sum(m.startswith("Redis unreachable (") for m in told) == 1, told
    assert sum(m.startswith("Redis answers again after") for m in told) == 1, told
    assert not any(m.startswith("redis unavailable") for m in told), told
    for index in range(2):
        log = _log(tmp_path, index)
        assert "unhandled exception" not in log and "could not connect" not in log, log
        name = _name(log)
        # Told once for the outage, however many retries it took.
        assert log.count(f"{name}: Redis unreachable") == 1, log
        assert log.count(f"{name}: Redis answers again") == 1, log
        assert f"{name}: registered again" in log
        # The lost job's result was dropped by its horse, or the horse stopped by its worker
        # (whichever of them first found the job gone); never handed to the new Redis.
        dropped = "its result is dropped, the coordinator sends the job again" in log
        assert dropped or "stopping its horse" in log, log
        if horses == "running-after-it":
            assert not dropped
