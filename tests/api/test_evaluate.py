"""POST /evaluate: a real episode in the API's local process pool; parse errors located."""

from __future__ import annotations

from collections.abc import Callable

from fastapi.testclient import TestClient

from tests.api.seed import CHAMPION

PAIR = {
    "programs": CHAMPION["programs"],
    "sync": "+:0,+:1/2,-:1/4,-:3/4",
    "task": "crab-walk",
    "sim": {"duration": 0.3},
}


def test_evaluate_runs_the_episode_then_serves_it_from_the_cache(client: TestClient) -> None:
    response = client.post("/evaluate", json=PAIR)
    assert response.status_code == 200, response.text
    result = response.json()
    assert result["status"] == "ok" and result["cached"] is False
    assert result["backend"] == "local"
    assert result["steps"] == 30 and result["task"] == "walk" and result["robot"] == "crab"
    assert result["trajectory"] and len(result["trajectory"][0]) == 4
    assert result["sync"][2] == {"leg": "BL", "reversed": True, "phase": 0.25}
    assert set(result["terms"])
    as_list = {**PAIR, "sync": result["sync"]}
    again = client.post("/evaluate", json=as_list)
    assert again.status_code == 200
    assert again.json()["cached"] is True
    assert again.json()["fitness"] == result["fitness"]
    assert again.json()["trajectory"] == result["trajectory"]


def test_programs_come_back_in_canonical_form(client: TestClient) -> None:
    body = {**PAIR, "programs": ["( sin   x ) ; a comment", "x", "0.5"]}
    result = client.post("/evaluate", json=body).json()
    assert result["programs"] == ["(sin x)", "x", "0.5"]


def test_malformed_lisp_is_422_naming_the_program_its_line_and_column(client: TestClient) -> None:
    body = {**PAIR, "programs": ["(sin x)", "(+ x\n   (tan x))", "x"]}
    response = client.post("/evaluate", json=body)
    assert response.status_code == 422
    assert response.headers["content-type"] == "application/problem+json"
    error = response.json()
    assert error["errors"] == [
        {
            "loc": ["body", "programs", 1],
            "msg": "line 2, column 5: unknown function 'tan'",
            "type": "syntax_error",
            "line": 2,
            "column": 5,
        }
    ]
    assert error["detail"] == "body programs.1: line 2, column 5: unknown function 'tan'"
    unclosed = client.post("/evaluate", json={**PAIR, "programs": ["(sin x"]}).json()
    assert unclosed["errors"][0]["loc"] == ["body", "programs", 0]
    assert "unclosed" in unclosed["detail"]


def test_text_is_never_run_as_code(client: TestClient) -> None:
    body = {**PAIR, "programs": ["(__import__ 'os')"]}
    response = client.post("/evaluate", json=body)
    assert response.status_code == 422
    assert "unknown function '__import__'" in response.json()["detail"]


def test_malformed_sync_is_422_by_the_schema_pattern_or_with_its_column(
    client: TestClient,
) -> None:
    response = client.post("/evaluate", json={**PAIR, "sync": "+:0,+:1/2,*:1/4,-:3/4"})
    assert response.status_code == 422
    assert response.json()["errors"][0]["loc"] == ["body", "sync"]
    assert "should match pattern" in response.json()["detail"]
    # The pattern cannot say "phase below 1": the parser does, at its column.
    response = client.post("/evaluate", json={**PAIR, "sync": "+:0,+:1/2,-:5/4,-:3/4"})
    assert response.status_code == 422
    (item,) = response.json()["errors"]
    assert (item["loc"], item["column"]) == (["body", "sync"], 13)
    assert "phase must be in [0, 1)" in item["msg"]
    legs = [{"leg": "FL", "reversed": False, "phase": 0.0}] * 4
    response = client.post("/evaluate", json={**PAIR, "sync": legs})
    assert response.status_code == 422
    assert "each leg" in response.json()["detail"]


def test_evaluate_bounds_its_input(client: TestClient) -> None:
    cases = {
        "programs": {**PAIR, "programs": ["x"] * 4},
        "programs.0": {**PAIR, "programs": ["x" * 20_001]},
        "sim.duration": {**PAIR, "sim": {"duration": 600}},
        "sim.gravity": {**PAIR, "sim": {"gravity": 0}},
        "task": {**PAIR, "task": "fly"},
        "function_set": {**PAIR, "function_set": "gaitlab-99"},
        "period": {**PAIR, "period": 0},
        "extra": {**PAIR, "extra": 1},
    }
    for field, body in cases.items():
        response = client.post("/evaluate", json=body)
        assert response.status_code == 422, (field, response.text)
        assert f"body {field}" in response.json()["detail"], (field, response.json())


def test_evaluate_times_out_with_504(make_client: Callable[..., TestClient]) -> None:
    client = make_client(GAITLAB_EVALUATE_TIMEOUT=0.001)
    response = client.post("/evaluate", json={**PAIR, "sim": {"duration": 5}})
    assert response.status_code == 504
    assert "did not finish within" in response.json()["detail"]


def test_evaluate_is_503_when_the_queue_does_not_answer(
    make_client: Callable[..., TestClient],
) -> None:
    client = make_client(REDIS_URL="redis://127.0.0.1:9/0")  # nothing listens there
    response = client.post("/evaluate", json=PAIR)
    assert response.status_code == 503
    assert response.json()["detail"].startswith("redis unreachable: ")
