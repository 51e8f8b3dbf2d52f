"""The fleet with real processes: RQ workers, Redis, coordinators; faults and determinism."""

from __future__ import annotations

import os
import signal
import subprocess
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from dispatch.backends import LocalDispatcher, RQDispatcher
from evolution.engine import Coevolution

from .fleet import (
    GAITLAB,
    ROOT,
    WorkerFleet,
    busy_worker_pids,
    env_for,
    free_port,
    tiny_config,
    wait_for,
    worker_fleet,
)
from .runs import create_run, drive, make_settings, outcome

pytestmark = [pytest.mark.redis, pytest.mark.slow]  # real RQ fleets, killed and restarted


def _sqlite(tmp_path: Path, name: str) -> str:
    return f"sqlite:///{tmp_path / f'{name}.db'}"


def _rq(redis_url: str, queue: str, config: Any, **kwargs: Any) -> RQDispatcher:
    d = config.dispatch
    return RQDispatcher(
        redis_url,
        queue=queue,
        job_timeout=d.job_timeout,
        max_attempts=d.max_attempts,
        stale_seconds=d.stale_seconds,
        **kwargs,
    )


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """The uninterrupted run every fault test must reproduce, on the local backend."""
    tmp = tmp_path_factory.mktemp("reference")
    url = _sqlite(tmp, "reference")
    config = tiny_config()
    run_id = create_run(url, config)
    status = drive(url, run_id, LocalDispatcher(2), make_settings(tmp))
    assert status == "finished"
    result = outcome(url, run_id)
    assert result["generation"] == config.evolution.generations
    assert len(result["stats"]) == config.evolution.generations
    assert result["champion"] is not None
    return result


def _same_run(result: dict[str, Any], reference: dict[str, Any]) -> None:
    assert result["status"] == "finished", result["reason"]
    assert result["stats"] == reference["stats"]
    assert result["champion"] == reference["champion"]
    assert result["evaluations"] == reference["evaluations"]
    assert result["not_done"] == 0
    # Killed, paused or resumed, the run counts what the uninterrupted one counts.
    assert result["counts"] == reference["counts"]


@pytest.mark.parametrize("workers", [1, 3])
def test_rq_workers_reproduce_the_local_run(
    workers: int,
    reference: dict[str, Any],
    tmp_path: Path,
    redis_url: str,
    queue_name: str,
    gaitlab_env: dict[str, str],
) -> None:
    url = _sqlite(tmp_path, "run")
    config = tiny_config()
    run_id = create_run(url, config)
    env = env_for(gaitlab_env, REDIS_URL=redis_url, GAITLAB_QUEUE=queue_name)
    with worker_fleet(env, tmp_path, workers):
        status = drive(url, run_id, _rq(redis_url, queue_name, config), make_settings(tmp_path))
    assert status == "finished"
    _same_run(outcome(url, run_id), reference)


def _run_with_fault(
    tmp_path: Path,
    redis_url: str,
    queue: str,
    base_env: dict[str, str],
    fault: Callable[[WorkerFleet, list[int]], None],
) -> tuple[str, dict[str, Any]]:
    """Drive the tiny run on 2 workers; `fault(fleet, busy pids)` strikes mid-job."""
    url = _sqlite(tmp_path, "run")
    config = tiny_config()
    run_id = create_run(url, config)
    env = env_for(base_env, REDIS_URL=redis_url, GAITLAB_QUEUE=queue)
    errors: list[BaseException] = []
    with worker_fleet(env, tmp_path, 2) as fleet:

        def strike() -> None:
            try:
                busy = wait_for(
                    lambda: busy_worker_pids(redis_url, queue), 60, "a busy worker", every=0.02
                )
                fault(fleet, busy)
            except BaseException as error:  # noqa: BLE001 - re-raised in the test
                errors.append(error)

        thread = threading.Thread(target=strike)
        thread.start()
        status = drive(url, run_id, _rq(redis_url, queue, config), make_settings(tmp_path))
        thread.join()
    if errors:
        raise errors[0]
    return status, outcome(url, run_id)


def test_worker_killed_mid_batch_its_evaluations_are_redone(
    reference: dict[str, Any],
    tmp_path: Path,
    redis_url: str,
    queue_name: str,
    gaitlab_env: dict[str, str],
) -> None:
    killed: list[int] = []

    def kill_one_busy_worker(fleet: WorkerFleet, busy: list[int]) -> None:
        victim = next(proc for proc in fleet.procs if proc.pid in busy)
        fleet.kill(victim)
        killed.append(victim.pid)

    status, result = _run_with_fault(
        tmp_path, redis_url, queue_name, gaitlab_env, kill_one_busy_worker
    )
    assert killed, "no worker was killed mid-job"
    assert status == "finished"
    _same_run(result, reference)


def test_all_workers_killed_and_new_ones_started_later(
    reference: dict[str, Any],
    tmp_path: Path,
    redis_url: str,
    queue_name: str,
    gaitlab_env: dict[str, str],
) -> None:
    stale = tiny_config().dispatch.stale_seconds

    def replace_fleet(fleet: WorkerFleet, busy: list[int]) -> None:
        fleet.kill_all()
        # Longer than the stale limit, so the jobs those workers held are presumed lost,
        # while the jobs still queued wait for the new workers.
        time.sleep(stale + 4)
        fleet.start(2)

    status, result = _run_with_fault(tmp_path, redis_url, queue_name, gaitlab_env, replace_fleet)
    assert status == "finished"
    _same_run(result, reference)


