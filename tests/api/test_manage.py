"""Finding and managing runs: labels, filters, deleting many, ids never reused."""

from __future__ import annotations

from collections.abc import Callable

from fastapi.testclient import TestClient

from tests.api.conftest import TOKEN
from tests.api.seed import TINY, Seeder, tiny_config


def _submit(client: TestClient, preset: str = "demo", **body: object) -> int:
    response = client.post("/runs", json={"preset": preset, "overrides": TINY, **body})
    assert response.status_code == 201, response.text
    return int(response.json()["id"])


def test_tags_and_note_are_edited_with_patch(client: TestClient) -> None:
    run_id = _submit(client)
    assert client.get(f"/runs/{run_id}").json()["tags"] == []
    response = client.patch(f"/runs/{run_id}", json={"tags": ["seeds", "b", "seeds"], "note": "hi"})
    assert response.status_code == 200, response.text
    assert (response.json()["tags"], response.json()["note"]) == (["seeds", "b"], "hi")
    kept = client.patch(f"/runs/{run_id}", json={"tags": ["c"]}).json()
    assert (kept["tags"], kept["note"]) == (["c"], "hi")
    cleared = client.patch(f"/runs/{run_id}", json={"note": None}).json()
    assert (cleared["tags"], cleared["note"]) == (["c"], None)
    assert client.get("/runs").json()["items"][0]["tags"] == ["c"]
    bad = client.patch(f"/runs/{run_id}", json={"tags": ["no spaces"]})
    assert bad.status_code == 422 and bad.json()["errors"][0]["loc"][:3] == ["body", "tags", 0]
    assert client.patch(f"/runs/{run_id}", json={"note": "a\x00b"}).status_code == 422
    assert client.patch("/runs/999", json={"tags": []}).status_code == 404


def test_runs_are_found_by_name_preset_task_robot_tag_status_and_date(
    client: TestClient,
) -> None:
    crab = _submit(client, name="Crab walk, small")
    lizard = _submit(client, preset="lizard-walk", name="lizard")
    client.patch(f"/runs/{lizard}", json={"tags": ["seeds"]})
    client.post(f"/runs/{crab}/pause")

    def ids(**params: str) -> list[int]:
        page = client.get("/runs", params=params)
        assert page.status_code == 200, page.text
        assert page.json()["total"] == len(page.json()["items"])
        return [r["id"] for r in page.json()["items"]]

    assert ids() == [lizard, crab]
    assert ids(name="CRAB") == [crab]
    assert ids(preset="lizard-walk") == [lizard]
    assert ids(task="crab-walk") == [crab] and ids(robot="lizard") == [lizard]
    assert ids(tag="seeds") == [lizard] and ids(status="paused") == [crab]
    assert ids(created_after="2000-01-01", created_before="2999-01-01") == [lizard, crab]
    assert ids(created_after="2999-01-01T00:00:00+02:00") == []
    assert client.get("/runs", params={"name": "a\x00"}).status_code == 422
    assert client.get("/runs", params={"created_before": "0.5"}).status_code == 422


def test_delete_many_skips_running_and_missing_and_ids_are_not_reused(
    client: TestClient, seeder: Seeder
) -> None:
    first = seeder.run()
    running = seeder.run()
    newest = seeder.run()
    seeder.claim()  # the oldest queued: first
    response = client.request("DELETE", "/runs", json={"ids": [newest, first, running, 999]})
    assert response.status_code == 200, response.text
    assert response.json() == {"deleted": [running, newest], "running": [first], "missing": [999]}
    again = _submit(client)
    assert again > newest
    assert client.request("DELETE", "/runs", json={"ids": []}).status_code == 422


def test_changes_need_the_token(make_client: Callable[..., TestClient], seeder: Seeder) -> None:
    client = make_client(GAITLAB_API_TOKEN=TOKEN)
    run_id = seeder.run()
    assert client.patch(f"/runs/{run_id}", json={"tags": ["x"]}).status_code == 401
    assert client.request("DELETE", "/runs", json={"ids": [run_id]}).status_code == 401
    auth = {"Authorization": f"Bearer {TOKEN}"}
    assert client.patch(f"/runs/{run_id}", json={"tags": ["x"]}, headers=auth).status_code == 200
    deleted = client.request("DELETE", "/runs", json={"ids": [run_id]}, headers=auth)
    assert deleted.json()["deleted"] == [run_id]


def test_run_again_reads_the_config_back(client: TestClient, seeder: Seeder) -> None:
    run_id = seeder.run(tiny_config(seed=3))
    config = client.get(f"/runs/{run_id}").json()["config"]
    again = client.post("/runs", json={"config": config})
    assert again.status_code == 201 and again.json()["config"] == config
