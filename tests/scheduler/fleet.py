"""Test helpers for the fleet: tiny runs, real RQ worker processes, polling."""

from __future__ import annotations

import os
import socket
import subprocess
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

# The fleet and the polling are bench/'s (the benches run fleets too); the tests use them.
from bench.processes import (  # noqa: F401
    GAITLAB,
    ROOT,
    WORKER_KIND_ENV,
    WorkerFleet,
    wait_for,
    worker_kind,
)
from core.config import ExperimentConfig
from core.presets import build_preset

TINY = {
    "programs.population": 6,
    "generations": 3,
    "sync.population": 4,
    "sync.start_generation": 1,
    "sync.breed_every": 1,
    "sync.offspring": 2,
    "sync.random_partners": 1,
    "coevolution.relink_every": 2,
    "coevolution.relink_candidates": 2,
    "sim.duration": 0.5,
    "dispatch.batch_size": 2,
    "dispatch.stale_seconds": 6,
}


def tiny_config(seed: int = 3, **overrides: Any) -> ExperimentConfig:
    """A crab-walk run small enough for a fault test: about 40 half-second episodes."""
    return build_preset("demo", {**TINY, "seed": seed, **overrides})


def free_port() -> int:
    """A loopback port nobody listens on right now."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


@contextmanager
def process(args: list[str], env: dict[str, str], log: Path) -> Iterator[subprocess.Popen[bytes]]:
    """A child process logging to `log`, terminated (then killed) on exit."""
    with open(log, "wb") as out:
        proc = subprocess.Popen(args, env=env, cwd=ROOT, stdout=out, stderr=subprocess.STDOUT)
    try:
        yield proc
    finally:
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=5)


def healthy(api: str) -> bool:
    """Whether the API at `api` answers /healthz with 200."""
    import httpx

    try:
        return httpx.get(f"{api}/healthz", timeout=2).status_code == 200
    except httpx.TransportError:
        return False


def env_for(base: dict[str, str], **extra: str) -> dict[str, str]:
    env = dict(base)
    env["PYTHONPATH"] = str(ROOT)  # test job functions live in tests/
    env.update(extra)
    return env


@contextmanager
def worker_fleet(env: dict[str, str], log_dir: Path, count: int) -> Iterator[WorkerFleet]:
    fleet = WorkerFleet(env, log_dir)
    fleet.start(count)
    try:
        yield fleet
    finally:
        fleet.stop()


def busy_worker_pids(redis_url: str, queue: str) -> list[int]:
    """Pids of the workers on `queue` that are in the middle of a job right now."""
    from redis import Redis
    from rq import Queue, Worker

    connection = Redis.from_url(redis_url)
    workers = Worker.all(queue=Queue(queue, connection=connection))
    return [int(w.pid) for w in workers if w.get_current_job_id() and w.pid]


# A job that holds while a gate file exists, so a fault can strike while every worker is
# busy; it then evaluates exactly as worker.jobs.evaluate_batch does.
GATED_JOB = "tests.scheduler.fleet.gated_evaluate_batch"
GATE_ENV = "GAITLAB_TEST_GATE"


def gated_evaluate_batch(payload: dict[str, Any]) -> dict[str, Any]:
    """worker.jobs.evaluate_batch, started once the file named by $GAITLAB_TEST_GATE is
    gone (or after two minutes). A job held there says so: GATE.PID.held exists."""
    from worker.jobs import evaluate_batch

    gate = os.environ.get(GATE_ENV)
    if gate and Path(gate).exists():
        Path(f"{gate}.{os.getpid()}.held").touch()
    deadline = time.monotonic() + 120
    while gate and Path(gate).exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    result: dict[str, Any] = evaluate_batch(payload)
    return result


def held_at_gate(gate: Path) -> set[int]:
    """Pids of the processes (work horses) whose job has reached the gate."""
    return {int(p.name.split(".")[-2]) for p in gate.parent.glob(f"{gate.name}.*.held")}


class PrivateRedis:
    """A redis-server of the test's own on a free port, without persistence: killed and
    started again, it comes back empty; shut down with `save()`, with its data."""

    def __init__(self, log_dir: Path) -> None:
        self.port = free_port()
        self.url = f"redis://127.0.0.1:{self.port}/0"
        self.log_dir = log_dir
        self.starts = 0
        self.proc: subprocess.Popen[bytes] | None = None

    def start(self) -> None:
        from redis import Redis

        self.starts += 1
        log = self.log_dir / f"redis-{self.starts}.log"
        args = ["redis-server", "--port", str(self.port), "--bind", "127.0.0.1"]
        args += ["--save", "", "--appendonly", "no", "--logfile", str(log)]
        args += ["--dir", str(self.log_dir), "--dbfilename", "redis.rdb"]
        self.proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
        client = Redis(port=self.port, socket_connect_timeout=1)
        try:
            wait_for(lambda: self.answers(client), 10, "redis-server to start")
        finally:
            client.close()

    @staticmethod
    def answers(client: Any) -> bool:
        try:
            return bool(client.ping())
        except Exception:  # noqa: BLE001 - not up yet
            return False

    def kill(self) -> None:
        """SIGKILL: what it held is gone (it never saves)."""
        if self.proc is not None and self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(timeout=10)
        (self.log_dir / "redis.rdb").unlink(missing_ok=True)

    def save(self) -> None:
        """SHUTDOWN SAVE: it stops, and the next start() loads what it held."""
        from redis import Redis

        assert self.proc is not None
        client = Redis(port=self.port)
        try:
            client.shutdown(save=True)
        finally:
            client.close()
        self.proc.wait(timeout=30)


@contextmanager
def private_redis(log_dir: Path) -> Iterator[PrivateRedis]:
    server = PrivateRedis(log_dir)
    server.start()
    try:
        yield server
    finally:
        server.kill()
