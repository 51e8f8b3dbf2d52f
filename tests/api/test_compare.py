"""GET /compare: series, the spread over seeds, the config table, the champions."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient

from api.compare import config_rows, step_at
from tests.api.seed import Seeder, tiny_config


def _seeded(seeder: Seeder, seed: int, generations: int, **overrides: object) -> int:
    run_id = seeder.run(tiny_config(seed=seed, **overrides))
    assert seeder.claim() == run_id
    for g in range(generations):
        seeder.generation(run_id, g)
    seeder.finish(run_id)
    return run_id


def test_comparing_runs_gives_series_spread_config_and_champions(
    client: TestClient, seeder: Seeder
) -> None:
    a = _seeded(seeder, 1, 3)
    b = _seeded(seeder, 2, 2, **{"programs.population": 8})
    response = client.get("/compare", params={"runs": f"{a},{b}"})
    assert response.status_code == 200, response.text
    body = response.json()
    assert [r["id"] for r in body["runs"]] == [a, b]
    assert body["series"][0]["generation"] == [0, 1, 2]
    assert body["series"][0]["evaluations_cumulative"] == [3, 6, 9]
    spread = body["by_generation"]
    assert spread["x"] == [0, 1, 2] and spread["n"] == [2, 2, 1]
    # Each seed has a curve of its own (tests.api.series): the spread is not zero.
    sizes = [s["tree_size_mean"] for s in body["series"]]
    assert spread["mean"]["tree_size_mean"][:2] == pytest.approx(
        [(sizes[0][i] + sizes[1][i]) / 2 for i in range(2)]
    )
    assert all(sd > 0 for sd in spread["sd"]["best_f"][:2])
    assert spread["max"]["best_f"][0] > spread["min"]["best_f"][0]
    assert body["by_evaluations"]["x"][0] == 3 and body["by_evaluations"]["x"][-1] == 6
    assert set(body["differing"]) == {"seed", "evolution.programs.population"}
    assert [c["run_id"] for c in body["champions"]] == [a, b]
    assert body["champions"][0]["distance"] is not None
    assert body["champions"][0]["video"] is False


def test_a_seed_gives_the_same_series_every_time_and_another_seed_another(
    client: TestClient, seeder: Seeder
) -> None:
    runs = [_seeded(seeder, seed, 3) for seed in (5, 5, 6)]
    series = client.get("/compare", params={"runs": ",".join(map(str, runs))}).json()["series"]
    assert series[0]["best_f"] == series[1]["best_f"]
    assert series[0]["tree_size_mean"] == series[1]["tree_size_mean"]
    assert series[0]["best_f"] != series[2]["best_f"]
    assert series[0]["best_f"] == sorted(series[0]["best_f"], reverse=True)  # it improves


def test_an_experiment_is_its_seeds(client: TestClient, seeder: Seeder) -> None:
    seeds = [_seeded(seeder, seed, 1) for seed in (1, 2, 3)]
    other = _seeded(seeder, 4, 1, **{"programs.population": 8})
    body = client.get("/compare", params={"experiment": seeds[1]}).json()
    assert [r["id"] for r in body["runs"]] == seeds
    assert other not in [r["id"] for r in body["runs"]]
    assert body["differing"] == ["seed"]
    assert body["champions"][2]["run_id"] == seeds[2]


def test_compare_refuses_what_it_cannot_do(client: TestClient, seeder: Seeder) -> None:
    assert client.get("/compare").json()["runs"] == []
    assert client.get("/compare", params={"runs": ",".join(["1"] * 21)}).status_code == 422
    assert client.get("/compare", params={"runs": "1,x"}).status_code == 422
    assert client.get("/compare", params={"runs": "999"}).status_code == 404
    run_id = seeder.run()
    body = client.get("/compare", params={"runs": str(run_id)}).json()
    assert body["champions"] == [None] and body["by_evaluations"]["x"] == []


def test_the_config_table_and_the_step_function() -> None:
    rows = config_rows([{"a": {"b": 1, "c": [1]}}, {"a": {"b": 2, "c": [1]}, "d": 0}])
    assert [(r.key, r.differs) for r in rows] == [("a.b", True), ("a.c", False), ("d", True)]
    assert step_at([3, 6], [1.0, 0.5], 2) is None
    assert step_at([3, 6], [1.0, 0.5], 5) == pytest.approx(1.0)
    assert step_at([3, 6], [1.0, 0.5], 6) == pytest.approx(0.5)
