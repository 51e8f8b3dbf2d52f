"""docker-compose.yml and the Dockerfile for real, through Docker: built, started with four
workers (the `stack` fixture, tests/deploy/conftest.py), runs submitted over REST to the
published port, faults made with Docker itself: a worker container killed, the scheduler
restarted, Redis restarted with its data lost, the workers scaled down and up; and
`down -v` leaves nothing behind.

Every run must finish with what the embedded default (SQLite and the local pool, the
machinery of `gaitlab run`) gives for its config: the same generations, the same champion
and the same evaluations, none lost or counted twice, whatever happened on the way.
"""

from __future__ import annotations

import re
from functools import partial
from pathlib import Path
from typing import Any

import httpx
import psycopg
import pytest

from api.views import champion_out, evaluation_out
from core.presets import build_preset
from db import queries
from dispatch.backends import LocalDispatcher
from gaitlab.app.reader import RunReader
from gaitlab.wiring.database import open_database
from tests.scheduler.fleet import TINY, wait_for
from tests.scheduler.runs import create_run, drive, make_settings

from .conftest import QUEUE, SERVICES, WORKERS, Stack

pytestmark = [pytest.mark.slow, pytest.mark.timeout(1800)]

# TINY's populations over more generations and longer episodes, so that a fault lands
# mid-run: about 100 evaluations of 1 to 2 s episodes, a minute on two cores.
RUN = {**TINY, "generations": 6}


# ---- runs: over REST in the stack, and the same config on the embedded default -----------


def _submit(stack: Stack, seed: int, **overrides: Any) -> int:
    body = {"preset": "demo", "overrides": {**RUN, **overrides}, "seed": seed}
    headers = {"Authorization": f"Bearer {stack.token}"}
    created = httpx.post(f"{stack.api}/runs", json=body, headers=headers, timeout=30)
    assert created.status_code == 201, created.text
    return int(created.json()["id"])


def _get(stack: Stack, path: str) -> Any:
    response = httpx.get(f"{stack.api}{path}", timeout=30)
    assert response.status_code == 200, (path, response.status_code, response.text)
    return response.json()


def _status(stack: Stack, run_id: int) -> dict[str, Any]:
    run: dict[str, Any] = _get(stack, f"/runs/{run_id}")
    assert run["status"] not in ("failed", "cancelled"), run
    return run


def _answers(stack: Stack, path: str) -> Any:
    """The API's answer, or None while it cannot answer (its database restarting...)."""
    try:
        response = httpx.get(f"{stack.api}{path}", timeout=10)
    except httpx.TransportError:
        return None
    return response.json() if response.status_code == 200 else None


def _reached(stack: Stack, run_id: int, generation: int) -> dict[str, Any]:
    """Wait until the run is running with `generation` generations done (the fault lands
    mid-run: it must not have finished yet)."""

    def there() -> dict[str, Any] | None:
        run = _status(stack, run_id)
        if run["generation"] < generation and run["status"] == "finished":
            raise AssertionError(f"run {run_id} finished before generation {generation}: {run}")
        return run if run["generation"] >= generation else None

    run: dict[str, Any] = wait_for(there, 300, f"run {run_id} at generation {generation}")
    assert run["status"] == "running", run
    return run


def _finished(stack: Stack, run_id: int) -> dict[str, Any]:
    def done() -> dict[str, Any] | None:
        run = _answers(stack, f"/runs/{run_id}")
        if run is not None:
            assert run["status"] not in ("failed", "cancelled"), run
        return run if run is not None and run["status"] == "finished" else None

    result: dict[str, Any] = wait_for(done, 600, f"run {run_id} to finish", every=0.5)
    return result


def _evaluations(stack: Stack, run_id: int) -> list[dict[str, Any]]:
    items: list[dict[str, Any]] = []
    while True:
        page = _get(stack, f"/runs/{run_id}/evaluations?offset={len(items)}&limit=500")
        items += page["items"]
        if len(items) >= page["total"]:
            return items


def _in_stack(stack: Stack, run_id: int) -> dict[str, Any]:
    """Everything the API says about a finished run."""
    return {
        "run": _finished(stack, run_id),
        "generations": _get(stack, f"/runs/{run_id}/generations")["items"],
        "champion": _get(stack, f"/runs/{run_id}/champion"),
        "evaluations": _evaluations(stack, run_id),
    }


