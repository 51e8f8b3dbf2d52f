"""A run's champion over HTTP: the pair, its exports (compiled, imported, parsed back),
its trajectory and its video (rendered by the API's local process pool, no Redis)."""

from __future__ import annotations

import shutil
import subprocess
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from db import queries
from db.engine import write_session
from evolution.lisp import read_program_file
from tests.api.conftest import TOKEN
from tests.api.seed import CHAMPION, Seeder


def test_champion_has_lisp_programs_sync_per_leg_and_terms(
    client: TestClient, seeder: Seeder
) -> None:
    run_id = seeder.finished_run()
    best = client.get(f"/runs/{run_id}/champion").json()
    assert best["programs"] == CHAMPION["programs"]
    assert best["function_set"] == "gaitlab-1"
    assert best["sync"] == [
        {"leg": "FL", "reversed": False, "phase": 0.0},
        {"leg": "FR", "reversed": False, "phase": 0.5},
        {"leg": "BL", "reversed": True, "phase": 0.25},
        {"leg": "BR", "reversed": True, "phase": 0.75},
    ]
    assert best["sync_spec"] == "+:0,+:1/2,-:1/4,-:3/4"
    assert best["generation"] == 1  # the better of the two seeded generations
    assert best["status"] == "ok" and isinstance(best["distance"], float)
    assert best["terms"] and all(isinstance(v, float) for v in best["terms"].values())
    assert best["fitness"] == client.get(f"/runs/{run_id}").json()["best_fitness"]


def test_a_run_without_champion_is_404_with_a_reason(client: TestClient, seeder: Seeder) -> None:
    run_id = seeder.run()
    for suffix in ("", "/export", "/trajectory", "/video"):
        response = client.get(f"/runs/{run_id}/champion{suffix}")
        assert response.status_code == 404
        assert "no champion yet" in response.json()["detail"]
    response = client.post(f"/runs/{run_id}/champion/video")
    assert response.status_code == 404 and "no champion yet" in response.json()["detail"]


def test_lisp_export_parses_back_with_the_strict_parser(client: TestClient, seeder: Seeder) -> None:
    run_id = seeder.finished_run()
    response = client.get(f"/runs/{run_id}/champion/export", params={"format": "lisp"})
    assert response.status_code == 200
    assert response.headers["content-disposition"] == (
        f'attachment; filename="run-{run_id}-champion.lisp"'
    )
    parsed = read_program_file(response.text)
    assert parsed.function_set == "gaitlab-1"
    assert parsed.sync == ((False, False, True, True), (0.0, 0.5, 0.25, 0.75))
    from evolution.lisp import format_tree

    assert [format_tree(t) for t in parsed.programs] == CHAMPION["programs"]


@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")
def test_c_export_compiles_and_runs(client: TestClient, seeder: Seeder, tmp_path: Path) -> None:
    run_id = seeder.finished_run()
    response = client.get(f"/runs/{run_id}/champion/export", params={"format": "c", "main": "true"})
    assert response.headers["content-disposition"].endswith(f'run-{run_id}-champion.c"')
    source = tmp_path / "gait.c"
    source.write_text(response.text)
    binary = tmp_path / "gait"
    subprocess.run(
        ["gcc", "-O2", "-ffp-contract=off", str(source), "-o", str(binary), "-lm"], check=True
    )
    rows = subprocess.run([str(binary), "3", "0.01"], check=True, capture_output=True, text=True)
    lines = rows.stdout.strip().splitlines()
    assert len(lines) == 3 and len(lines[0].split()) == 13  # t and 12 joint angles


