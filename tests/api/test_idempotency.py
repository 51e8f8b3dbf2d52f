"""POST /runs with an Idempotency-Key: one run per key, whatever the retries and races."""

from __future__ import annotations

import threading
import uuid
from collections.abc import Callable

from fastapi.testclient import TestClient

from api.app import create_app
from api.settings import ApiSettings
from db import queries
from db.engine import make_engine, make_sessionmaker, write_session
from gaitlab.app.client import GaitlabClient

BODY = {"preset": "demo", "name": "once", "seed": 3}


def _key() -> dict[str, str]:
    return {"Idempotency-Key": str(uuid.uuid4())}


def test_the_same_key_and_body_return_the_first_run(
    make_client: Callable[..., TestClient], backend_url: str
) -> None:
    client = make_client(DATABASE_URL=backend_url)
    key = _key()
    first = client.post("/runs", json=BODY, headers=key)
    assert first.status_code == 201, first.text
    assert "idempotent-replayed" not in first.headers
    again = client.post("/runs", json=BODY, headers=key)
    assert again.status_code == 200, again.text
    assert again.json()["id"] == first.json()["id"]
    assert again.headers["location"] == f"/runs/{first.json()['id']}"
    assert again.headers["idempotent-replayed"] == "true"
    # The same request in another spelling: keys reordered, defaults written out.
    spelled = {"seed": 3, "overrides": {}, "name": "once", "preset": "demo"}
    assert client.post("/runs", json=spelled, headers=key).json()["id"] == first.json()["id"]
    assert client.get("/runs").json()["total"] == 1
    other = client.post("/runs", json=BODY, headers=_key())
    assert other.status_code == 201 and other.json()["id"] != first.json()["id"]
    assert client.post("/runs", json=BODY).status_code == 201  # no key: a new run each time
    assert client.get("/runs").json()["total"] == 3


def test_the_same_key_with_another_body_is_422_naming_the_header(client: TestClient) -> None:
    key = _key()
    first = client.post("/runs", json=BODY, headers=key).json()
    response = client.post("/runs", json={**BODY, "seed": 4}, headers=key)
    assert response.status_code == 422
    assert response.headers["content-type"] == "application/problem+json"
    (item,) = response.json()["errors"]
    assert item["loc"] == ["header", "Idempotency-Key"]
    assert item["type"] == "idempotency_key_reused"
    assert f"run {first['id']}" in item["msg"]
    assert response.json()["detail"].startswith("header Idempotency-Key: the key ")
    assert client.get("/runs").json()["total"] == 1


def test_a_quoted_key_is_the_same_key(client: TestClient) -> None:
    # The IETF draft sends the key as a structured-field string: "...".
    first = client.post("/runs", json=BODY, headers={"Idempotency-Key": '"abc-1"'})
    again = client.post("/runs", json=BODY, headers={"Idempotency-Key": "abc-1"})
    assert (first.status_code, again.status_code) == (201, 200)
    assert first.json()["id"] == again.json()["id"]


def test_the_key_has_documented_bounds(client: TestClient) -> None:
    for bad in ("k" * 201, "with space", "caf\u00e9".encode()):
        response = client.post("/runs", json=BODY, headers={"Idempotency-Key": bad})
        assert response.status_code == 422, bad
        assert response.json()["errors"][0]["loc"] == ["header", "Idempotency-Key"]
    assert client.post("/runs", json=BODY, headers={"Idempotency-Key": "k" * 200}).is_success
    schema = client.get("/openapi.json").json()["paths"]["/runs"]["post"]
    (header,) = [p for p in schema["parameters"] if p["name"] == "Idempotency-Key"]
    assert header["in"] == "header" and not header.get("required")
    bounds = header["schema"]["anyOf"][0]
    assert (bounds["minLength"], bounds["maxLength"]) == (1, 200)
    assert "IETF" in header["description"]
    assert "200" in schema["responses"] and "201" in schema["responses"]


def test_two_racing_transactions_with_one_key_make_one_run(backend_url: str) -> None:
    """The second insert waits for the first one's commit and finds its run."""
    engine = make_engine(backend_url)
    sessions = make_sessionmaker(engine)
    fields = {"name": "race", "config": {"seed": 1}, "generations_total": 2}
    key = {"idempotency_key": "race-key", "idempotency_digest": "d" * 64}
    outcome: dict[str, object] = {}
    try:
        with write_session(sessions) as first:
            run, created = queries.create_run_once(session=first, **key, **fields)
            assert created
            mine = run.id

            def second() -> None:
                with write_session(sessions) as session:
                    found, made = queries.create_run_once(session=session, **key, **fields)
                    outcome["result"] = (found.id, made)

            racer = threading.Thread(target=second)
            racer.start()
            racer.join(0.5)
            assert racer.is_alive()  # waiting on the lock (SQLite) or the index (PostgreSQL)
        racer.join(30)
        assert outcome["result"] == (mine, False)
        with write_session(sessions) as session:
            assert queries.count_runs(session=session) == 1
    finally:
        engine.dispose()


def test_concurrent_requests_with_one_key_create_one_run(
    backend_url: str, tmp_path: object
) -> None:
    app = create_app(
        ApiSettings(
            DATABASE_URL=backend_url,
            GAITLAB_HOME=str(tmp_path),
            REDIS_URL=None,
            GAITLAB_API_TOKEN=None,
            GAITLAB_CORS_ORIGINS=None,
        )
    )
    key = _key()
    barrier = threading.Barrier(4)
    answers: list[tuple[int, int]] = []

    def submit() -> None:
        with TestClient(app) as client:
            barrier.wait()
            response = client.post("/runs", json=BODY, headers=key)
            answers.append((response.status_code, response.json()["id"]))

    threads = [threading.Thread(target=submit) for _ in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(60)
    assert sorted(code for code, _ in answers) == [200, 200, 200, 201]
    assert len({run_id for _, run_id in answers}) == 1
    with TestClient(app) as client:
        assert client.get("/runs").json()["total"] == 1


def test_the_client_sends_a_fresh_key_per_submission(client: TestClient) -> None:
    local = GaitlabClient(app=client.app)
    first = local.submit("demo", seed=1)
    second = local.submit("demo", seed=1)
    assert first["id"] != second["id"]
    replay = local.submit("demo", seed=1, idempotency_key="mine")
    assert local.submit("demo", seed=1, idempotency_key="mine")["id"] == replay["id"]
