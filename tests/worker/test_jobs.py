"""The worker's job function on real PyBullet: results, determinism, flat memory."""

from __future__ import annotations

import json
import math
from typing import Any

import psutil
import pytest

from core.presets import build_preset
from core.records import EvaluationSetup
from evolution.engine import Coevolution
from worker.jobs import evaluate_batch


def _payload(population: int, duration: float = 0.5) -> dict[str, Any]:
    config = build_preset("demo", {"sim.duration": duration, "programs.population": population})
    requests = Coevolution(config.evolution, 1).ask()
    setup = EvaluationSetup.from_config(config).to_payload()
    return {"setup": setup, "items": [r.to_payload() for r in requests]}


def test_a_batch_returns_one_json_result_per_pair() -> None:
    payload = _payload(4)
    result = evaluate_batch(json.loads(json.dumps(payload)))
    json.dumps(result, allow_nan=False)
    assert [r["id"] for r in result["results"]] == [i["id"] for i in payload["items"]]
    for item in result["results"]:
        assert item["status"] in ("ok", "unstable")
        assert math.isfinite(item["fitness"]) and item["fitness"] >= 0
        assert {"terms", "distance", "trajectory", "mean_height"} <= set(item["measurements"])
        assert item["seconds"] > 0
    assert result["worker"]


def test_the_same_batch_gives_the_same_results() -> None:
    payload = _payload(3)
    first, second = evaluate_batch(payload), evaluate_batch(payload)

    def timeless(result: dict[str, Any]) -> list[dict[str, Any]]:
        items = []
        for r in result["results"]:
            measurements = {k: v for k, v in r["measurements"].items() if k != "seconds"}
            rest = {k: v for k, v in r.items() if k not in ("seconds", "measurements")}
            items.append({**rest, "measurements": measurements})
        return items

    assert timeless(first) == timeless(second)


def test_a_malformed_pair_fails_the_job_so_the_retry_policy_sees_it() -> None:
    payload = _payload(1)
    payload["items"][0]["programs"] = ["(sin x", "x", "x"]
    with pytest.raises(ValueError, match="line 1"):
        evaluate_batch(payload)


@pytest.mark.slow
def test_memory_stays_flat_over_hundreds_of_evaluations() -> None:
    payload = _payload(50)
    process = psutil.Process()
    evaluate_batch(payload)
    evaluate_batch(payload)  # warm: caches, allocator pools
    before = process.memory_info().rss
    for _ in range(6):
        evaluate_batch(payload)  # 300 fresh worlds
    grown = (process.memory_info().rss - before) / 2**20
    assert grown < 8, f"RSS grew {grown:.1f} MiB over 300 evaluations"


@pytest.mark.slow
def test_memory_stays_flat_over_thousands_of_short_evaluations_in_one_process() -> None:
    # What a simple worker (`gaitlab worker --kind simple`) asks of one process: every job's
    # fresh worlds, built and torn down in the same interpreter, with no fork to forget them.
    payload = _payload(50, duration=0.05)
    process = psutil.Process()
    for _ in range(2):
        evaluate_batch(payload)  # warm: PyBullet's first world, caches, allocator pools
    before = process.memory_info().rss
    for _ in range(38):
        evaluate_batch(payload)  # 1,900 fresh worlds
    grown = (process.memory_info().rss - before) / 2**20
    assert grown < 8, f"RSS grew {grown:.1f} MiB over 1,900 evaluations"


def test_a_coordinators_batch_keeps_trajectories_for_its_best_only() -> None:
    payload = {**_payload(4), "trajectories": "best"}
    whole = evaluate_batch(_payload(4))["results"]
    results = evaluate_batch(payload)["results"]
    best = min(r["fitness"] for r in results)
    assert [r["fitness"] for r in results] == [r["fitness"] for r in whole]
    for item, full in zip(results, whole, strict=True):
        kept = "trajectory" in item["measurements"] and "tip_trajectory" in item["measurements"]
        assert kept == (item["fitness"] == best)
        rest = {k: v for k, v in full["measurements"].items() if "trajectory" not in k}
        assert {k: v for k, v in item["measurements"].items() if "trajectory" not in k}.keys() == (
            rest.keys()
        )