def test_python_export_is_a_module_computing_the_targets(
    client: TestClient, seeder: Seeder, tmp_path: Path
) -> None:
    import importlib.util

    import numpy as np

    from evolution.records import Pair
    from evolution.targets import pair_targets

    run_id = seeder.finished_run()
    response = client.get(f"/runs/{run_id}/champion/export", params={"format": "python"})
    assert response.headers["content-disposition"].endswith('champion.py"')
    path = tmp_path / "gait.py"
    path.write_text(response.text)
    spec = importlib.util.spec_from_file_location("gait", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    t = np.arange(50) * 0.01
    expected = pair_targets(Pair.from_payload(CHAMPION), steps=50, dt=0.01, period=1.0)
    assert np.array_equal(module.targets(t), expected)


def test_json_export_carries_the_pair_setup_and_result(client: TestClient, seeder: Seeder) -> None:
    run_id = seeder.finished_run()
    response = client.get(f"/runs/{run_id}/champion/export", params={"format": "json"})
    assert response.headers["content-type"].startswith("application/json")
    document = response.json()
    assert document["run"] == run_id
    assert document["champion"]["programs"] == CHAMPION["programs"]
    assert document["setup"]["sim"]["duration"] == 0.5
    assert document["result"]["trajectory"]
    bad = client.get(f"/runs/{run_id}/champion/export", params={"format": "rust"})
    assert bad.status_code == 422 and "query format" in bad.json()["detail"]


def test_trajectory_is_the_stored_series_with_distance(client: TestClient, seeder: Seeder) -> None:
    run_id = seeder.finished_run()
    trajectory = client.get(f"/runs/{run_id}/champion/trajectory").json()
    assert trajectory["columns"] == ["t", "x", "y", "z"]
    points = trajectory["points"]
    assert len(points) >= 5 and all(len(p) == 4 for p in points)
    assert [p[0] for p in points] == sorted(p[0] for p in points)
    assert trajectory["distance"][0] == [points[0][0], 0.0]
    assert len(trajectory["distance"]) == len(points)


def _wait_for_video(client: TestClient, path: str, timeout: float = 240.0) -> Any:
    deadline = time.monotonic() + timeout
    response = client.get(path)
    while response.status_code == 202 and time.monotonic() < deadline:
        assert response.headers["retry-after"] == str(response.json()["retry_after"])
        time.sleep(0.5)
        response = client.get(path)
    return response


def test_video_is_rendered_on_post_once_then_served_from_the_database(
    client: TestClient, seeder: Seeder
) -> None:
    run_id = seeder.finished_run()
    path = f"/runs/{run_id}/champion/video"
    unasked = client.get(path)
    assert unasked.status_code == 404
    assert f"POST {path} to render it" in unasked.json()["detail"]
    first = client.post(path)
    assert first.status_code == 202
    assert first.json()["status"] == "rendering"
    assert first.headers["location"] == path and first.headers["retry-after"] == "2"
    assert client.post(path).status_code == 202  # rendering already: nothing new started
    response = _wait_for_video(client, path)
    assert response.status_code == 200, response.text
    data = response.content
    assert response.headers["content-type"] == "video/mp4"
    assert data[4:8] == b"ftyp"
    with seeder.sessions() as session:
        artifact = queries.get_artifact(session=session, run_id=run_id, kind="video")
        assert artifact is not None and artifact.status == "ready" and artifact.data == data
    again = client.get(path)
    assert again.status_code == 200 and again.content == data
    ready = client.post(path)
    assert ready.status_code == 200 and ready.json()["status"] == "ready"


def test_a_failed_render_is_502_with_the_error_and_a_post_renders_again(
    client: TestClient, seeder: Seeder
) -> None:
    run_id = seeder.finished_run()
    path = f"/runs/{run_id}/champion/video"
    # A champion the renderer cannot build: its function set knows no `tan`.
    with write_session(seeder.sessions) as session:
        champion = queries.get_champion(session=session, run_id=run_id)
        assert champion is not None
        champion.programs = ["(tan x)", "x", "x"]
    assert client.post(path).status_code == 202
    response = _wait_for_video(client, path)
    assert response.status_code == 502
    assert response.headers["content-type"] == "application/problem+json"
    body = response.json()
    assert "rendering the champion's video failed" in body["detail"]
    assert f"POST {path}" in body["detail"]
    assert "tan" in body["error"]
    stored = client.get(path)
    assert stored.status_code == 502 and stored.json()["error"] == body["error"]
    assert client.post(path).status_code == 202


def test_a_video_is_503_while_the_queue_does_not_answer(
    make_client: Callable[..., TestClient], seeder: Seeder
) -> None:
    run_id = seeder.finished_run()
    client = make_client(REDIS_URL="redis://127.0.0.1:9/0")  # nothing listens there
    path = f"/runs/{run_id}/champion/video"
    for _ in range(2):
        response = client.post(path)
        assert response.status_code == 503
        assert response.json()["detail"].startswith("redis unreachable: ")
    # The refused start left no "rendering" row behind: nothing was started.
    assert client.get(path).status_code == 404


def test_a_read_never_starts_a_render_when_a_token_is_set(
    make_client: Callable[..., TestClient], seeder: Seeder
) -> None:
    run_id = seeder.finished_run()
    client = make_client(GAITLAB_API_TOKEN=TOKEN)
    path = f"/runs/{run_id}/champion/video"
    for _ in range(3):
        assert client.get(path).status_code == 404
    refused = client.post(path)
    assert refused.status_code == 401
    with seeder.sessions() as session:
        assert queries.get_artifact(session=session, run_id=run_id, kind="video") is None
    started = client.post(path, headers={"Authorization": f"Bearer {TOKEN}"})
    assert started.status_code == 202
