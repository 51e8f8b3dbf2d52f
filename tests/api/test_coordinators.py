"""GET /coordinators: the leases alive, the runs nobody takes, and `stalled` when no
`gaitlab scheduler` is alive to take them."""

from __future__ import annotations

from datetime import timedelta

from fastapi.testclient import TestClient

from db import queries
from db.engine import write_session
from db.models import Run, utcnow
from tests.api.seed import Seeder

SCHEDULER = "scheduler:host:123:abcdef"  # as gaitlab.wiring.owner_id("scheduler") names one


def _age(seeder: Seeder, run_id: int, seconds: float) -> None:
    """Make the run's last change `seconds` old, as if it had waited that long."""
    with write_session(seeder.sessions) as session:
        run = session.get(Run, run_id)
        assert run is not None
        run.updated_at = utcnow() - timedelta(seconds=seconds)


def test_nothing_waits_on_an_empty_database(client: TestClient) -> None:
    body = client.get("/coordinators").json()
    assert body["alive"] == [] and body["waiting"] == [] and body["stalled"] is False
    assert body["grace_seconds"] == 30.0


def test_a_run_queued_past_a_lease_period_with_no_coordinator_is_stalled(
    client: TestClient, seeder: Seeder
) -> None:
    fresh = seeder.run()
    assert client.get("/coordinators").json()["waiting"] == []  # a coordinator has a second
    old = seeder.run()
    _age(seeder, old, 120)
    body = client.get("/coordinators").json()
    assert [w["id"] for w in body["waiting"]] == [old] and fresh != old
    assert body["waiting"][0]["status"] == "queued"
    assert 119 <= body["waiting"][0]["seconds"] <= 200
    assert body["stalled"] is True
    assert f"run {old} has waited" in body["detail"] and "gaitlab scheduler" in body["detail"]


def test_a_busy_scheduler_is_alive_and_the_queue_only_waits(
    client: TestClient, seeder: Seeder
) -> None:
    driven = seeder.run()
    assert seeder.claim(owner=SCHEDULER) == driven
    waiting = seeder.run()
    _age(seeder, waiting, 120)
    body = client.get("/coordinators").json()
    assert body["alive"][0]["owner"] == SCHEDULER and body["alive"][0]["run_id"] == driven
    assert body["alive"][0]["serves_queue"] is True
    assert [w["id"] for w in body["waiting"]] == [waiting]
    assert body["stalled"] is False and f"drive runs {driven}" in body["detail"]


def test_a_coordinator_driving_only_its_own_run_does_not_take_the_queue(
    client: TestClient, seeder: Seeder
) -> None:
    own = seeder.run()
    assert seeder.claim(owner="run:host:99:fedcba") == own  # `gaitlab run`
    waiting = seeder.run()
    _age(seeder, waiting, 120)
    body = client.get("/coordinators").json()
    assert body["alive"][0]["serves_queue"] is False
    assert body["stalled"] is True


def test_a_run_whose_coordinator_died_waits_once_its_lease_has_long_expired(
    client: TestClient, seeder: Seeder
) -> None:
    run_id = seeder.run()
    with write_session(seeder.sessions) as session:
        claimed = queries.claim_run(
            session=session,
            owner=SCHEDULER,
            lease_seconds=30,
            now=utcnow() - timedelta(seconds=200),
        )
        assert claimed is not None and claimed.id == run_id
    body = client.get("/coordinators").json()
    assert body["alive"] == []
    assert [(w["id"], w["status"]) for w in body["waiting"]] == [(run_id, "running")]
    assert body["stalled"] is True


def test_the_queue_role_is_the_one_gaitlab_scheduler_names_its_leases_with() -> None:
    from api.coordinators import QUEUE_ROLE
    from gaitlab.wiring.driving import owner_id

    assert owner_id("scheduler").split(":", 1)[0] == QUEUE_ROLE
    assert owner_id("run").split(":", 1)[0] != QUEUE_ROLE
