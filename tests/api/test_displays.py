"""What the displays are drawn from tells the truth: EA-s statistics without the orphans'
penalty, the rate of evaluations actually simulated, the champion's arena and target."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient

from db import queries
from db.engine import read_session
from tests.api.seed import Seeder, tiny_config


def _orphaned_generations(client: TestClient, run_id: int) -> list[dict]:
    items = client.get(f"/runs/{run_id}/generations").json()["items"]
    return [g for g in items if g["orphans_s"]]


def test_ea_s_mean_and_worst_leave_the_orphans_out(client: TestClient, seeder: Seeder) -> None:
    run_id = seeder.run(tiny_config(seed=3, generations=8))
    seeder.claim()
    for g in range(8):
        seeder.generation(run_id, g)
    orphaned = _orphaned_generations(client, run_id)
    assert orphaned, "the seeded populations of seed 3 have orphans"
    with read_session(seeder.sessions) as session:
        for g in orphaned:
            rows = queries.individuals_of(
                session=session, run_id=run_id, generation=g["generation"]
            )
            links = {r.link for r in rows if r.population == "f"}
            linked = [r.fitness for r in rows if r.population == "s" and r.idx in links]
            orphans = [r.fitness for r in rows if r.population == "s" and r.idx not in links]
            assert g["orphans_s"] == len(orphans) == g["stats"]["s_orphans"]
            # The engine's mean averages the penalty in; the linked one does not.
            assert g["worst_s"] == pytest.approx(max(orphans)) and g["worst_s"] > 1000
            assert g["mean_s_linked"] == pytest.approx(sum(linked) / len(linked))
            assert g["worst_s_linked"] == pytest.approx(max(linked))
            assert g["worst_s_linked"] < 100 < g["mean_s"]
            assert g["best_s"] <= g["mean_s_linked"] <= g["worst_s_linked"]
    # Polling with ?since gives the same values as the whole series.
    last = orphaned[-1]["generation"]
    page = client.get(f"/runs/{run_id}/generations", params={"since": last - 1}).json()
    assert page["items"][0]["mean_s_linked"] == orphaned[-1]["mean_s_linked"]


def test_without_stored_populations_only_an_orphan_free_mean_is_known(
    client: TestClient, seeder: Seeder
) -> None:
    from db.engine import write_session
    from db.models import Individual

    run_id = seeder.run(tiny_config(seed=3, generations=8))
    seeder.claim()
    for g in range(8):
        seeder.generation(run_id, g)
    with write_session(seeder.sessions) as session:
        session.query(Individual).filter(Individual.run_id == run_id).delete()
    for g in client.get(f"/runs/{run_id}/generations").json()["items"]:
        if g["orphans_s"]:
            assert g["mean_s_linked"] is None and g["worst_s_linked"] is None
        else:
            assert (g["mean_s_linked"], g["worst_s_linked"]) == (g["mean_s"], g["worst_s"])


def test_the_rate_counts_only_simulated_evaluations(client: TestClient, seeder: Seeder) -> None:
    run_id = seeder.finished_run(generations=2)  # 2 x 3 evaluations, 2 of 3 cached, 2 s each
    run = client.get(f"/runs/{run_id}").json()
    assert (run["evaluations_done"], run["cache_hits"]) == (6, 4)
    assert run["simulated_per_second"] == pytest.approx(2 / 4.0)
    assert run["evaluations_per_second"] == pytest.approx(6 / 4.0)
    listed = client.get("/runs").json()["items"][0]
    assert listed["simulated_per_second"] == run["simulated_per_second"]


def test_the_trajectory_brings_the_runs_arena_target_and_episode_length(
    client: TestClient, seeder: Seeder
) -> None:
    config = tiny_config(**{"arena.half_size": 1.2, "sim.duration": 0.6})
    run_id = seeder.run(config)
    seeder.claim()
    seeder.generation(run_id, 0)
    body = client.get(f"/runs/{run_id}/champion/trajectory").json()
    assert body["episode_seconds"] == 0.6
    assert body["arena"] == {
        "half_size": 1.2,
        "wall_height": config.arena.wall_height,
        "wall_thickness": config.arena.wall_thickness,
    }
    assert config.task.kind == "walk" and config.task.frame == "world"
    assert body["target"] == list(config.task.target[:2])
