"""`gaitlab up` as a real process: the topology it starts, a run through it, and that it
leaves no process behind, whether stopped by Ctrl-C or by the death of its API."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import threading
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import Any

import httpx
import psutil
import pytest

from tests.scheduler.fleet import (
    GAITLAB,
    TINY,
    busy_worker_pids,
    free_port,
    healthy,
    wait_for,
)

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


def _run(api: str) -> int:
    body = {"preset": "demo", "overrides": TINY, "seed": 4}
    created = httpx.post(f"{api}/runs", json=body, timeout=10)
    assert created.status_code == 201, created.text
    return int(created.json()["id"])


def _finished(api: str, run_id: int) -> bool:
    run: dict[str, Any] = httpx.get(f"{api}/runs/{run_id}", timeout=10).json()
    assert run["status"] not in ("failed", "cancelled"), run
    return run["status"] == "finished"


def _workers(proc: subprocess.Popen[bytes]) -> list[psutil.Process]:
    """The `gaitlab worker` children of `gaitlab up` (a dead one not yet reaped is not)."""
    found = []
    for child in psutil.Process(proc.pid).children():
        with suppress(psutil.Error):  # a zombie has no command line
            if _command(child).endswith(" worker"):
                found.append(child)
    return found


def _redis_env(env: dict[str, str], redis_url: str, queue: str, tmp_path: Path) -> dict[str, str]:
    return {
        **env,
        "REDIS_URL": redis_url,
        "GAITLAB_QUEUE": queue,
        "DATABASE_URL": f"sqlite:///{(tmp_path / 'up.db').as_posix()}",
    }


@pytest.mark.redis
def test_up_with_redis_restarts_a_killed_worker_and_stops_everything_when_the_api_dies(
    tmp_path: Path, gaitlab_env: dict[str, str], redis_url: str, queue_name: str
) -> None:
    from redis import Redis
    from rq import Queue, Worker

    env = _redis_env(gaitlab_env, redis_url, queue_name, tmp_path)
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
        first = {w.pid for w in _workers(proc)}
        family = _family(proc)

        run_id = _run(api)
        busy = wait_for(
            lambda: set(busy_worker_pids(redis_url, queue_name)) & first, 120, "a busy worker"
        )
        dead = psutil.Process(min(busy))
        dead.kill()  # mid-job; its horse runs on and is cleaned up at the end
        wait_for(
            lambda: (
                f"(pid {dead.pid}) killed by SIGKILL; restarting it in 1 s "
                "(restart 1 of at most 5 a minute)" in _log(tmp_path)
            ),
            30,
            "news of the restart",
        )

        def replaced() -> set[int]:
            now = {w.pid for w in _workers(proc)}
            return now if len(now) == 2 and dead.pid not in now else set()

        workers = wait_for(replaced, 60, "a new worker in place of the dead one")
        wait_for(lambda: workers <= {w.pid for w in Worker.all(queue=queue)}, 60, "it registers")
        assert "(restart 1)" in _log(tmp_path)
        wait_for(lambda: _finished(api, run_id), 300, "the run to finish", every=0.5)
        assert proc.poll() is None and healthy(api)
        family += _family(proc)

        children = psutil.Process(proc.pid).children()
        server = next(c for c in children if " serve " in _command(c))
        server.kill()
        assert proc.wait(timeout=60) == 1, _log(tmp_path)
    assert _alive(family) == []
    log = _log(tmp_path)
    assert "api is gone and nothing can progress: stopping" in log
    assert _prefixed(log) == ["api", "migrate", "scheduler", "up", "worker.0", "worker.1"]
    # The surviving workers stopped cleanly: they took their registrations out of Redis.
    assert {w.pid for w in Worker.all(queue=queue)} <= {dead.pid}


@pytest.mark.redis
def test_up_killed_outright_takes_every_child_with_it_restarted_ones_too(
    tmp_path: Path, gaitlab_env: dict[str, str], redis_url: str, queue_name: str
) -> None:
    from redis import Redis
    from rq import Queue, Worker

    env = _redis_env(gaitlab_env, redis_url, queue_name, tmp_path)
    queue = Queue(queue_name, connection=Redis.from_url(redis_url))
    port = free_port()
    api = f"http://127.0.0.1:{port}"
    with _up(["--workers", "1", "--port", str(port)], env, tmp_path) as proc:
        _started(proc, api, tmp_path)
        wait_for(lambda: len(Worker.all(queue=queue)) == 1, 60, "the RQ worker")
        (dead,) = _workers(proc)
        dead.kill()
        wait_for(
            lambda: [w.pid for w in _workers(proc)] not in ([], [dead.pid]), 60, "a new worker"
        )
        (restarted,) = _workers(proc)
        wait_for(lambda: restarted.pid in {w.pid for w in Worker.all(queue=queue)}, 60, "it")
        family = _family(proc)
        assert restarted in family
        proc.kill()  # no Ctrl-C, no shutdown: the kernel tells each child
        proc.wait(timeout=10)
        try:
            wait_for(lambda: _alive(family) == [], 60, "every child to stop")
        finally:
            for left in _alive(family):
                left.kill()
    assert {w.pid for w in Worker.all(queue=queue)} <= {dead.pid}  # it stopped cleanly


def test_a_worker_that_keeps_exiting_is_restarted_with_a_backoff_then_left_down(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from gaitlab.cli import up

    monkeypatch.setattr(up, "RESTART_DELAYS", (0.0, 0.1, 0.2))
    monkeypatch.setattr(up, "RESTARTS_PER_MINUTE", 3)
    output = up._Output(len("worker.0"))
    env = dict(os.environ)
    child = up._Child("worker.0", ["/bin/sh", "-c", "echo started; exit 3"], critical=False)
    child.start(env, output)
    nobody = ("127.0.0.1", free_port())
    assert not up._supervise([child], output, threading.Event(), "http://x", nobody, env)
    lines = [line for line in capsys.readouterr().out.splitlines() if line.startswith("up ")]
    exits = [line.split("| ", 1)[1] for line in lines if "exited with code 3" in line]
    assert [text.split("; ", 1)[1] for text in exits] == [
        "restarting it in 0 s (restart 1 of at most 3 a minute)",
        "restarting it in 0.1 s (restart 2 of at most 3 a minute)",
        "restarting it in 0.2 s (restart 3 of at most 3 a minute)",
        "restarted 3 times within a minute, it is not restarted again (0 of 1 workers left)",
    ]
    assert sum("(restart " in line and ": pid " in line for line in lines) == 3
    assert lines[-1].endswith("the last worker is gone and nothing can progress: stopping")
