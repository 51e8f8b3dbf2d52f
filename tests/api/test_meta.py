"""Presets, health, fleet and metrics, with and without a real Redis."""

from __future__ import annotations

import os
from collections.abc import Callable

import pytest
from fastapi.testclient import TestClient

from core.presets import PRESETS, preset_config
from tests.api.seed import Seeder

# A loopback port nothing listens on: a real refused connection, not a mock.
DEAD_REDIS = "redis://127.0.0.1:9/0"


def test_presets_list_and_detail(client: TestClient) -> None:
    listed = client.get("/presets").json()
    assert [p["name"] for p in listed] == list(PRESETS)
    demo = next(p for p in listed if p["name"] == "demo")
    assert (demo["generations"], demo["programs_population"], demo["sync_population"]) == (
        8,
        24,
        8,
    )
    one_leg = next(p for p in listed if p["name"] == "one-leg")
    assert one_leg["sync_enabled"] is False
    detail = client.get("/presets/crab-walk").json()
    assert detail["config"] == preset_config("crab-walk")
    missing = client.get("/presets/moonwalk")
    assert missing.status_code == 404
    assert "known presets: one-leg" in missing.json()["detail"]


def test_healthz_ok_without_redis(client: TestClient) -> None:
    response = client.get("/healthz")
    assert response.status_code == 200
    body = response.json()
    assert body["status"] == "ok" and body["database"]["ok"] is True
    assert body["redis"] == {
        "ok": True,
        "configured": False,
        "detail": "REDIS_URL not set (local backend)",
    }


def test_healthz_503_names_what_failed(make_client: Callable[..., TestClient]) -> None:
    response = make_client(REDIS_URL=DEAD_REDIS).get("/healthz")
    assert response.status_code == 503
    body = response.json()
    assert body["status"] == "failing"
    assert body["database"]["ok"] is True and body["redis"]["ok"] is False
    assert "ConnectionError" in body["redis"]["detail"]


def test_healthz_503_when_the_database_does_not_answer(
    make_client: Callable[..., TestClient],
) -> None:
    url = "postgresql://gaitlab:s3cret@127.0.0.1:1/gaitlab"  # nothing listens on port 1
    response = make_client(DATABASE_URL=url).get("/healthz")
    assert response.status_code == 503
    body = response.json()
    assert body["status"] == "failing" and body["redis"]["ok"] is True
    assert body["database"]["ok"] is False and body["database"]["configured"] is True
    assert body["database"]["detail"].startswith("OperationalError: ")
    assert "s3cret" not in response.text


@pytest.mark.postgres
def test_healthz_names_the_dialect_of_a_real_postgresql(
    make_client: Callable[..., TestClient],
) -> None:
    url = os.environ.get(
        "GAITLAB_TEST_POSTGRES_URL", "postgresql+psycopg://postgres@127.0.0.1:5432/postgres"
    )
    response = make_client(DATABASE_URL=url).get("/healthz")
    assert response.status_code == 200, response.text
    assert response.json()["database"] == {"ok": True, "configured": True, "detail": "postgresql"}


def test_healthz_with_a_real_redis(
    make_client: Callable[..., TestClient], redis_url: str, queue_name: str
) -> None:
    response = make_client(REDIS_URL=redis_url, GAITLAB_QUEUE=queue_name).get("/healthz")
    assert response.status_code == 200 and response.json()["redis"]["ok"] is True


def test_fleet_says_local_without_redis(client: TestClient) -> None:
    fleet = client.get("/fleet").json()
    assert fleet["backend"] == "local" and fleet["workers"] == []
    assert "REDIS_URL is not set" in fleet["message"]


def test_fleet_reads_rq_registries(
    make_client: Callable[..., TestClient], redis_url: str, queue_name: str
) -> None:
    from redis import Redis
    from rq import Queue
    from rq.serializers import JSONSerializer

    connection = Redis.from_url(redis_url)
    queue = Queue(queue_name, connection=connection, serializer=JSONSerializer)
    queue.enqueue_call("worker.jobs.evaluate_batch", args=({"setup": {}, "items": []},))
    try:
        fleet = make_client(REDIS_URL=redis_url, GAITLAB_QUEUE=queue_name).get("/fleet").json()
        assert fleet["backend"] == "rq" and fleet["queue"] == queue_name
        assert fleet["queue_depth"] == 1
        assert fleet["workers"] == [] and fleet["failed_count"] == 0
    finally:
        queue.empty()
        connection.close()


def test_fleet_503_when_redis_is_down(make_client: Callable[..., TestClient]) -> None:
    response = make_client(REDIS_URL=DEAD_REDIS).get("/fleet")
    assert response.status_code == 503
    assert "redis unreachable" in response.json()["detail"]


def _samples(text: str) -> dict[str, float]:
    out = {}
    for line in text.splitlines():
        if line and not line.startswith("#"):
            name, _, value = line.rpartition(" ")
            out[name] = float(value)
    return out


def test_metrics_in_prometheus_text(client: TestClient, seeder: Seeder) -> None:
    seeder.finished_run(generations=2)
    seeder.run()
    response = client.get("/metrics")
    assert response.status_code == 200
    assert response.headers["content-type"].startswith("text/plain; version=0.0.4")
    samples = _samples(response.text)
    assert samples["gaitlab_evaluations_total"] == 6
    assert samples["gaitlab_cache_hits_total"] == 4
    assert samples["gaitlab_evaluation_seconds_total"] == 1.5
    assert samples['gaitlab_runs{status="finished"}'] == 1
    assert samples['gaitlab_runs{status="queued"}'] == 1
    assert samples['gaitlab_runs{status="running"}'] == 0
    assert samples['gaitlab_queue_depth{backend="local",queue="gaitlab"}'] == 0
    assert "# TYPE gaitlab_evaluations_total counter" in response.text


def test_metrics_queue_depth_from_rq(
    make_client: Callable[..., TestClient], redis_url: str, queue_name: str
) -> None:
    from redis import Redis
    from rq import Queue
    from rq.serializers import JSONSerializer

    connection = Redis.from_url(redis_url)
    queue = Queue(queue_name, connection=connection, serializer=JSONSerializer)
    for _ in range(2):
        queue.enqueue_call("worker.jobs.evaluate_batch", args=({"setup": {}, "items": []},))
    try:
        client = make_client(REDIS_URL=redis_url, GAITLAB_QUEUE=queue_name)
        samples = _samples(client.get("/metrics").text)
        assert samples[f'gaitlab_queue_depth{{backend="rq",queue="{queue_name}"}}'] == 2
        assert samples["gaitlab_redis_up"] == 1
    finally:
        queue.empty()
        connection.close()


def test_root_points_at_the_docs(client: TestClient) -> None:
    assert client.get("/").json()["docs"] == "/docs"
    assert client.get("/docs").status_code == 200
