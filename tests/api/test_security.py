"""Bearer token on mutating endpoints, the body limit, CORS closed by default."""

from __future__ import annotations

from collections.abc import Callable, Iterator

from fastapi.testclient import TestClient

from tests.api.conftest import TOKEN
from tests.api.seed import Seeder

MUTATING = [
    ("POST", "/runs"),
    ("POST", "/runs/1/pause"),
    ("POST", "/runs/1/resume"),
    ("POST", "/runs/1/cancel"),
    ("DELETE", "/runs/1"),
    ("POST", "/runs/1/champion/video"),
    ("POST", "/evaluate"),
]


def test_mutating_endpoints_need_the_token(
    make_client: Callable[..., TestClient], seeder: Seeder
) -> None:
    client = make_client(GAITLAB_API_TOKEN=TOKEN)
    seeder.run()
    for method, path in MUTATING:
        missing = client.request(method, path, json={})
        assert missing.status_code == 401, (method, path)
        assert "Authorization: Bearer" in missing.json()["detail"]
        assert missing.headers["www-authenticate"] == "Bearer"
        wrong = client.request(method, path, json={}, headers={"Authorization": "Bearer nope"})
        assert wrong.status_code == 401
        assert "does not match" in wrong.json()["detail"]
        basic = client.request(method, path, json={}, headers={"Authorization": "Basic eDp5"})
        assert basic.status_code == 401
    good = {"Authorization": f"Bearer {TOKEN}"}
    created = client.post("/runs", json={"preset": "demo"}, headers=good)
    assert created.status_code == 201
    assert client.post("/runs/1/pause", headers=good).status_code == 200
    assert client.delete("/runs/1", headers=good).status_code == 204


def test_reads_stay_open_with_a_token(
    make_client: Callable[..., TestClient], seeder: Seeder
) -> None:
    client = make_client(GAITLAB_API_TOKEN=TOKEN)
    run_id = seeder.finished_run()
    for path in (
        "/runs",
        f"/runs/{run_id}",
        f"/runs/{run_id}/generations",
        f"/runs/{run_id}/evaluations",
        f"/runs/{run_id}/champion",
        f"/runs/{run_id}/champion/export",
        f"/runs/{run_id}/champion/trajectory",
        "/presets",
        "/docs",
        "/presets/demo",
        "/fleet",
        "/healthz",
        "/metrics",
        "/openapi.json",
    ):
        assert client.get(path).status_code == 200, path


def test_without_a_token_configured_nothing_is_asked(client: TestClient) -> None:
    assert client.post("/runs", json={"preset": "demo"}).status_code == 201


def test_a_body_over_the_limit_is_413_by_content_length(client: TestClient) -> None:
    body = b'{"preset": "demo", "name": "' + b"x" * (1 << 20) + b'"}'
    response = client.post("/runs", content=body, headers={"content-type": "application/json"})
    assert response.status_code == 413
    assert "the limit is 1048576 bytes" in response.json()["detail"]
    assert client.get("/runs").json()["total"] == 0


def test_a_streamed_body_over_the_limit_is_413(client: TestClient) -> None:
    def chunks() -> Iterator[bytes]:  # no Content-Length: sent chunked
        yield b'{"preset": "demo", "name": "'
        for _ in range(20):
            yield b"x" * 65536
        yield b'"}'

    response = client.post("/runs", content=chunks(), headers={"content-type": "application/json"})
    assert response.status_code == 413
    assert client.get("/runs").json()["total"] == 0


def test_a_streamed_body_within_the_limit_reaches_the_route(client: TestClient) -> None:
    def chunks() -> Iterator[bytes]:
        yield b'{"preset": '
        yield b'"demo", "name": "streamed"}'

    response = client.post("/runs", content=chunks(), headers={"content-type": "application/json"})
    assert response.status_code == 201
    assert response.json()["name"] == "streamed"


def test_the_limit_is_configurable(make_client: Callable[..., TestClient]) -> None:
    client = make_client(GAITLAB_API_MAX_BODY=2048)
    response = client.post("/runs", json={"preset": "demo", "name": "y" * 150})
    assert response.status_code == 201
    response = client.post("/runs", json={"preset": "demo", "overrides": {"name": "y" * 3000}})
    assert response.status_code == 413


def test_cors_is_closed_by_default(client: TestClient) -> None:
    preflight = client.options(
        "/runs",
        headers={"Origin": "https://evil.example", "Access-Control-Request-Method": "POST"},
    )
    assert "access-control-allow-origin" not in preflight.headers
    response = client.get("/runs", headers={"Origin": "https://evil.example"})
    assert "access-control-allow-origin" not in response.headers


def test_cors_allows_only_the_configured_origins(make_client: Callable[..., TestClient]) -> None:
    client = make_client(GAITLAB_CORS_ORIGINS="https://dash.example, https://other.example")
    ok = client.get("/runs", headers={"Origin": "https://dash.example"})
    assert ok.headers["access-control-allow-origin"] == "https://dash.example"
    other = client.get("/runs", headers={"Origin": "https://evil.example"})
    assert "access-control-allow-origin" not in other.headers
