"""Test helpers for the fleet: tiny runs, real RQ worker processes, polling."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import time
import uuid
from collections.abc import Callable, Iterator
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import Any

from core.config import ExperimentConfig
from core.presets import build_preset

ROOT = Path(__file__).resolve().parents[2]
GAITLAB = str(ROOT / ".venv" / "bin" / "gaitlab")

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


def wait_for(condition: Callable[[], Any], timeout: float, what: str, every: float = 0.1) -> Any:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(every)
    raise AssertionError(f"timed out after {timeout:.0f}s waiting for {what}")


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


class WorkerFleet:
    """Real `gaitlab worker` processes (each in its own process group, horse included)."""

    def __init__(self, env: dict[str, str], log_dir: Path) -> None:
        self.env = env
        self.log_dir = log_dir
        self.procs: list[subprocess.Popen[bytes]] = []

    def start(self, count: int = 1) -> list[subprocess.Popen[bytes]]:
        started = []
        for _ in range(count):
            index = len(self.procs)
            log = open(self.log_dir / f"worker-{index}.log", "wb")  # noqa: SIM115
            proc = subprocess.Popen(
                [GAITLAB, "worker", "--name", f"test-worker-{uuid.uuid4().hex[:8]}-{index}"],
                env=self.env,
                cwd=ROOT,
                stdout=log,
                stderr=subprocess.STDOUT,
                start_new_session=True,
            )
            self.procs.append(proc)
            started.append(proc)
        return started

    def kill(self, proc: subprocess.Popen[bytes]) -> None:
        """SIGKILL the worker and its work horse at once, as a crash would.

        RQ puts the horse in a process group of its own, so it is found as a child.
        """
        import psutil

        try:
            family = [psutil.Process(proc.pid), *psutil.Process(proc.pid).children(True)]
        except psutil.NoSuchProcess:
            family = []
        for member in family:
            with suppress(psutil.NoSuchProcess):
                member.kill()
        with suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)

    def kill_all(self) -> None:
        for proc in self.procs:
            if proc.poll() is None:
                self.kill(proc)

    def stop(self) -> None:
        for proc in self.procs:
            if proc.poll() is None:
                try:
                    os.killpg(proc.pid, signal.SIGTERM)
                except ProcessLookupError:
                    continue
        for proc in self.procs:
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.kill(proc)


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
