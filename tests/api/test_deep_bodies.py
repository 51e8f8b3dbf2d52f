"""JSON however deep, up to and past the parser's own limit: a 4xx, never a 5xx, nothing stored."""

from __future__ import annotations

import itertools
import json
from collections.abc import Callable

import pytest
from fastapi.testclient import TestClient

from api.limits import MAX_JSON_DEPTH, json_depth


def _parser_limit() -> int:
    """The shallowest nesting json.loads (the body parser) refuses, found by bisection."""
    low, high = 1, 1 << 20
    while low < high:
        middle = (low + high) // 2
        try:
            json.loads("[" * middle + "]" * middle)
        except RecursionError:
            high = middle
        else:
            low = middle + 1
    return low


LIMIT = _parser_limit()
DEPTHS = sorted({1, 2, MAX_JSON_DEPTH, MAX_JSON_DEPTH + 1, 100, 500, 800, LIMIT - 1, LIMIT})


def _objects(depth: int) -> str:
    return '{"a":' * depth + "1" + "}" * depth


def _arrays(depth: int) -> str:
    return "[" * depth + "1" + "]" * depth


# Where the nesting sits: the whole body, or under a field a route reads (a run's config,
# a preset's overrides, an evaluation's programs), as objects or as arrays.
SHAPES: dict[str, Callable[[int], str]] = {
    "body": _objects,
    "body-arrays": _arrays,
    "config": lambda d: '{"config":' + _objects(d - 1) + "}",
    "config-arrays": lambda d: '{"config":' + _arrays(d - 1) + "}",
    "overrides": lambda d: '{"preset":"demo","overrides":' + _objects(d - 1) + "}",
    "programs": lambda d: '{"programs":' + _arrays(d - 1) + "}",
}


@pytest.fixture
def deep_client(backend_url: str, make_client: Callable[..., TestClient]) -> TestClient:
    """A client of the app on SQLite, then on PostgreSQL."""
    return make_client(DATABASE_URL=backend_url)


def _json_operations(client: TestClient) -> list[tuple[str, str]]:
    """Every operation of the OpenAPI document that takes a JSON body, ids filled in as 1."""
    out = []
    for path, item in client.get("/openapi.json").json()["paths"].items():
        for method, operation in item.items():
            content = (operation.get("requestBody") or {}).get("content") or {}
            if "application/json" in content:
                concrete = path.replace("{run_id}", "1").replace("{name}", "demo")
                out.append((method.upper(), concrete))
    return out


def test_the_depth_is_measured_without_parsing() -> None:
    assert json_depth(b"7") == 0
    assert json_depth(b'{"a": [1, {"b": 2}]}') == 3
    assert json_depth(_objects(40).encode()) == 40
    assert json_depth(b'{"s": "' + b"[" * 100 + b'"}') == 1  # brackets in a string
    assert json_depth(b'{"s": "\\"' + b"{" * 40 + b'", "t": [[1]]}') == 3


def test_any_depth_gets_a_4xx_and_stores_nothing(deep_client: TestClient) -> None:
    operations = _json_operations(deep_client)
    assert ("POST", "/runs") in operations and ("POST", "/evaluate") in operations
    for shape, depth in itertools.product(SHAPES.values(), DEPTHS):
        body = shape(depth)
        for method, path in operations:
            response = deep_client.request(
                method, path, content=body, headers={"content-type": "application/json"}
            )
            assert response.status_code < 500, (method, path, depth, response.text[:300])
            if depth > MAX_JSON_DEPTH:
                assert response.status_code == 422, (method, path, depth)
                assert response.json()["errors"][0]["type"] == "json_too_deep"
                assert response.headers.get("connection") != "close"
    assert deep_client.get("/runs").json()["total"] == 0
    assert deep_client.post("/runs", json={"preset": "demo"}).status_code == 201
