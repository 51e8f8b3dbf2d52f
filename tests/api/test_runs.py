"""Runs over HTTP: submit, list, show, status changes, delete, generations, evaluations."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient

from tests.api.seed import TINY, Seeder, tiny_config


def test_submit_a_preset_with_overrides_queues_the_run(client: TestClient) -> None:
    response = client.post(
        "/runs",
        json={"preset": "demo", "overrides": {**TINY, "generations": 3}, "seed": 7, "name": "x"},
    )
    assert response.status_code == 201, response.text
    run = response.json()
    assert response.headers["location"] == f"/runs/{run['id']}"
    assert run["status"] == "queued"
    assert (run["name"], run["seed"], run["preset"]) == ("x", 7, "demo")
    assert run["generations_total"] == 3
    assert run["config"]["evolution"]["programs"]["population"] == 6
    assert run["config"]["seed"] == 7
    assert run["timings"]["started_at"] is None
    assert client.get(f"/runs/{run['id']}").json()["config"] == run["config"]


def test_submit_a_full_config(client: TestClient) -> None:
    config = tiny_config(seed=11).model_dump(mode="json")
    response = client.post("/runs", json={"config": config, "name": "full"})
    assert response.status_code == 201, response.text
    run = response.json()
    assert run["preset"] is None
    assert run["config"] == {**config, "name": "full"}


def test_a_bad_override_is_422_naming_the_override(client: TestClient) -> None:
    response = client.post("/runs", json={"preset": "demo", "overrides": {"programs.populaton": 8}})
    assert response.status_code == 422
    body = response.json()
    assert body["errors"][0]["loc"] == ["body", "overrides", "programs.populaton"]
    assert "programs.populaton" in body["detail"] and "no field 'populaton'" in body["detail"]

    response = client.post("/runs", json={"preset": "demo", "overrides": {"generations": 0}})
    assert response.status_code == 422
    assert response.json()["errors"][0]["loc"] == ["body", "overrides", "generations"]
    assert "evolution.generations" in response.json()["detail"]


def test_each_bad_override_is_reported_under_its_own_key(client: TestClient) -> None:
    overrides = {"sim.duration": "abc", "task.posture_wieght": 0, "generations": 0}
    response = client.post("/runs", json={"preset": "demo", "overrides": overrides})
    assert response.status_code == 422
    by_key = {tuple(d["loc"]): d["msg"] for d in response.json()["errors"]}
    assert set(by_key) == {("body", "overrides", key) for key in overrides}
    assert "no field 'posture_wieght'" in by_key[("body", "overrides", "task.posture_wieght")]
    assert by_key[("body", "overrides", "sim.duration")].startswith("sim.duration: ")
    assert client.get("/runs").json()["total"] == 0  # nothing was stored


def test_a_bad_config_field_is_422_naming_the_field(client: TestClient) -> None:
    config = tiny_config().model_dump(mode="json")
    config["evolution"]["programs"]["population"] = -1
    response = client.post("/runs", json={"config": config})
    assert response.status_code == 422
    message = response.json()["detail"]
    assert "body config.evolution.programs.population" in message
    assert "greater than or equal to 1" in message


def test_submit_rejects_unknown_fields_and_needs_one_source(client: TestClient) -> None:
    response = client.post("/runs", json={"preset": "demo", "colour": "red"})
    assert response.status_code == 422
    assert "body colour" in response.json()["detail"]
    assert "Extra inputs are not permitted" in response.json()["detail"]
    empty = client.post("/runs", json={})
    assert empty.status_code == 422
    assert empty.json()["detail"] == "body preset: Field required"
    both = {"preset": "demo", "config": tiny_config().model_dump(mode="json")}
    response = client.post("/runs", json=both)
    assert response.status_code == 422
    assert response.json()["detail"] == "body preset: Extra inputs are not permitted"
    response = client.post("/runs", json={"preset": "moonwalk"})
    assert response.status_code == 422
    assert "body preset" in response.json()["detail"]


def test_list_filters_by_status_and_pages_with_a_total(client: TestClient, seeder: Seeder) -> None:
    ids = [seeder.run() for _ in range(5)]
    client.post(f"/runs/{ids[0]}/cancel")
    page = client.get("/runs", params={"limit": 2}).json()
    assert page["total"] == 5
    assert [r["id"] for r in page["items"]] == [ids[4], ids[3]]  # newest first
    page = client.get("/runs", params={"limit": 2, "offset": 4}).json()
    assert [r["id"] for r in page["items"]] == [ids[0]]
    cancelled = client.get("/runs", params={"status": "cancelled"}).json()
    assert cancelled["total"] == 1 and cancelled["items"][0]["status"] == "cancelled"
    assert client.get("/runs", params={"status": "asleep"}).status_code == 422
    response = client.get("/runs", params={"limit": 1000})
    assert response.status_code == 422
    assert "query limit" in response.json()["detail"]


def test_show_reports_progress_rates_and_timings(client: TestClient, seeder: Seeder) -> None:
    run_id = seeder.finished_run(generations=2)
    run = client.get(f"/runs/{run_id}").json()
    assert run["status"] == "finished"
    assert (run["generation"], run["generations_total"]) == (2, 2)
    assert run["evaluations_done"] == 6 and run["cache_hits"] == 4
    assert run["timings"]["driving_seconds"] == 4.0  # two generations of 2 s each
    assert run["evaluations_per_second"] == 6 / 4.0
    assert run["best_fitness"] is not None
    timings = run["timings"]
    assert timings["started_at"] <= timings["finished_at"]
    assert timings["duration_seconds"] >= 0


def test_unknown_run_is_404_everywhere(client: TestClient) -> None:
    for method, path in [
        ("GET", "/runs/999"),
        ("POST", "/runs/999/pause"),
        ("POST", "/runs/999/resume"),
        ("POST", "/runs/999/cancel"),
        ("DELETE", "/runs/999"),
        ("GET", "/runs/999/generations"),
        ("GET", "/runs/999/evaluations"),
        ("GET", "/runs/999/champion"),
        ("GET", "/runs/999/champion/export"),
        ("GET", "/runs/999/champion/trajectory"),
        ("GET", "/runs/999/champion/video"),
        ("POST", "/runs/999/champion/video"),
    ]:
        response = client.request(method, path)
        assert response.status_code == 404, (method, path, response.text)
        assert response.json()["detail"] == "no run 999"
    assert client.get("/runs/0").status_code == 422
    assert client.get("/runs/abc").status_code == 422


def test_pause_resume_cancel_follow_the_transition_table(
    client: TestClient, seeder: Seeder
) -> None:
    run_id = seeder.run()
    paused = client.post(f"/runs/{run_id}/pause", json={"reason": "lunch"})
    assert paused.status_code == 200
    assert (paused.json()["status"], paused.json()["reason"]) == ("paused", "lunch")
    again = client.post(f"/runs/{run_id}/pause")
    assert again.status_code == 409
    assert again.headers["content-type"] == "application/problem+json"
    assert again.json() == {
        "type": "about:blank",
        "title": "Conflict",
        "status": 409,
        "detail": f"run {run_id}: cannot pause a run that is paused",
        "instance": f"/runs/{run_id}/pause",
        "run_status": "paused",
    }
    assert client.post(f"/runs/{run_id}/resume").json()["status"] == "queued"
    assert client.post(f"/runs/{run_id}/resume").status_code == 409
    assert client.post(f"/runs/{run_id}/cancel").json()["status"] == "cancelled"
    for action in ("pause", "resume", "cancel"):
        assert client.post(f"/runs/{run_id}/{action}").status_code == 409
    response = client.post(f"/runs/{run_id}/pause", json={"reason": "x" * 501})
    assert response.status_code == 422 and "body reason" in response.json()["detail"]


def test_pausing_a_running_run_takes_its_lease(client: TestClient, seeder: Seeder) -> None:
    run_id = seeder.run()
    seeder.claim()
    assert client.get(f"/runs/{run_id}").json()["lease_owner"] == "test-coordinator"
    paused = client.post(f"/runs/{run_id}/pause").json()
    assert paused["status"] == "paused" and paused["lease_owner"] is None


@pytest.mark.parametrize("action", ["pause", "cancel"])
def test_a_stopped_runs_evaluations_are_listed(
    client: TestClient, seeder: Seeder, action: str
) -> None:
    """Paused or cancelled mid-generation: what had come back is listed, what was in flight
    left no row."""
    run_id = seeder.run()
    seeder.claim()
    seeder.generation(run_id, 0)
    seeder.open_generation(run_id, 1, evaluations=3, done=2)
    assert client.post(f"/runs/{run_id}/{action}").status_code == 200
    response = client.get(f"/runs/{run_id}/evaluations")
    assert response.status_code == 200, response.text
    statuses = [(e["generation"], e["status"]) for e in response.json()["items"]]
    assert statuses == [(0, "done")] * 3 + [(1, "done")] * 2


def test_delete_refuses_a_running_run_and_removes_the_rest(
    client: TestClient, seeder: Seeder
) -> None:
    running = seeder.run()
    seeder.claim()
    seeder.generation(running, 0)
    response = client.delete(f"/runs/{running}")
    assert response.status_code == 409
    assert "pause or cancel it" in response.json()["detail"]
    client.post(f"/runs/{running}/cancel")
    assert client.delete(f"/runs/{running}").status_code == 204
    assert client.get(f"/runs/{running}").status_code == 404
    assert client.get(f"/runs/{running}/champion").status_code == 404
    assert client.delete(f"/runs/{running}").status_code == 404


def test_generations_since_serves_incremental_polling(client: TestClient, seeder: Seeder) -> None:
    run_id = seeder.run()
    seeder.claim()
    empty = client.get(f"/runs/{run_id}/generations").json()
    assert empty["items"] == [] and empty["last_generation"] is None
    seeder.generation(run_id, 0)
    first = client.get(f"/runs/{run_id}/generations").json()
    assert [g["generation"] for g in first["items"]] == [0]
    seeder.generation(run_id, 1)
    seeder.generation(run_id, 2)
    since = first["last_generation"]
    update = client.get(f"/runs/{run_id}/generations", params={"since": since}).json()
    assert [g["generation"] for g in update["items"]] == [1, 2]
    assert update["last_generation"] == 2
    row = update["items"][0]
    assert row["best_f"] <= row["mean_f"] <= row["worst_f"]
    assert row["tree_size_mean"] == row["stats"]["size_mean"] > 0
    none = client.get(f"/runs/{run_id}/generations", params={"since": 2}).json()
    assert none["items"] == [] and none["last_generation"] == 2


def test_evaluations_are_paginated(client: TestClient, seeder: Seeder) -> None:
    run_id = seeder.run()
    seeder.claim()
    seeder.generation(run_id, 0, evaluations=3)
    seeder.generation(run_id, 1, evaluations=3)
    page = client.get(f"/runs/{run_id}/evaluations", params={"limit": 4}).json()
    assert page["total"] == 6 and len(page["items"]) == 4
    rest = client.get(f"/runs/{run_id}/evaluations", params={"offset": 4}).json()
    assert len(rest["items"]) == 2
    ids = [e["id"] for e in page["items"] + rest["items"]]
    assert len(set(ids)) == 6
    one = client.get(f"/runs/{run_id}/evaluations", params={"generation": 1}).json()
    assert one["total"] == 3 and {e["generation"] for e in one["items"]} == {1}
    item = page["items"][0]
    assert item["status"] == "done" and item["worker"] == "test-worker"
    assert [leg["leg"] for leg in item["sync"]] == ["FL", "FR", "BL", "BR"]
    assert len(item["programs"]) == 3
    assert "trajectory" not in item["result"]
