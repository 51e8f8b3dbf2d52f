"""End to end over real processes: `gaitlab serve`, a coordinator and two RQ workers on a
queue of the test's own, a tmp SQLite database and the real Redis.

A tiny run is submitted over HTTP and polled to the end; its champion is fetched,
exported to C by the CLI and compiled; its video is rendered by a worker once `gaitlab replay`
POSTs for it (GET: 404 before, 202 while rendering, then 200 with an MP4).
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path
from typing import Any

import httpx
import pytest

from tests.api.seed import TINY
from tests.scheduler.fleet import (
    GAITLAB,
    ROOT,
    env_for,
    free_port,
    healthy,
    process,
    wait_for,
    worker_fleet,
)

pytestmark = [pytest.mark.redis, pytest.mark.slow]


def _finished(api: str, run_id: int) -> dict[str, Any] | None:
    run = httpx.get(f"{api}/runs/{run_id}", timeout=10).json()
    assert run["status"] not in ("failed", "cancelled"), run
    return run if run["status"] == "finished" else None


def test_a_run_submitted_over_http_ends_with_a_compiled_champion_and_a_video(
    tmp_path: Path, gaitlab_env: dict[str, str], redis_url: str, queue_name: str
) -> None:
    env = env_for(
        gaitlab_env,
        DATABASE_URL=f"sqlite:///{(tmp_path / 'e2e.db').as_posix()}",
        REDIS_URL=redis_url,
        GAITLAB_QUEUE=queue_name,
        GAITLAB_HEARTBEAT_SECONDS="1",
        GAITLAB_POLL_SECONDS="0.1",
    )
    port = free_port()
    api = f"http://127.0.0.1:{port}"
    logs = tmp_path
    serve = [GAITLAB, "serve", "--port", str(port), "--log-level", "warning"]
    with (
        process(serve, env, logs / "serve.log") as server,
        worker_fleet(env, logs, 2),
    ):
        wait_for(lambda: healthy(api) or server.poll() is not None, 60, "the API to start")
        assert server.poll() is None, (logs / "serve.log").read_text()
        with process([GAITLAB, "scheduler", "--backend", "rq"], env, logs / "scheduler.log"):
            body = {"preset": "demo", "overrides": TINY, "seed": 5, "name": "e2e"}
            key = {"Idempotency-Key": "e2e-submission"}
            created = httpx.post(f"{api}/runs", json=body, headers=key, timeout=10)
            assert created.status_code == 201, created.text
            retried = httpx.post(f"{api}/runs", json=body, headers=key, timeout=10)
            assert retried.status_code == 200 and retried.json()["id"] == created.json()["id"]
            run_id = created.json()["id"]
            run = wait_for(lambda: _finished(api, run_id), 300, "the run to finish", every=0.5)
        assert run["generation"] == run["generations_total"] == 2
        assert run["evaluations_done"] > 0 and run["evaluations_per_second"] > 0

        generations = httpx.get(f"{api}/runs/{run_id}/generations").json()["items"]
        assert [g["generation"] for g in generations] == [0, 1]
        champion = httpx.get(f"{api}/runs/{run_id}/champion").json()
        assert len(champion["programs"]) == 3 and len(champion["sync"]) == 4
        assert champion["fitness"] == run["best_fitness"]

        fleet = httpx.get(f"{api}/fleet").json()
        assert fleet["backend"] == "rq" and len(fleet["workers"]) == 2
        assert sum(w["evaluations_done"] for w in fleet["workers"]) > 0

        source = tmp_path / "champion.c"
        export = subprocess.run(
            [
                GAITLAB,
                "champion",
                str(run_id),
                "--format",
                "c",
                "--main",
                "--out",
                str(source),
                "--api",
                api,
            ],
            env=env,
            cwd=ROOT,
            capture_output=True,
            text=True,
            check=False,
        )
        assert export.returncode == 0, export.stderr
        if shutil.which("gcc"):
            binary = tmp_path / "champion"
            subprocess.run(
                ["gcc", "-ffp-contract=off", str(source), "-o", str(binary), "-lm"], check=True
            )
            rows = subprocess.run([str(binary), "5"], capture_output=True, text=True, check=True)
            assert len(rows.stdout.splitlines()) == 5

        # A read never starts the render: `gaitlab replay` POSTs for it, then polls GET.
        unasked = httpx.get(f"{api}/runs/{run_id}/champion/video", timeout=30)
        assert unasked.status_code == 404, unasked.text
        assert "POST" in unasked.json()["detail"]
        video = tmp_path / "champion.mp4"
        replay = subprocess.run(
            [
                GAITLAB,
                "replay",
                str(run_id),
                "--video",
                str(video),
                "--api",
                api,
                "--timeout",
                "300",
            ],
            env=env,
            cwd=ROOT,
            capture_output=True,
            text=True,
            check=False,
        )
        assert replay.returncode == 0, replay.stderr
        data = video.read_bytes()
        assert data[4:8] == b"ftyp"
        again = httpx.get(f"{api}/runs/{run_id}/champion/video", timeout=30)
        assert again.status_code == 200 and again.content == data


def _scheduler_stopped(log: Path, run_id: int) -> bool:
    return f"run {run_id}: stopped driving" in log.read_text(errors="replace")


def test_pause_over_http_stops_the_coordinator_and_resume_finishes_the_run(
    tmp_path: Path, gaitlab_env: dict[str, str]
) -> None:
    env = env_for(
        gaitlab_env,
        DATABASE_URL=f"sqlite:///{(tmp_path / 'pause.db').as_posix()}",
        GAITLAB_HEARTBEAT_SECONDS="0.5",
        GAITLAB_POLL_SECONDS="0.1",
        GAITLAB_LOCAL_WORKERS="1",
    )
    port = free_port()
    api = f"http://127.0.0.1:{port}"
    serve = [GAITLAB, "serve", "--port", str(port), "--log-level", "warning"]
    scheduler_log = tmp_path / "scheduler.log"
    with process(serve, env, tmp_path / "serve.log") as server:
        wait_for(lambda: healthy(api) or server.poll() is not None, 60, "the API to start")
        assert server.poll() is None, (tmp_path / "serve.log").read_text()
        scheduler = [GAITLAB, "scheduler", "--backend", "local", "--verbose"]
        with process(scheduler, env, scheduler_log) as coordinator:
            overrides = {**TINY, "generations": 6}
            run_id = httpx.post(
                f"{api}/runs", json={"preset": "demo", "overrides": overrides}, timeout=10
            ).json()["id"]

            def progressed() -> bool:
                run = httpx.get(f"{api}/runs/{run_id}", timeout=10).json()
                return run["status"] == "running" and run["generation"] >= 1

            wait_for(progressed, 300, "the first generation", every=0.2)
            paused = httpx.post(f"{api}/runs/{run_id}/pause", timeout=10)
            assert paused.status_code == 200 and paused.json()["status"] == "paused"
            wait_for(
                lambda: _scheduler_stopped(scheduler_log, run_id) or coordinator.poll() is not None,
                60,
                "the coordinator to stop driving the run",
            )
            assert coordinator.poll() is None, scheduler_log.read_text()[-2000:]
            held = httpx.get(f"{api}/runs/{run_id}", timeout=10).json()
            assert held["status"] == "paused" and held["lease_owner"] is None
            assert held["generation"] < 6
            conflict = httpx.post(f"{api}/runs/{run_id}/pause", timeout=10)
            assert conflict.status_code == 409

            resumed = httpx.post(f"{api}/runs/{run_id}/resume", timeout=10)
            assert resumed.status_code == 200 and resumed.json()["status"] == "queued"
            run = wait_for(lambda: _finished(api, run_id), 300, "the run to finish", every=0.5)
        assert run["generation"] == 6
        generations = httpx.get(f"{api}/runs/{run_id}/generations").json()["items"]
        assert [g["generation"] for g in generations] == list(range(6))
