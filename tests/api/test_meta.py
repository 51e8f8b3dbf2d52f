"""Presets, health, fleet and metrics, with and without a real Redis."""

from __future__ import annotations

import uuid
from collections.abc import Callable
from pathlib import Path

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
    make_client: Callable[..., TestClient], postgres_admin_url: str
) -> None:
    response = make_client(DATABASE_URL=postgres_admin_url).get("/healthz")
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


def test_open_evaluations_are_those_in_flight_on_the_queue(
    make_client: Callable[..., TestClient], redis_url: str, queue_name: str, seeder: Seeder
) -> None:
    from dispatch.backends import RQDispatcher

    seeder.finished_run(generations=1)  # rows are finished evaluations: none of them waits
    batches = RQDispatcher(redis_url, queue=queue_name)
    tag = uuid.uuid4().hex[:8]
    items = [{"id": f"g0000.f.{i:04d}"} for i in range(3)]
    try:
        client = make_client(REDIS_URL=redis_url, GAITLAB_QUEUE=queue_name)
        assert _samples(client.get("/metrics").text)["gaitlab_open_evaluations"] == 0
        batches.submit_many(
            [
                (f"gaitlab-test-{tag}-a", {"setup": {}, "items": items}),
                (f"gaitlab-test-{tag}-b", {"setup": {}, "items": items[:2]}),
            ]
        )
        samples = _samples(client.get("/metrics").text)
        assert samples["gaitlab_open_evaluations"] == 5  # what the queued batches hold
        assert samples['gaitlab_evaluations_by_status{status="done"}'] == 3
        batches.forget_all()  # withdrawn (a paused run): nothing of it waits any more
        assert _samples(client.get("/metrics").text)["gaitlab_open_evaluations"] == 0
        away = _samples(make_client(REDIS_URL=DEAD_REDIS).get("/metrics").text)
        assert "gaitlab_open_evaluations" not in away  # unknown while Redis is away
    finally:
        batches.close()


def test_a_worker_is_suspect_when_its_job_is_a_straggler_or_it_stops_beating() -> None:
    from datetime import UTC, datetime, timedelta
    from types import SimpleNamespace

    from api.fleet import SILENT_SECONDS, suspicion
    from dispatch.queue import STRAGGLER_META

    now = datetime(2026, 1, 1, 12, 0, tzinfo=UTC)
    recent, silent = now - timedelta(seconds=4), now - timedelta(seconds=SILENT_SECONDS + 10)
    started = now - timedelta(seconds=45)
    running = SimpleNamespace(started_at=started, meta={})
    flagged = SimpleNamespace(started_at=started, meta={STRAGGLER_META: {"limit_seconds": 12.0}})
    assert suspicion(state="busy", last_heartbeat=recent, job=running, now=now) == {
        "suspect": False,
        "suspect_reason": None,
        "job_seconds": 45.0,
    }
    straggler = suspicion(state="busy", last_heartbeat=recent, job=flagged, now=now)
    assert straggler["suspect"] and straggler["job_seconds"] == 45.0
    assert straggler["suspect_reason"] == (
        "its job has run 45 s, past the 12 s its run expects; a backup was sent"
    )
    quiet = suspicion(state="busy", last_heartbeat=silent, job=running, now=now)
    assert quiet["suspect"] and quiet["suspect_reason"] == "busy, but no heartbeat for 40 s"
    # An idle worker beats rarely (while it waits for a job): silence is no sign there.
    assert not suspicion(state="idle", last_heartbeat=silent, job=None, now=now)["suspect"]


@pytest.mark.slow  # a real `gaitlab worker` process
@pytest.mark.redis
def test_fleet_shows_a_straggling_worker_suspect_until_its_job_is_withdrawn(
    make_client: Callable[..., TestClient],
    redis_url: str,
    queue_name: str,
    gaitlab_env: dict[str, str],
    tmp_path: Path,
) -> None:
    from redis import Redis

    from dispatch.backends import RQDispatcher
    from tests.scheduler.fleet import env_for, wait_for, worker_fleet

    env = env_for(gaitlab_env, REDIS_URL=redis_url, GAITLAB_QUEUE=queue_name)
    batches = RQDispatcher(redis_url, queue=queue_name, job_function="tests.dispatch.jobs.sleep")
    job = f"gaitlab-test-straggler-{uuid.uuid4().hex[:8]}"
    connection = Redis.from_url(redis_url)
    try:
        with worker_fleet(env, tmp_path, 1):
            client = make_client(REDIS_URL=redis_url, GAITLAB_QUEUE=queue_name)
            batches.submit(job, {"seconds": 300, "items": []})
            wait_for(lambda: batches.collect(0.05) == [] and batches.running(), 60, "the start")
            [worker] = client.get("/fleet").json()["workers"]
            assert worker["current_job"] == job and worker["suspect"] is False
            assert worker["job_seconds"] is not None and worker["job_seconds"] >= 0

            batches.mark_straggler(job, limit_seconds=12.0)
            [worker] = client.get("/fleet").json()["workers"]
            assert worker["suspect"] is True and worker["current_job"] == job
            assert "past the 12 s its run expects" in worker["suspect_reason"]

            # Withdrawn: its horse is stopped, the worker is free and no longer suspect, and
            # the stopped job leaves no trace in Redis (nor among the failed jobs).
            batches.cancel([job])
            idle = wait_for(
                lambda: next(
                    (w for w in client.get("/fleet").json()["workers"] if w["state"] == "idle"),
                    None,
                ),
                60,
                "the worker to let go of the job",
            )
            assert idle["suspect"] is False and idle["current_job"] is None
            wait_for(
                lambda: batches.collect(0.05) == [] and not connection.exists(f"rq:job:{job}"),
                60,
                "the stopped job to be deleted",
            )
            assert client.get("/fleet").json()["failed_count"] == 0
            assert batches.pending() == 0 and batches.running() == {}
    finally:
        batches.close()
        connection.close()
