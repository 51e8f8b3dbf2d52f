"""results.json keeps its format through the records, and its README renders unchanged."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from gaitlab.app.reproduction import render_readme
from gaitlab.app.reproduction.measure import _path_length, _walk_measures
from gaitlab.app.reproduction.records import (
    CurvePoint,
    RunRecord,
    SyncRunRecord,
    Verdict,
    WalkMeasures,
)

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "docs" / "results"


def _results() -> dict[str, Any]:
    data: dict[str, Any] = json.loads((RESULTS / "results.json").read_text())
    return data


def _same_json(a: Any, b: Any) -> bool:
    # Key order included: results.json is written with json.dumps, in insertion order.
    return json.dumps(a, indent=2) == json.dumps(b, indent=2)


def test_the_readme_of_docs_results_renders_byte_for_byte(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # The figures are stored relative to the repository root, as `gaitlab reproduce` ran.
    monkeypatch.chdir(ROOT)
    rendered = render_readme(_results(), Path("docs/results"))
    assert rendered == (RESULTS / "README.md").read_text()


def test_run_records_round_trip_exactly() -> None:
    results = _results()
    for key, data in results["runs"].items():
        record = RunRecord.from_dict(data)
        assert record.measures is not None and record.figures, key
        assert _same_json(record.to_dict(), data), key
    for runs in results["sync"]["runs"].values():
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
    nothing = _walk_measures({}, 0.1)
    assert nothing == WalkMeasures(None, None, None, None, None, None, {}, None)