def test_coordinator_killed_mid_generation_resumes_to_the_same_run(
    reference: dict[str, Any],
    tmp_path: Path,
    redis_url: str,
    queue_name: str,
    gaitlab_env: dict[str, str],
) -> None:
    url = _sqlite(tmp_path, "run")
    config = tiny_config()
    run_id = create_run(url, config)
    env = env_for(
        gaitlab_env,
        REDIS_URL=redis_url,
        GAITLAB_QUEUE=queue_name,
        DATABASE_URL=url,
        GAITLAB_LEASE_SECONDS="3",
        GAITLAB_HEARTBEAT_SECONDS="0.5",
        GAITLAB_POLL_SECONDS="0.05",
    )

    def scheduler(name: str) -> subprocess.Popen[bytes]:
        log = open(tmp_path / f"{name}.log", "wb")  # noqa: SIM115
        return subprocess.Popen(
            [GAITLAB, "scheduler", "--backend", "rq"],
            env=env,
            cwd=ROOT,
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )

    def progress() -> dict[str, Any]:
        return outcome(url, run_id)

    with worker_fleet(env, tmp_path, 2):
        first = scheduler("scheduler-1")
        # Mid-generation: one generation committed and evaluations of the next under way.
        wait_for(
            lambda: (
                progress()["generation"] >= 1
                and progress()["evaluations"] > reference["evaluations"] // 3
            ),
            120,
            "the first generation",
        )
        os.killpg(first.pid, signal.SIGKILL)
        first.wait(timeout=10)
        killed_at = progress()
        assert killed_at["status"] == "running" and killed_at["generation"] < 3
        second = scheduler("scheduler-2")
        try:
            wait_for(lambda: progress()["status"] == "finished", 180, "the resumed run")
        finally:
            second.send_signal(signal.SIGTERM)
            second.wait(timeout=20)
    _same_run(outcome(url, run_id), reference)


def _redis_server(port: int, log: Path) -> subprocess.Popen[bytes]:
    proc = subprocess.Popen(
        [
            "redis-server",
            "--port",
            str(port),
            "--bind",
            "127.0.0.1",
            "--save",
            "",
            "--appendonly",
            "no",
            "--logfile",
            str(log),
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.STDOUT,
    )
    from redis import Redis

    client = Redis(port=port)
    wait_for(lambda: _pings(client), 10, "redis-server to start")
    return proc


def _pings(client: Any) -> bool:
    try:
        return bool(client.ping())
    except Exception:  # noqa: BLE001
        return False


def test_redis_restarted_with_its_data_lost_mid_run(
    reference: dict[str, Any],
    tmp_path: Path,
    queue_name: str,
    gaitlab_env: dict[str, str],
) -> None:
    port = free_port()
    redis_url = f"redis://127.0.0.1:{port}/0"
    server = _redis_server(port, tmp_path / "redis.log")
    url = _sqlite(tmp_path, "run")
    config = tiny_config()
    run_id = create_run(url, config)
    env = env_for(gaitlab_env, REDIS_URL=redis_url, GAITLAB_QUEUE=queue_name)
    servers = [server]
    try:
        with worker_fleet(env, tmp_path, 2) as fleet:
            restarted = threading.Event()

            def restart() -> None:
                wait_for(
                    lambda: busy_worker_pids(redis_url, queue_name), 60, "a busy worker", every=0.02
                )
                servers[0].kill()
                servers[0].wait(timeout=10)
                time.sleep(1.0)
                servers.append(_redis_server(port, tmp_path / "redis-2.log"))
                restarted.set()
                # Like a compose restart policy: bring back workers that gave up.
                while not stop.is_set():
                    for proc in list(fleet.procs):
                        if proc.poll() is not None:
                            fleet.procs.remove(proc)
                            fleet.start(1)
                    time.sleep(0.5)

            stop = threading.Event()
            thread = threading.Thread(target=restart)
            thread.start()
            try:
                status = drive(
                    url, run_id, _rq(redis_url, queue_name, config), make_settings(tmp_path)
                )
            finally:
                stop.set()
                thread.join()
        assert restarted.is_set()
        assert status == "finished"
        _same_run(outcome(url, run_id), reference)
    finally:
        for s in servers:
            s.kill()
            s.wait(timeout=10)


def test_a_payload_that_always_crashes_fails_the_run_with_its_reason(
    tmp_path: Path,
    redis_url: str,
    queue_name: str,
    gaitlab_env: dict[str, str],
) -> None:
    config = tiny_config()
    doomed = Coevolution(config.evolution, config.seed).ask()[3].id
    url = _sqlite(tmp_path, "run")
    run_id = create_run(url, config)
    env = env_for(
        gaitlab_env,
        REDIS_URL=redis_url,
        GAITLAB_QUEUE=queue_name,
        GAITLAB_TEST_CRASH_ID=doomed,
        GAITLAB_TEST_CRASH_LOG=str(tmp_path / "crashes"),
    )
    with worker_fleet(env, tmp_path, 2):
        dispatcher = _rq(
            redis_url,
            queue_name,
            config,
            job_function="tests.scheduler.crashing_jobs.evaluate_batch",
        )
        status = drive(url, run_id, dispatcher, make_settings(tmp_path))
    assert status == "failed"
    result = outcome(url, run_id)
    assert result["status"] == "failed"
    assert doomed in result["reason"] and "injected crash" in result["reason"]

    from db.models import Evaluation
    from gaitlab.wiring.database import open_database

    with open_database(url).begin() as session:
        row = session.get(Evaluation, (run_id, doomed))
        assert row is not None
        assert row.status == "failed"
        assert "InjectedCrash" in (row.error or "")
    # RQ's Retry ran it max_attempts times in its batch, then alone once split out.
    tries = (tmp_path / "crashes").read_text().splitlines()
    assert len(tries) == 2 * config.dispatch.max_attempts