def _embedded(tmp: Path, seed: int, **overrides: Any) -> dict[str, Any]:
    """The same config driven by `gaitlab run`'s machinery (SQLite, the local pool),
    read back in the API's shapes."""
    config = build_preset("demo", {**RUN, **overrides, "seed": seed})
    url = f"sqlite:///{tmp / f'reference-{seed}.db'}"
    run_id = create_run(url, config)
    assert drive(url, run_id, LocalDispatcher(2), make_settings(tmp)) == "finished"
    sessions = open_database(url)
    reader = RunReader(sessions)
    with sessions.begin() as session:
        champion = queries.get_champion(session=session, run_id=run_id)
        assert champion is not None
        rows = queries.evaluations_of_run(
            session=session, run_id=run_id, generation=None, offset=0, limit=10**6
        )
        return {
            "run": reader.run(run_id),
            "generations": reader.generations(run_id),
            "champion": champion_out(champion).model_dump(mode="json"),
            "evaluations": [evaluation_out(row).model_dump(mode="json") for row in rows],
        }


# What differs between two runs of one config: ids, times, which worker, how many tries.
_RUN_FIELDS = ("status", "generation", "generations_total", "best_fitness", "config")
_VARYING = {"seconds", "created_at", "updated_at", "run_id", "id", "worker", "attempts",
            "enqueued_at", "finished_at", "cache_hits", "cached"}  # fmt: skip


def _same(value: Any) -> Any:
    """`value` without what may vary, at any depth (a result's own `seconds` too)."""
    if isinstance(value, dict):
        return {k: _same(v) for k, v in value.items() if k not in _VARYING}
    if isinstance(value, list):
        return [_same(v) for v in value]
    return value


def _assert_same_run(got: dict[str, Any], reference: dict[str, Any]) -> None:
    run, expected = got["run"], reference["run"]
    assert {k: run[k] for k in _RUN_FIELDS} == {k: expected[k] for k in _RUN_FIELDS}
    assert _same(got["generations"]) == _same(reference["generations"])
    assert _same([got["champion"]]) == _same([reference["champion"]])
    # No evaluation lost or counted twice: the same rows, each done once, same results.
    assert _same(got["evaluations"]) == _same(reference["evaluations"])
    assert {e["status"] for e in got["evaluations"]} == {"done"}
    assert run["evaluations_done"] == expected["evaluations_done"] == len(got["evaluations"])
    # A result served from the cache is one the run had already paid for.
    assert sum(g["evaluations"] for g in got["generations"]) >= run["cache_hits"]


# ---- the tests, in the order they run ------------------------------------------------------


def test_the_stack_runs_in_docker_and_every_service_is_healthy(stack: Stack) -> None:
    containers = stack.containers()
    assert {stack.service_of(c) for c in containers} == SERVICES
    assert len(stack.containers("worker")) == WORKERS
    for container in containers:
        found = stack.inspect(container)
        assert found["HostConfig"]["NetworkMode"] == "host"
        assert found["State"]["Health"]["Status"] == "healthy", found["State"]["Health"]
    health = _get(stack, "/healthz")
    assert health["database"]["detail"] == "postgresql"
    fleet = _get(stack, "/fleet")
    assert fleet["backend"] == "rq" and len(fleet["workers"]) == WORKERS
    dashboard = httpx.get(f"http://127.0.0.1:{stack.ports['dashboard']}/", timeout=30)
    assert dashboard.status_code == 200 and "rq" in dashboard.text.lower()
    denied = httpx.post(f"{stack.api}/runs", json={"preset": "demo"}, timeout=30)
    assert denied.status_code == 401  # GAITLAB_API_TOKEN from the environment guards it
    # PostgreSQL, on a loopback every process of the machine shares, asks for the password.
    url = f"postgresql://gaitlab:{{}}@127.0.0.1:{stack.ports['postgres']}/gaitlab"
    with pytest.raises(psycopg.OperationalError, match="password"):
        psycopg.connect(url.format("wrong"), connect_timeout=10).close()
    psycopg.connect(url.format(stack.env["POSTGRES_PASSWORD"]), connect_timeout=10).close()
    # Each worker's healthcheck vouches for its own worker alone, though the containers
    # share the host's name and their workers often the pid.
    names = stack.worker_names()
    assert len(names) == WORKERS, names
    for name, container in names.items():
        said = stack.run("exec", container, "gaitlab", "health", "--role", "worker")
        assert [n for n in names if n in said] == [name], said
    # Workers see Redis and nothing else.
    for container in stack.containers("worker"):
        env = stack.inspect(container)["Config"]["Env"]
        assert not [e for e in env if e.startswith(("DATABASE", "POSTGRES"))], env


