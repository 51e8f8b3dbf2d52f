"""`gaitlab worker --kind simple` (dispatch.inprocess.InProcessWorker): every job in one
process, the same results as the forking worker's, jobs still stopped (RQ's alarm, a job
stuck past it, a stop-job command) and the process replaced after them or after
--max-jobs jobs."""

from __future__ import annotations

import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest

from core.presets import build_preset
from core.records import EvaluationSetup
from dispatch.inprocess import InProcessWorker, resident_mb
from evolution.engine import Coevolution
from tests.scheduler.fleet import WorkerFleet, env_for, wait_for, worker_fleet

pytestmark = pytest.mark.redis


def _registered(connection: Any, queue: str) -> dict[int, Any]:
    """Pid -> birth date of the live workers on `queue` (a replaced process: a new birth)."""
    from rq import Queue, Worker

    workers = Worker.all(queue=Queue(queue, connection=connection))
    return {int(w.pid or 0): w.birth_date for w in workers}


@contextmanager
def _simple_worker(
    tmp_path: Path, gaitlab_env: dict[str, str], redis_url: str, queue: str, **env: str
) -> Iterator[tuple[WorkerFleet, Any]]:
    from dispatch.connection import redis_connection

    env = env_for(
        gaitlab_env, REDIS_URL=redis_url, GAITLAB_QUEUE=queue, GAITLAB_WORKER_KIND="simple", **env
    )
    connection = redis_connection(redis_url, timeout=10)
    try:
        with worker_fleet(env, tmp_path, 1) as fleet:
            pid = fleet.procs[0].pid
            wait_for(lambda: pid in _registered(connection, queue), 60, "the worker")
            yield fleet, connection
    finally:
        connection.close()


def _enqueue(connection: Any, queue: str, function: str, payload: Any, **kwargs: Any) -> Any:
    from dispatch.connection import job_queue

    job_id = f"{function.rsplit('.', 1)[-1]}-{uuid.uuid4().hex[:8]}"
    return job_queue(connection, queue).enqueue(function, payload, job_id=job_id, **kwargs)


def _ended(job: Any, timeout: float = 60) -> str:
    ended = ("finished", "failed", "stopped")
    status = wait_for(lambda: (s := job.get_status(refresh=True)) in ended and s, timeout, job.id)
    return str(status.value)


def _replaced(connection: Any, queue: str, pid: int, before: Any) -> None:
    """Wait for the worker process `pid`, born at `before`, to register born again."""
    wait_for(
        lambda: _registered(connection, queue).get(pid, before) != before,
        60,
        "the replaced process to register",
    )


def _starts(tmp_path: Path) -> int:
    """How many processes the worker's log tells of (each warms up once)."""
    return (tmp_path / "worker-0.log").read_text(errors="replace").count("warmed up:")


def _batch(population: int = 3, duration: float = 0.5) -> dict[str, Any]:
    config = build_preset("demo", {"sim.duration": duration, "programs.population": population})
    requests = Coevolution(config.evolution, 4).ask()
    setup = EvaluationSetup.from_config(config).to_payload()
    return {"setup": setup, "items": [r.to_payload() for r in requests]}


def _timeless(result: dict[str, Any]) -> list[dict[str, Any]]:
    # What differs between two runs of one batch: wall times and the worker's name.
    items = []
    for r in result["results"]:
        measurements = {k: v for k, v in r["measurements"].items() if k != "seconds"}
        rest = {k: v for k, v in r.items() if k not in ("seconds", "measurements")}
        items.append({**rest, "measurements": measurements})
    return items


def test_a_simple_worker_gives_the_forking_workers_results_bit_for_bit(
    tmp_path: Path, gaitlab_env: dict[str, str], redis_url: str
) -> None:
    from dispatch.connection import redis_connection

    payload = _batch()
    results: dict[str, list[dict[str, Any]]] = {}
    connection = redis_connection(redis_url, timeout=10)
    try:
        for kind in ("fork", "simple"):
            queue = f"gaitlab-test-{uuid.uuid4().hex[:10]}"
            env = env_for(
                gaitlab_env, REDIS_URL=redis_url, GAITLAB_QUEUE=queue, GAITLAB_WORKER_KIND=kind
            )
            (tmp_path / kind).mkdir()
            with worker_fleet(env, tmp_path / kind, 1):
                # Twice: the second in a process (or the horse of a worker) that has run it.
                for round_ in range(2):
                    job = _enqueue(connection, queue, "worker.jobs.evaluate_batch", payload)
                    assert _ended(job, 120) == "finished"
                    results[f"{kind} {round_}"] = job.return_value()
    finally:
        connection.close()
    first = _timeless(results["fork 0"])
    assert len(first) == len(payload["items"])
    for name, result in results.items():
        assert _timeless(result) == first, name


