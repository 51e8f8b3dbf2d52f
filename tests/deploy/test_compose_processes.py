"""docker-compose.yml's services as real processes on this machine, no Docker.

Each gaitlab service runs its own command as compose gives it (`command:`, or the
Dockerfile's ENTRYPOINT + CMD for the api), with its own `environment:` interpolated from
test values for the .env variables. The mapping onto this machine is the smallest that
works: the host names `redis` and `postgres` in URLs become 127.0.0.1 and the ports those
of the session's Redis and PostgreSQL (tests/conftest.py), POSTGRES_DB names a fresh
database of the test's own (role postgres, trust auth, so the password is not checked),
GAITLAB_QUEUE a queue of its own, and the api's container port 8000 a free port
(`--host 0.0.0.0` becomes 127.0.0.1).
Services start in depends_on order, each waiting until its dependencies' compose
healthchecks (run as commands here too) pass.
"""

from __future__ import annotations

import os
import secrets
import signal
import subprocess
from collections.abc import Iterator
from contextlib import suppress
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import httpx
import psutil
import pytest

from tests.scheduler.fleet import TINY, free_port, wait_for

from .compose import (
    container_ports,
    environment,
    healthcheck_command,
    load_compose,
    on_this_machine,
    service_command,
    to_loopback,
)

pytestmark = [pytest.mark.redis, pytest.mark.postgres, pytest.mark.slow]

# The programs the image would run: this checkout's .venv, or (GAITLAB_TEST_IMAGE_BIN) the
# bin folder of a virtualenv installed as the Dockerfile installs, non-editable.
BIN = Path(
    os.environ.get("GAITLAB_TEST_IMAGE_BIN") or Path(__file__).resolve().parents[2] / ".venv/bin"
)
EXECUTABLES = {"gaitlab": str(BIN / "gaitlab")}
INFRASTRUCTURE = {"redis", "postgres"}  # provided by this machine, not started here


class Services:
    """The compose services as processes, each in its own process group."""

    def __init__(
        self,
        compose: dict[str, Any],
        base_env: dict[str, str],
        logs: Path,
        token: str,
        infrastructure: dict[str, int],
    ) -> None:
        self.services = compose["services"]
        self.infrastructure = infrastructure  # redis and postgres: their loopback ports
        self.token = token  # GAITLAB_API_TOKEN, as .env gives it
        self.base_env = base_env
        self.logs = logs
        self.ports = {
            port: free_port()
            for service in self.services.values()
            if service.get("build")
            for port in container_ports(service)
        }
        self.procs: dict[str, list[subprocess.Popen[bytes]]] = {}

    def env(self, name: str) -> dict[str, str]:
        hosts = set(self.services)
        mapped = {
            k: to_loopback(v, hosts, self.infrastructure)
            for k, v in environment(self.services[name]).items()
        }
        return {**self.base_env, **mapped}

    def argv(self, name: str) -> list[str]:
        return on_this_machine(service_command(self.services[name]), EXECUTABLES, self.ports)

    def start(self, name: str) -> subprocess.Popen[bytes]:
        index = len(self.procs.setdefault(name, []))
        with open(self.logs / f"{name}-{index}.log", "wb") as log:
            proc = subprocess.Popen(
                self.argv(name),
                env=self.env(name),
                cwd=self.logs,  # like the image's WORKDIR: no .env, no source tree
                stdout=log,
                stderr=subprocess.STDOUT,
                start_new_session=True,
            )
        self.procs[name].append(proc)
        return proc

    def healthy(self, name: str) -> bool:
        argv = on_this_machine(healthcheck_command(self.services[name]), EXECUTABLES, self.ports)
        try:
            done = subprocess.run(
                argv, env=self.env(name), cwd=self.logs, capture_output=True, timeout=30
            )
        except subprocess.TimeoutExpired:
            return False
        return done.returncode == 0

    def wait_healthy(self, name: str) -> None:
        def check() -> bool:
            for proc in self.procs[name]:
                assert proc.poll() is None, f"{name} exited:\n{self.log(name)[-4000:]}"
            return self.healthy(name)

        wait_for(check, 120, f"{name}'s healthcheck to pass", every=0.5)

    def start_healthy(self, name: str, replicas: int = 1) -> None:
        for dependency in self.services[name].get("depends_on") or {}:
            if dependency not in INFRASTRUCTURE:
                assert dependency in self.procs, f"{name} needs {dependency} started first"
        for _ in range(replicas):
            self.start(name)
        self.wait_healthy(name)

    def log(self, name: str, index: int = 0) -> str:
        return (self.logs / f"{name}-{index}.log").read_text(errors="replace")

    def kill(self, proc: subprocess.Popen[bytes]) -> None:
        """SIGKILL its process group and every process it started, as a crash (or the
        end of a container) would: RQ puts each work horse in a process group of its
        own (os.setpgrp), so the group alone would leave the horse finishing its job."""
        family: list[psutil.Process] = []
        with suppress(psutil.NoSuchProcess):
            family = psutil.Process(proc.pid).children(recursive=True)
        with suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        for child in family:
            with suppress(psutil.NoSuchProcess):
                child.kill()
        proc.wait(timeout=10)
        psutil.wait_procs(family, timeout=10)

    def stop(self) -> None:
        everything = [p for procs in self.procs.values() for p in procs if p.poll() is None]
        for proc in everything:
            with suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGTERM)
        for proc in everything:
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                self.kill(proc)


