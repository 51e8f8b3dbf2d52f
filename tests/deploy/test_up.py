"""`gaitlab up` as a real process: the topology it starts, a run through it, and that it
leaves no process behind, whether stopped by Ctrl-C or by the death of its API."""

from __future__ import annotations

import re
import signal
import subprocess
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import Any

import httpx
import psutil
import pytest

from tests.scheduler.fleet import GAITLAB, TINY, free_port, healthy, wait_for

pytestmark = pytest.mark.slow


@contextmanager
def _up(args: list[str], env: dict[str, str], cwd: Path) -> Iterator[subprocess.Popen[bytes]]:
    with open(cwd / "up.log", "wb") as log:
        proc = subprocess.Popen(
            [GAITLAB, "up", *args],
            env=env,
            cwd=cwd,  # no .env here: the environment alone configures it
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
    try:
        yield proc
    finally:
        if proc.poll() is None:  # the test failed midway: clean up the hard way
            family = psutil.Process(proc.pid).children(recursive=True)
            proc.kill()
            proc.wait(timeout=10)
            for child in family:
                with suppress(psutil.NoSuchProcess):
                    child.kill()


def _family(proc: subprocess.Popen[bytes]) -> list[psutil.Process]:
    return psutil.Process(proc.pid).children(recursive=True)


def _alive(processes: list[psutil.Process]) -> list[psutil.Process]:
    alive = []
    for process in processes:
        with suppress(psutil.NoSuchProcess):
            if process.is_running() and process.status() != psutil.STATUS_ZOMBIE:
                alive.append(process)
    return alive


def _command(process: psutil.Process) -> str:
    return " ".join(process.cmdline())


def _log(cwd: Path) -> str:
    return (cwd / "up.log").read_text(errors="replace")


def _started(proc: subprocess.Popen[bytes], api: str, cwd: Path) -> None:
    wait_for(lambda: healthy(api) or proc.poll() is not None, 120, "the API of gaitlab up")
    assert proc.poll() is None, _log(cwd)
    wait_for(lambda: f"dashboard: {api}/" in _log(cwd), 30, "the dashboard's address")


def _prefixed(log: str) -> list[str]:
    lines = log.splitlines()
    assert lines
    for line in lines:
        assert re.match(r"^[a-z][\w.]* +\| ", line), line
    return sorted({line.split("|")[0].strip() for line in lines})


def test_up_runs_a_run_on_the_local_pool_and_ctrl_c_stops_every_process(
    tmp_path: Path, gaitlab_env: dict[str, str]
) -> None:
    port = free_port()
    api = f"http://127.0.0.1:{port}"
    with _up(["--workers", "2", "--port", str(port)], gaitlab_env, tmp_path) as proc:
        _started(proc, api, tmp_path)
        body = {"preset": "demo", "overrides": TINY, "seed": 4}
        created = httpx.post(f"{api}/runs", json=body, timeout=10)
        assert created.status_code == 201, created.text
        run_id = created.json()["id"]

        def finished() -> dict[str, Any] | None:
            run: dict[str, Any] = httpx.get(f"{api}/runs/{run_id}", timeout=10).json()
            assert run["status"] not in ("failed", "cancelled"), run
            return run if run["status"] == "finished" else None

        run = wait_for(finished, 300, "the run to finish", every=0.5)
        assert run["generation"] == TINY["generations"]
        assert httpx.get(f"{api}/runs/{run_id}/champion", timeout=10).status_code == 200

        children = psutil.Process(proc.pid).children()
        assert sorted(_command(c).split(" ", 2)[2] for c in children) == [
            "scheduler --backend local",
            f"serve --host 127.0.0.1 --port {port}",
        ]
        family = _family(proc)
        pool = [p for p in family if "multiprocessing.spawn" in _command(p)]
        assert 1 <= len(pool) <= 2  # the coordinator's pool: GAITLAB_LOCAL_WORKERS=2
        assert (tmp_path / "home" / "gaitlab.db").exists()  # SQLite in GAITLAB_HOME

        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=60) == 0, _log(tmp_path)
    assert _alive(family) == []
    log = _log(tmp_path)
    assert _prefixed(log) == ["api", "migrate", "scheduler", "up"]
    assert "stopped all 2 processes" in log


def test_up_with_redis_reports_a_dead_worker_and_stops_everything_when_the_api_dies(
    tmp_path: Path, gaitlab_env: dict[str, str], redis_url: str, queue_name: str
) -> None:
    from redis import Redis
    from rq import Queue, Worker

    env = {
        **gaitlab_env,
        "REDIS_URL": redis_url,
        "GAITLAB_QUEUE": queue_name,
        "DATABASE_URL": f"sqlite:///{(tmp_path / 'up.db').as_posix()}",
    }
    queue = Queue(queue_name, connection=Redis.from_url(redis_url))
    port = free_port()
    api = f"http://127.0.0.1:{port}"
    with _up(["--workers", "2", "--port", str(port), "--grace", "20"], env, tmp_path) as proc:
        _started(proc, api, tmp_path)
        wait_for(lambda: len(Worker.all(queue=queue)) == 2, 60, "two RQ workers on the queue")
        children = psutil.Process(proc.pid).children()
        assert sorted(_command(c).split(" ", 2)[2] for c in children) == [
            "scheduler --backend rq",
            f"serve --host 127.0.0.1 --port {port}",
            "worker",
            "worker",
        ]
        workers = [c for c in children if _command(c).endswith(" worker")]
        family = _family(proc)

        dead = workers[0]
        dead.kill()
        wait_for(lambda: "it is not restarted (1 of 2 workers left)" in _log(tmp_path), 30, "news")
        assert f"(pid {dead.pid}) killed by SIGKILL" in _log(tmp_path)
        assert proc.poll() is None and healthy(api)  # the rest carries on

        children = psutil.Process(proc.pid).children()
        server = next(c for c in children if " serve " in _command(c))
        server.kill()
        assert proc.wait(timeout=60) == 1, _log(tmp_path)
    assert _alive(family) == []
    log = _log(tmp_path)
    assert "api is gone and nothing can progress: stopping" in log
    assert _prefixed(log) == ["api", "migrate", "scheduler", "up", "worker.0", "worker.1"]
    # The surviving worker stopped cleanly: it took its registration out of Redis.
    assert {w.pid for w in Worker.all(queue=queue)} <= {dead.pid}