def test_a_demo_run_over_rest_gives_the_embedded_defaults_champion(
    stack: Stack, tmp_path: Path
) -> None:
    run_id = _submit(stack, seed=5)
    got = _in_stack(stack, run_id)
    reference = _embedded(tmp_path, seed=5)
    _assert_same_run(got, reference)
    assert got["run"]["cache_hits"] == reference["run"]["cache_hits"]
    lisp = httpx.get(f"{stack.api}/runs/{run_id}/champion/export?format=lisp", timeout=30)
    assert lisp.status_code == 200 and got["champion"]["programs"][0] in lisp.text


def _redis(stack: Stack) -> Any:
    from redis import Redis

    return Redis(host="127.0.0.1", port=stack.ports["redis"], socket_timeout=10)


def _busy_worker(stack: Stack, run_id: int, names: dict[str, str]) -> tuple[str, str] | None:
    """(container, job id) of a worker (`names`: RQ name -> container) in the middle of one
    of the run's jobs."""
    from rq import Queue, Worker

    with _redis(stack) as connection:
        for worker in Worker.all(queue=Queue(QUEUE, connection=connection)):
            job = worker.get_current_job_id()
            if job and job.startswith(f"gaitlab-r{run_id}-") and worker.name in names:
                return names[worker.name], job
    return None


def _queued(stack: Stack) -> bool:
    from rq import Queue

    with _redis(stack) as connection:
        return bool(Queue(QUEUE, connection=connection).count)


def _started(stack: Stack, job_id: str) -> bool:
    """Whether the job is in the started state (not finished, failed or gone)."""
    from rq.job import Job, JobStatus
    from rq.serializers import JSONSerializer

    with _redis(stack) as connection:
        (job,) = Job.fetch_many([job_id], connection=connection, serializer=JSONSerializer)
        return job is not None and job.get_status() == JobStatus.STARTED


def _first_request(job_id: str) -> str:
    """The request id of a batch's first evaluation, from its job id
    (gaitlab-r1-TOKEN-g0000_f_0004-n2-HASH-a1 -> g0000.f.0004)."""
    found = re.match(r"gaitlab-r\d+-[0-9a-f]+-(?P<first>.+)-n\d+-[0-9a-f]+-a\d+$", job_id)
    assert found, job_id
    return found["first"].replace("_", ".")


def test_a_killed_worker_container_loses_nothing(stack: Stack, tmp_path: Path) -> None:
    overrides = {"sim.duration": 2.0}
    run_id = _submit(stack, seed=7, **overrides)
    _reached(stack, run_id, 1)
    lost = None
    for _ in range(3):  # a job may finish in the instant before its container dies
        busy = partial(_busy_worker, stack, run_id, stack.worker_names())
        container, job = wait_for(busy, 120, "a worker inside a job", every=0.05)
        stack.run("kill", container)
        if _started(stack, job):
            lost = job  # its worker is gone: nobody will finish it
            break
    assert lost is not None, "every killed worker had just finished its job"
    assert _status(stack, run_id)["status"] == "running"
    got = _in_stack(stack, run_id)
    _assert_same_run(got, _embedded(tmp_path, seed=7, **overrides))
    # The batch died with its container, and the coordinator sent it again.
    tries = {e["request_id"]: e["attempts"] for e in got["evaluations"]}
    assert tries[_first_request(lost)] >= 2, (lost, tries)
    stack.compose("up", "-d", "--no-build", "--no-recreate", "--scale", f"worker={WORKERS}")
    stack.wait_healthy()