@pytest.fixture
def services(
    tmp_path: Path,
    gaitlab_env: dict[str, str],
    redis_url: str,
    queue_name: str,
    postgres_database: str,
    postgres_role: str,
    postgres_admin_url: str,
) -> Iterator[Services]:
    variables = {  # what .env would hold
        "POSTGRES_USER": postgres_role,
        "POSTGRES_PASSWORD": secrets.token_hex(8),
        "POSTGRES_DB": postgres_database,
        "GAITLAB_API_TOKEN": secrets.token_hex(8),
        "GAITLAB_QUEUE": queue_name,
    }
    compose = load_compose(variables)
    ports = {"redis": urlsplit(redis_url).port, "postgres": urlsplit(postgres_admin_url).port}
    infrastructure = {host: port for host, port in ports.items() if port}
    running = Services(
        compose, gaitlab_env, tmp_path, variables["GAITLAB_API_TOKEN"], infrastructure
    )
    try:
        yield running
    finally:
        running.stop()


def _run(api: str, run_id: int) -> dict[str, Any]:
    run: dict[str, Any] = httpx.get(f"{api}/runs/{run_id}", timeout=10).json()
    assert run["status"] not in ("failed", "cancelled"), run
    return run


def _submit(api: str, token: str, seed: int, **overrides: Any) -> int:
    body = {"preset": "demo", "overrides": {**TINY, **overrides}, "seed": seed}
    denied = httpx.post(f"{api}/runs", json=body, timeout=10)
    assert denied.status_code == 401  # the token from .env guards the API
    created = httpx.post(
        f"{api}/runs", json=body, headers={"Authorization": f"Bearer {token}"}, timeout=10
    )
    assert created.status_code == 201, created.text
    return int(created.json()["id"])


def _running_a_job(redis_url: str, queue: str, pids: set[int]) -> tuple[int, str] | None:
    """(pid, job id) of one of `pids` whose work horse has started a job, if any."""
    from redis import Redis
    from rq import Queue, Worker
    from rq.job import Job, JobStatus
    from rq.serializers import JSONSerializer

    connection = Redis.from_url(redis_url)
    for worker in Worker.all(queue=Queue(queue, connection=connection)):
        job_id = worker.get_current_job_id()
        if worker.pid in pids and job_id:
            job = Job.fetch_many([job_id], connection=connection, serializer=JSONSerializer)[0]
            if job is not None and job.get_status() == JobStatus.STARTED:
                return int(worker.pid), str(job_id)
    return None


def _finished(api: str, run_id: int) -> dict[str, Any]:
    return wait_for(
        lambda: (run := _run(api, run_id))["status"] == "finished" and run,
        300,
        f"run {run_id} to finish",
        every=0.5,
    )


def test_the_compose_services_run_a_run_and_survive_a_killed_worker(
    services: Services, redis_url: str, queue_name: str
) -> None:
    services.start_healthy("api")
    services.start_healthy("scheduler")
    services.start_healthy("worker", replicas=2)
    workers = services.procs["worker"]
    for proc in workers:  # the worker's environment holds Redis and nothing else
        env = psutil.Process(proc.pid).environ()
        assert not {k for k in env if k.startswith(("DATABASE", "POSTGRES"))}
    api = f"http://127.0.0.1:{services.ports[8000]}"
    fleet = wait_for(
        lambda: len((f := httpx.get(f"{api}/fleet", timeout=10).json())["workers"]) == 2 and f,
        60,
        "both workers on the api's /fleet",
    )
    assert fleet["backend"] == "rq"
    health = httpx.get(f"{api}/healthz", timeout=10).json()
    assert health["database"]["detail"] == "postgresql"

    first = _finished(api, _submit(api, services.token, seed=5))
    assert first["generation"] == first["generations_total"] == TINY["generations"]
    champion = httpx.get(f"{api}/runs/{first['id']}/champion", timeout=10)
    assert champion.status_code == 200
    assert champion.json()["fitness"] == first["best_fitness"]
    assert len(champion.json()["programs"]) == 3

    # Longer episodes for the second run, so that a worker is easily caught inside one.
    second = _submit(api, services.token, seed=11, **{"sim.duration": 1.5})
    pids = {proc.pid: proc for proc in workers}
    victim_pid, job_id = wait_for(
        lambda: _running_a_job(redis_url, queue_name, set(pids)),
        120,
        "a worker running a job of the second run",
        every=0.02,
    )
    victim = pids[victim_pid]
    services.kill(victim)  # the worker and its work horse, as a crash would
    assert job_id.startswith(f"gaitlab-r{second}-")
    assert _run(api, second)["status"] == "running"
    survivor = next(proc for proc in workers if proc is not victim)

    run = _finished(api, second)
    assert run["generation"] == run["generations_total"]
    assert survivor.poll() is None, services.log("worker", workers.index(survivor))
    # The batch died with the worker: the coordinator saw it lost and sent it again.
    assert f"job {job_id} lost" in services.log("scheduler")
    generations = httpx.get(f"{api}/runs/{second}/generations", timeout=10).json()["items"]
    assert [g["generation"] for g in generations] == list(range(int(TINY["generations"])))
    assert httpx.get(f"{api}/runs/{second}/champion", timeout=10).status_code == 200
    assert services.healthy("worker")  # the survivor still answers for this host
