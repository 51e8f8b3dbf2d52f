"""Real processes for the benches (and the tests, which import them from here): `gaitlab
worker` fleets, and polling for what they do."""

from __future__ import annotations

import os
import signal
import subprocess
import time
import uuid
from collections.abc import Callable
from contextlib import suppress
from pathlib import Path
from typing import Any

__all__ = ["GAITLAB", "ROOT", "WORKER_KIND_ENV", "WorkerFleet", "wait_for", "worker_kind"]

ROOT = Path(__file__).resolve().parents[1]
GAITLAB = str(ROOT / ".venv" / "bin" / "gaitlab")


def wait_for(condition: Callable[[], Any], timeout: float, what: str, every: float = 0.1) -> Any:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(every)
    raise AssertionError(f"timed out after {timeout:.0f}s waiting for {what}")


# `gaitlab worker --kind` for the fleets started here when set (fork or simple), so the
# fault tests and benches run against either kind; an env given with GAITLAB_WORKER_KIND
# keeps its own.
WORKER_KIND_ENV = "GAITLAB_TEST_WORKER_KIND"


def worker_kind() -> str:
    """The kind of `gaitlab worker` the fleets run: $GAITLAB_TEST_WORKER_KIND, else the
    command's default."""
    from gaitlab.cli.fleet import DEFAULT_WORKER_KIND

    return os.environ.get(WORKER_KIND_ENV) or DEFAULT_WORKER_KIND.value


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
            args = [GAITLAB, "worker", "--name", f"test-worker-{uuid.uuid4().hex[:8]}-{index}"]
            kind = os.environ.get(WORKER_KIND_ENV)
            if kind and "GAITLAB_WORKER_KIND" not in self.env:
                args += ["--kind", kind]
            proc = subprocess.Popen(
                args,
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