def test_a_restarted_scheduler_resumes_the_run(stack: Stack, tmp_path: Path) -> None:
    overrides = {"sim.duration": 1.5}
    run_id = _submit(stack, seed=11, **overrides)
    owner = _reached(stack, run_id, 2)["lease_owner"]
    assert owner
    stack.compose("restart", "scheduler")  # SIGTERM: it hands the run back, then starts again

    def taken_over() -> bool:
        run = _answers(stack, f"/runs/{run_id}")
        if run is None:
            return False
        return run["lease_owner"] not in (None, owner) or run["status"] == "finished"

    wait_for(taken_over, 300, "the restarted scheduler to take the run", every=0.5)
    got = _in_stack(stack, run_id)
    _assert_same_run(got, _embedded(tmp_path, seed=11, **overrides))
    stack.wait_healthy()


def test_redis_restarted_with_its_data_lost(stack: Stack, tmp_path: Path) -> None:
    overrides = {"sim.duration": 1.6}
    run_id = _submit(stack, seed=13, **overrides)
    _reached(stack, run_id, 2)
    (redis,) = stack.containers("redis")
    volumes = [m["Name"] for m in stack.inspect(redis)["Mounts"] if m["Type"] == "volume"]
    # With no worker to take them, the run's next jobs wait on the queue for certain (a
    # race against busy workers is lost on a loaded machine): losing Redis loses them.
    stack.compose("up", "-d", "--no-build", "--no-deps", "--scale", "worker=0", "worker")
    wait_for(partial(_queued, stack), 300, "jobs waiting on the queue", every=0.2)
    stack.run("kill", redis)
    stack.compose("rm", "-f", "redis")
    stack.run("volume", "rm", *volumes)  # the queue, its jobs, the workers' records
    stack.compose("up", "-d", "--no-build", "--no-deps", "redis")
    stack.compose("up", "-d", "--no-build", "--no-deps", "--scale", f"worker={WORKERS}", "worker")
    got = _in_stack(stack, run_id)
    _assert_same_run(got, _embedded(tmp_path, seed=13, **overrides))
    # What was in flight vanished with Redis and was sent again.
    assert max(e["attempts"] for e in got["evaluations"]) >= 2
    stack.wait_healthy()  # the workers registered again on the new Redis
    assert len(_get(stack, "/fleet")["workers"]) == WORKERS


def test_scaling_the_workers_to_one_and_back_to_four_mid_run(stack: Stack, tmp_path: Path) -> None:
    overrides = {"sim.duration": 1.7}
    run_id = _submit(stack, seed=17, **overrides)
    _reached(stack, run_id, 1)
    # SIGTERM: each stopped worker finishes the batch in hand, unregisters and exits; the
    # scale-down lasts about one batch, well inside the rest of the run.
    with stack.logs_followed("worker"):  # the stopped workers' logs outlive them
        stack.compose("up", "-d", "--no-build", "--no-deps", "--scale", "worker=1", "worker")
    assert len(stack.containers("worker")) == 1
    listed = _get(stack, "/fleet")["workers"]
    assert len(listed) == 1, (listed, stack.containers("worker"))  # none left behind
    at = _status(stack, run_id)["generation"]
    _reached(stack, run_id, at + 1)  # one worker carries the run on
    stack.compose("up", "-d", "--no-build", "--no-deps", "--scale", f"worker={WORKERS}", "worker")
    assert len(stack.containers("worker")) == WORKERS
    got = _in_stack(stack, run_id)
    _assert_same_run(got, _embedded(tmp_path, seed=17, **overrides))
    stack.wait_healthy()
    assert len(_get(stack, "/fleet")["workers"]) == WORKERS


def test_down_v_leaves_nothing_behind(stack: Stack) -> None:
    stack.save_logs()
    stack.compose("down", "-v", "--remove-orphans", "--timeout", "20")
    label = f"label=com.docker.compose.project={stack.project}"
    assert stack.containers(every=True) == []
    assert stack.run("volume", "ls", "-q", "--filter", label).split() == []
    assert stack.run("network", "ls", "-q", "--filter", label).split() == []
    with pytest.raises(httpx.TransportError):
        httpx.get(f"{stack.api}/healthz", timeout=5)