def test_rqs_alarm_stops_a_job_in_the_workers_own_process(
    tmp_path: Path, gaitlab_env: dict[str, str], redis_url: str, queue_name: str
) -> None:
    with _simple_worker(tmp_path, gaitlab_env, redis_url, queue_name) as (fleet, connection):
        pid = fleet.procs[0].pid
        born = _registered(connection, queue_name)
        job = _enqueue(
            connection, queue_name, "tests.dispatch.jobs.sleep", {"seconds": 60}, job_timeout=1
        )
        assert _ended(job) == "failed"
        assert "JobTimeoutException" in (job.latest_result().exc_string or "")
        echo = _enqueue(connection, queue_name, "tests.dispatch.jobs.echo", {"n": 1})
        assert _ended(echo) == "finished"
        assert echo.return_value()["worker"] == str(pid)  # no fork
        assert _registered(connection, queue_name) == born  # and not replaced
    assert _starts(tmp_path) == 1


@pytest.mark.slow
def test_a_job_stuck_past_the_alarm_is_failed_and_the_process_replaced(
    tmp_path: Path, gaitlab_env: dict[str, str], redis_url: str, queue_name: str
) -> None:
    with _simple_worker(tmp_path, gaitlab_env, redis_url, queue_name) as (fleet, connection):
        pid = fleet.procs[0].pid
        born = _registered(connection, queue_name)[pid]
        job = _enqueue(
            connection, queue_name, "tests.dispatch.jobs.stuck", {"seconds": 120}, job_timeout=1
        )
        assert _ended(job, 90) == "failed"
        assert "without returning to Python" in (job.latest_result().exc_string or "")
        _replaced(connection, queue_name, pid, born)
        # The new process's alarm works: the stuck job's blocked SIGALRM did not carry over.
        timed = _enqueue(
            connection, queue_name, "tests.dispatch.jobs.sleep", {"seconds": 60}, job_timeout=1
        )
        assert _ended(timed) == "failed"
        echo = _enqueue(connection, queue_name, "tests.dispatch.jobs.echo", {"n": 2})
        assert _ended(echo) == "finished" and echo.return_value()["worker"] == str(pid)
        assert fleet.procs[0].poll() is None and list(_registered(connection, queue_name)) == [pid]
    assert _starts(tmp_path) == 2


def test_a_stop_job_command_stops_the_job_and_replaces_the_process(
    tmp_path: Path, gaitlab_env: dict[str, str], redis_url: str, queue_name: str
) -> None:
    from rq.command import send_stop_job_command

    from dispatch.connection import JOB_SERIALIZER

    with _simple_worker(tmp_path, gaitlab_env, redis_url, queue_name) as (fleet, connection):
        pid = fleet.procs[0].pid
        born = _registered(connection, queue_name)[pid]
        job = _enqueue(connection, queue_name, "tests.dispatch.jobs.sleep", {"seconds": 120})
        wait_for(lambda: job.get_status(refresh=True) == "started", 60, "the job to start")
        send_stop_job_command(connection, job.id, serializer=JOB_SERIALIZER)
        assert _ended(job) == "stopped"
        _replaced(connection, queue_name, pid, born)
        echo = _enqueue(connection, queue_name, "tests.dispatch.jobs.echo", {"n": 3})
        assert _ended(echo) == "finished" and echo.return_value()["worker"] == str(pid)
    assert _starts(tmp_path) == 2


def test_the_process_is_replaced_after_max_jobs(
    tmp_path: Path, gaitlab_env: dict[str, str], redis_url: str, queue_name: str
) -> None:
    with _simple_worker(
        tmp_path, gaitlab_env, redis_url, queue_name, GAITLAB_WORKER_MAX_JOBS="2"
    ) as (fleet, connection):
        jobs = [
            _enqueue(connection, queue_name, "tests.dispatch.jobs.echo", {"n": n}) for n in range(5)
        ]
        assert [_ended(job) for job in jobs] == ["finished"] * 5
        pids = {job.return_value()["worker"] for job in jobs}
        assert pids == {str(fleet.procs[0].pid)}  # one process id all along
        wait_for(lambda: _starts(tmp_path) == 3, 60, "the third process")
    log = (tmp_path / "worker-0.log").read_text()
    assert log.count("to be replaced (2 jobs done)") == 2


def test_a_worker_over_its_memory_bound_asks_to_be_replaced(
    redis_url: str, queue_name: str
) -> None:
    from dispatch.connection import job_queue, redis_connection

    connection = redis_connection(redis_url, connect_timeout=5)
    queue = job_queue(connection, queue_name)
    below = InProcessWorker([queue], connection=connection, max_memory_mb=resident_mb() + 512)
    above = InProcessWorker([queue], connection=connection, max_memory_mb=1)
    try:
        below._note_recycling()
        above._note_recycling()
        assert below.recycle is None and not below.replaceable
        assert above.recycle is not None and "MiB resident" in above.recycle
        assert above.replaceable
        above.terminating = True  # told to stop: it stops, it is not replaced
        assert not above.replaceable
    finally:
        connection.close()
