"""results.json keeps its format through the records, the published one still loads, and
docs/results/README.md is its rendering."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from gaitlab.app.reproduction.measure import _path_length, _walk_measures
from gaitlab.app.reproduction.parts import parts
from gaitlab.app.reproduction.pipeline import readme_of
from gaitlab.app.reproduction.plan import SCALES
from gaitlab.app.reproduction.records import (
    CurvePoint,
    RunRecord,
    SyncRunRecord,
    Verdict,
    WalkMeasures,
)
from gaitlab.app.reproduction.results import load_results, part_status

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "docs" / "results"


def _results() -> dict[str, Any]:
    data: dict[str, Any] = json.loads((RESULTS / "results.json").read_text())
    return data


def _same_json(a: Any, b: Any) -> bool:
    # Key order included: results.json is written with json.dumps, in insertion order.
    return json.dumps(a, indent=2) == json.dumps(b, indent=2)


def test_docs_results_readme_is_its_results_json_rendered() -> None:
    # Judged by today's criteria from the stored values, with no database: regenerate it
    # with `readme_of` when the renderer or a criterion changes.
    assert readme_of(RESULTS) == (RESULTS / "README.md").read_text()


def test_the_published_results_load_with_the_parts_rerun_so_far() -> None:
    results = load_results(RESULTS / "results.json")
    # Rerun part by part since the results became parts (2026-12-16): limbs, long,
    # walks-crab, sync-240, walks-lizard, baselines-crab, baselines-lizard, sync-2400,
    # ablation-motors and ablation-posture: every part of the plan.
    rerun = {
        "limbs",
        "long",
        "walks-crab",
        "sync-240",
        "walks-lizard",
        "baselines-crab",
        "baselines-lizard",
        "sync-2400",
        "ablation-motors",
        "ablation-posture",
    }
    assert rerun == {p.name for p in parts(SCALES["small"])}
    assert "legacy" not in results  # nothing left from before the parts
    assert results["format"] == 2 and set(results["parts"]) == rerun
    assert results["key"] == {"scale": "small", "seed": 1, "seeds": 5}
    experiments = results["experiments"]
    walks = {
        "crab-walk": "walks-crab",
        "crab-walk-no-posture": "walks-crab",
        "lizard-walk": "walks-lizard",
        "lizard-walk-no-drift": "walks-lizard",
    }
    for key, part in walks.items():  # every seed
        assert experiments[key]["part"] == part
        assert [r["config"]["seed"] for r in experiments[key]["runs"]] == [1, 2, 3, 4, 5]
        assert all(r["measures"] is not None for r in experiments[key]["runs"])
    figures = experiments["crab-walk"]["runs"][0]["figures"]
    assert figures[0] == "figures/crab-walk/run-4-fitness.png"  # relative to docs/results
    for entry in experiments.values():
        drawn = [f for run in entry["runs"] for f in run.get("figures") or []]
        assert drawn and all((RESULTS / f).exists() for f in drawn)  # the first seed's
    for task in ("crab-walk", "lizard-walk"):  # both on their walks' 1,776 evaluations
        baselines = results["baselines"][task]
        for method in ("random", "cma"):  # every seed
            assert [r["seed"] for r in baselines[method]] == [1, 2, 3, 4, 5], (task, method)
            assert all(r["evaluations"] == 1776 for r in baselines[method]), (task, method)
        assert isinstance(baselines["reference"], dict), task
    assert set(results["sync"]) == {"240", "2400"}
    for budget, seeds in (("240", 10), ("2400", 5)):  # both models, every seed it plans
        assert (RESULTS / results["sync"][budget]["figure"]).exists(), budget
        runs = results["sync"][budget]["runs"]
        assert set(runs) == {"steady", "generational"}, budget
        assert all(len(kept) == seeds for kept in runs.values()), budget
    status = {p.name: part_status(results, p) for p in parts(SCALES["small"])}
    assert {name for name, s in status.items() if s["done"]} == rerun
    assert status["walks-crab"] == {"done": True, "steps": 10, "present": 10}
    assert status["walks-lizard"] == {"done": True, "steps": 10, "present": 10}
    assert status["baselines-crab"] == {"done": True, "steps": 12, "present": 12}
    assert status["baselines-lizard"] == {"done": True, "steps": 12, "present": 12}
    assert status["sync-2400"] == {"done": True, "steps": 10, "present": 10}
    assert status["sync-240"] == {"done": True, "steps": 20, "present": 20}  # 10 seeds
    assert status["ablation-motors"] == {"done": True, "steps": 10, "present": 10}
    assert status["ablation-posture"] == {"done": True, "steps": 10, "present": 10}
    ablations = {
        "crab-walk-no-posture-torso-200": "ablation-motors",
        "crab-walk-no-posture-no-speed-cap": "ablation-motors",
        "crab-walk-posture-0.25": "ablation-posture",
        "crab-walk-posture-4": "ablation-posture",
    }
    for key, part in ablations.items():
        assert experiments[key]["part"] == part
        assert [r["config"]["seed"] for r in experiments[key]["runs"]] == [1, 2, 3, 4, 5]
        assert all(r["measures"] is not None for r in experiments[key]["runs"])
    assert set(results["estimate"]["parts"]) == set(status)


def test_run_records_round_trip_exactly() -> None:
    results = _results()
    assert results["format"] == 2  # written by parts: the runs under their experiments
    checked = 0
    for key, entry in results["experiments"].items():
        for index, data in enumerate(entry["runs"]):
            record = RunRecord.from_dict(data)
            assert record.measures is not None, key
            assert bool(record.figures) == (index == 0), key  # the first seed's are drawn
            assert _same_json(record.to_dict(), data), key
            checked += 1
    assert checked >= 7
    for budget in results["sync"].values():
        for runs in budget["runs"].values():
            for data in runs:
                assert _same_json(SyncRunRecord.from_dict(data).to_dict(), data)


def test_verdicts_round_trip_exactly() -> None:
    results = _results()
    for data in results["findings"]:
        verdict = Verdict.from_dict(data)
        assert verdict.kind == "finding"
        assert _same_json(verdict.to_dict(), data)
    for data in results["targets"]:
        verdict = Verdict.from_dict(data)
        assert verdict.kind == "target"
        assert _same_json(verdict.to_dict(), data)


def test_a_record_leaves_out_what_no_stage_has_set_yet() -> None:
    record = RunRecord(
        run_id=7,
        status="finished",
        wall_seconds=1.5,
        evaluations=12,
        evaluations_done=12,
        cache_hits=0,
        generations=1,
        best_fitness=None,
        config={"seed": 1},
        curve=(CurvePoint(0, 12, 2.0, None, 2.0),),
    )
    data = record.to_dict()
    assert list(data)[-1] == "curve"
    assert not {"title", "measures", "figures"} & set(data)
    assert RunRecord.from_dict(data) == record
    assert list(SyncRunRecord(record, None, None).to_dict())[-2:] == ["final_best_s", "gap"]
    measured = SyncRunRecord(
        record, 1.0, 0.5, {"reversed": [False] * 4, "phases": [0.0] * 4}, 1, 0.1
    )
    data = measured.to_dict()
    assert list(data)[-3:] == ["sync", "flag_mismatches", "phase_distance"]
    assert SyncRunRecord.from_dict(data) == measured


def test_walk_measures_of_a_trajectory() -> None:
    points = [[0.0, 0.0, 0.0, 0.1], [0.5, 3.0, 4.0, 0.1], [1.0, 3.0, 0.0, 0.1]]
    assert _path_length(points) == pytest.approx(9.0)
    measures = _walk_measures(
        {"trajectory": points, "distance": 3.0, "distance_straight": 3.0, "mean_height": 0.2},
        0.1,
    )
    assert measures.path_length == pytest.approx(9.0)
    assert measures.straightness == pytest.approx(3.0 / 9.0)
    assert measures.height_blocks == pytest.approx(2.0)
    assert measures.turn_degrees == pytest.approx(-90.0 - 53.130102)  # the chords' headings
    assert measures.to_dict()["turn_degrees"] == measures.turn_degrees
    nothing = _walk_measures({}, 0.1)
    assert nothing == WalkMeasures(None, None, None, None, None, None, {}, None)


def test_a_curve_point_keeps_its_champions_walk_when_measured() -> None:
    old = {"generation": 3, "evaluations_total": 9, "best_f": 1.0, "best_s": 1.0, "champion": 1.0}
    assert CurvePoint.from_dict(old).to_dict() == old  # measured before walks were kept
    new = {**old, "champion_distance": 0.5, "champion_height_blocks": 1.1}
    assert CurvePoint.from_dict(new).to_dict() == new
