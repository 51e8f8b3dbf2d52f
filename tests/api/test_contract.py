"""The API's contract as tools see it: one problem-details error shape, text the database
can store, strict input, Allow headers, readable operation ids, binary declared binary."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest
from fastapi.testclient import TestClient

from tests.api.seed import CHAMPION, Seeder

PROBLEM_KEYS = {"type", "title", "status", "detail", "instance"}


def _problem(response: Any, status: int) -> dict[str, Any]:
    assert response.status_code == status, response.text
    assert response.headers["content-type"] == "application/problem+json"
    body: dict[str, Any] = response.json()
    assert set(body) >= PROBLEM_KEYS, body
    assert body["type"] == "about:blank" and body["status"] == status
    assert isinstance(body["title"], str) and isinstance(body["detail"], str)
    return body


def test_every_kind_of_error_is_a_problem_document(client: TestClient, seeder: Seeder) -> None:
    run_id = seeder.run()
    assert _problem(client.get("/runs/999"), 404)["instance"] == "/runs/999"
    assert _problem(client.get("/nowhere"), 404)["detail"].startswith("nothing at /nowhere")
    invalid = _problem(client.get("/runs", params={"limit": 0}), 422)
    assert invalid["errors"][0]["loc"] == ["query", "limit"]
    assert invalid["detail"].startswith("query limit: ")
    client.post(f"/runs/{run_id}/cancel")
    assert _problem(client.post(f"/runs/{run_id}/pause"), 409)["run_status"] == "cancelled"
    huge = b'{"name": "' + b"x" * (1 << 20) + b'"}'
    too_big = client.post("/runs", content=huge, headers={"content-type": "application/json"})
    assert "the limit is" in _problem(too_big, 413)["detail"]
    broken = client.post("/runs", content=b"{", headers={"content-type": "application/json"})
    assert _problem(broken, 422)["errors"][0]["type"] == "json_invalid"


def test_a_token_refusal_is_a_problem_too(make_client: Callable[..., TestClient]) -> None:
    client = make_client(GAITLAB_API_TOKEN="t0ken")
    body = _problem(client.post("/runs", json={"preset": "demo"}), 401)
    assert "Authorization: Bearer" in body["detail"]


@pytest.mark.parametrize(
    ("path", "body", "loc"),
    [
        ("/runs", {"preset": "demo", "name": "a\x00b"}, ["body", "name"]),
        (
            "/runs",
            {"preset": "demo", "overrides": {"name": "a\x00b"}},
            ["body", "overrides", "name"],
        ),
        (
            "/runs",
            {"preset": "demo", "overrides": {"task.x": ["ok", {"k": "\x00"}]}},
            ["body", "overrides", "task.x"],
        ),
        ("/runs", '{"preset": "demo", "name": "lone \\ud800 surrogate"}', ["body", "name"]),
        ("/evaluate", {"programs": ["(sin\x00 x)"], "sync": "+:0,+:0,+:0,+:0"}, None),
        (
            "/evaluate",
            {"programs": ["x"], "sync": "+:0,+:0,+:0,+:0", "function_set": "\x00"},
            ["body", "function_set"],
        ),
    ],
)
def test_text_the_database_cannot_store_is_422_naming_the_field(
    make_client: Callable[..., TestClient],
    backend_url: str,
    path: str,
    body: dict[str, Any] | str,
    loc: list[Any] | None,
) -> None:
    client = make_client(DATABASE_URL=backend_url)
    if isinstance(body, str):  # JSON text httpx could not encode: a lone surrogate
        headers = {"content-type": "application/json"}
        response = client.post(path, content=body.encode(), headers=headers)
    else:
        response = client.post(path, json=body)
    problem = _problem(response, 422)
    (item,) = problem["errors"]
    assert item["type"] == "text_not_storable"
    assert "NUL characters or lone surrogates" in item["msg"]
    assert item["loc"] == loc if loc is not None else item["loc"][0] == "body"
    assert client.get("/runs").json()["total"] == 0


def test_a_nul_in_a_whole_config_or_a_reason_is_refused(
    make_client: Callable[..., TestClient], backend_url: str
) -> None:
    from tests.api.seed import tiny_config

    client = make_client(DATABASE_URL=backend_url)
    config = tiny_config().model_dump(mode="json")
    config["name"] = "nul\x00name"
    problem = _problem(client.post("/runs", json={"config": config}), 422)
    assert problem["errors"][0]["loc"] == ["body", "config"]
    assert "(at name)" in problem["errors"][0]["msg"]
    run_id = client.post("/runs", json={"preset": "demo", "name": "fine"}).json()["id"]
    refused = client.post(f"/runs/{run_id}/cancel", json={"reason": "stop\x00"})
    assert _problem(refused, 422)["errors"][0]["loc"] == ["body", "reason"]
    assert client.get(f"/runs/{run_id}").json()["status"] == "queued"
    stored = client.post(f"/runs/{run_id}/cancel", json={"reason": "st\u00f6p \u2603"})
    assert stored.status_code == 200 and stored.json()["reason"] == "st\u00f6p \u2603"


def test_strict_input(client: TestClient) -> None:
    for seed in (False, True, "7", 7.5):
        response = client.post("/runs", json={"preset": "demo", "seed": seed})
        assert _problem(response, 422)["errors"][0]["loc"] == ["body", "seed"], seed
    assert client.post("/runs", json={"preset": "demo", "seed": 7.0}).json()["seed"] == 7
    client.delete("/runs/1")
    from tests.api.seed import tiny_config

    config = tiny_config().model_dump(mode="json")
    config["dispatch"]["batch_size"] = True
    config["evolution"]["generations"] = "3"
    config["evolution"]["programs"]["population"] = 6.0  # an integer, as JSON Schema says
    problem = _problem(client.post("/runs", json={"config": config}), 422)
    assert sorted(e["loc"] for e in problem["errors"]) == [
        ["body", "config", "dispatch", "batch_size"],
        ["body", "config", "evolution", "generations"],
    ]
    latin = '{"preset": "demo", "name": "caf\xe9"}'.encode("latin-1")
    response = client.post("/runs", content=latin, headers={"content-type": "application/json"})
    problem = _problem(response, 422)
    assert problem["errors"] == [
        {"loc": ["body"], "msg": "the body is not UTF-8 text", "type": "json_invalid"}
    ]
    assert client.get("/runs").json()["total"] == 0


def test_options_and_405_list_every_method_of_the_path(client: TestClient) -> None:
    options = client.options("/runs")
    assert options.status_code == 204
    assert {"GET", "POST"} <= {m.strip() for m in options.headers["allow"].split(",")}
    wrong = client.put("/runs")
    assert _problem(wrong, 405)["detail"].startswith("PUT is not allowed on /runs")
    assert wrong.headers["allow"] == "DELETE, GET, OPTIONS, POST"  # DELETE: many runs at once
    video = client.options("/runs/1/champion/video")
    assert video.headers["allow"] == "GET, OPTIONS, POST"


def test_operation_ids_are_the_route_names(client: TestClient) -> None:
    document = client.get("/openapi.json").json()
    ids = {
        (method, path): operation["operationId"]
        for path, operations in document["paths"].items()
        for method, operation in operations.items()
    }
    assert len(set(ids.values())) == len(ids)
    assert ids[("post", "/runs")] == "create_run"
    assert ids[("get", "/runs")] == "list_runs"
    assert ids[("get", "/runs/{run_id}")] == "get_run"
    assert ids[("post", "/runs/{run_id}/pause")] == "pause_run"
    assert ids[("get", "/runs/{run_id}/champion/video")] == "get_champion_video"
    assert ids[("post", "/runs/{run_id}/champion/video")] == "render_champion_video"
    assert ids[("get", "/runs/{run_id}/champion/export")] == "export_champion"
    assert all(
        "_runs_" not in name and not name.endswith(("_get", "_post")) for name in ids.values()
    )


def test_binary_and_problem_responses_are_declared_as_sent(client: TestClient) -> None:
    document = client.get("/openapi.json").json()
    video = document["paths"]["/runs/{run_id}/champion/video"]["get"]["responses"]
    binary = {"schema": {"type": "string", "format": "binary"}}
    # Its own type, then octet-stream (api.binary: what generic clients read as bytes).
    assert video["200"]["content"] == {"video/mp4": binary, "application/octet-stream": binary}
    export = document["paths"]["/runs/{run_id}/champion/export"]["get"]["responses"]["200"]
    assert set(export["content"]) == {
        "text/x-lisp",
        "text/x-python",
        "text/x-c",
        "application/json",
    }
    for path, operations in document["paths"].items():
        for method, operation in operations.items():
            for code, response in operation["responses"].items():
                if code.startswith(("4", "5")) and (method, path, code) != (
                    "get",
                    "/healthz",
                    "503",
                ):
                    assert list(response["content"]) == ["application/problem+json"], (path, code)
    schemas = document["components"]["schemas"]
    assert "HTTPValidationError" not in schemas
    assert schemas["ValidationProblem"]["properties"]["errors"]["type"] == "array"
    relink = schemas["CoevolutionConfig"]["properties"]["relink_candidates"]
    assert relink["oneOf"][1] == {"type": "string", "enum": ["all"]}
    sync = schemas["EvaluateRequest"]["properties"]["sync"]
    assert any("pattern" in member for member in sync.get("oneOf", sync.get("anyOf", [])))


def test_the_export_of_a_seeded_champion_is_served_with_its_media_type(
    client: TestClient, seeder: Seeder
) -> None:
    run_id = seeder.finished_run()
    response = client.get(f"/runs/{run_id}/champion/export", params={"format": "lisp"})
    assert response.headers["content-type"].startswith("text/x-lisp")
    assert CHAMPION["programs"][0] in response.text


def test_the_docs_pages_load_their_assets_from_this_server(client: TestClient) -> None:
    html = client.get("/docs").text
    assert 'src="/docs-assets/swagger-ui-bundle.js"' in html
    assert "http://" not in html and "https://" not in html
    script = client.get("/docs-assets/swagger-ui-bundle.js")
    assert script.status_code == 200 and len(script.content) > 100_000
    assert client.get("/docs-assets/swagger-ui.css").status_code == 200
