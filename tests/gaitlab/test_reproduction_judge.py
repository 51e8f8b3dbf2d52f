"""The reproduction's verdicts: each criterion on both sides of its threshold."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from gaitlab.app.reproduction import judge
from gaitlab.app.reproduction.judge import (
    beats_random,
    beats_reference,
    drags_without_posture,
    generational_worse,
    in_band,
    nearly_recovers,
    steady_closer,
    walks_in_circles,
    walks_straight,
)

BAND = (0.8, 1.2)
RESULTS = Path(__file__).resolve().parents[2] / "docs" / "results" / "results.json"


def test_the_thresholds_are_the_ones_the_readme_states() -> None:
    assert judge.FAIRLY_STRAIGHT == 0.8
    assert judge.STRAIGHT_MIN_DISTANCE == 0.2
    assert judge.CIRCLE_STRAIGHTNESS == 0.5
    assert judge.NEARLY_WITHIN == 0.25
    assert judge.ORIGINAL_FLOOR == 1e-9
    assert judge.REFERENCE_FACTOR == 2
    assert judge.MIN_SEEDS == 5


@pytest.mark.parametrize(
    ("height", "inside"),
    [(0.79, False), (0.8, True), (1.0, True), (1.2, True), (1.21, False)],
)
def test_the_band_includes_its_ends(height: float, inside: bool) -> None:
    assert in_band(height, BAND) is inside


@pytest.mark.parametrize(
    ("flat", "banded", "ok"),
    [
        (0.5, 1.0, True),  # drags without the penalty, walks in the band with it
        (0.79, 0.8, True),
        (0.8, 1.0, False),  # at the band's floor is not dragging
        (1.13, 1.06, False),  # docs/results: both in the band
        (0.5, 0.79, False),  # the banded run below the band
        (0.5, 1.21, False),  # the banded run above the band
    ],
)
def test_drags_without_posture(flat: float, banded: float, ok: bool) -> None:
    assert drags_without_posture(flat, banded, BAND) is ok


def test_drags_without_posture_follows_the_band_it_is_given() -> None:
    assert drags_without_posture(0.85, 1.0, (0.9, 1.3)) is True
    assert drags_without_posture(0.85, 1.0, BAND) is False


@pytest.mark.parametrize(
    ("straightness", "distance", "ok"),
    [
        (0.8, 0.21, True),
        (0.87, 2.891, True),
        (0.79, 2.0, False),
        (0.9, 0.2, False),  # "above 0.2 m": 0.2 itself is not enough
        (0.9, None, False),  # no distance counts as none walked
        (0.9, 0.0, False),
    ],
)
def test_walks_straight(straightness: float, distance: float | None, ok: bool) -> None:
    assert walks_straight(straightness, distance) is ok


@pytest.mark.parametrize(
    ("free", "drift", "free_path", "drift_path", "ok"),
    [
        (0.3, 0.7, 6.0, 5.0, True),
        (0.49, 0.7, 5.0, 5.0, True),  # a path exactly as long is enough
        (0.5, 0.7, 6.0, 5.0, False),  # "< 0.5": 0.5 itself is not a circle
        (0.58, 0.71, 4.11, 5.83, False),  # docs/results
        (0.3, 0.3, 6.0, 5.0, False),  # not more curved than with drift
        (0.3, 0.2, 6.0, 5.0, False),
        (0.3, 0.7, 4.9, 5.0, False),  # a shorter path
    ],
)
def test_walks_in_circles(
    free: float, drift: float, free_path: float, drift_path: float, ok: bool
) -> None:
    assert walks_in_circles(free, drift, free_path, drift_path) is ok


@pytest.mark.parametrize(
    ("steady", "generational", "ok"),
    [(1.056, 1.459, True), (1.0, 1.0, False), (1.5, 1.0, False)],
)
def test_generational_worse(steady: float, generational: float, ok: bool) -> None:
    assert generational_worse(steady, generational) is ok


@pytest.mark.parametrize(
    ("gap", "original", "ok"),
    [
        (0.5, 2.0, True),  # exactly 25 % of the original
        (0.1, 2.0, True),
        (0.51, 2.0, False),
        (1.056, 0.541, False),  # docs/results
        (0.0, 0.0, True),  # a zero original still allows a zero gap
        (1e-10, 0.0, True),  # and a gap within NEARLY_WITHIN of ORIGINAL_FLOOR
        (1e-6, 0.0, False),
        (-0.1, 0.0, True),  # better than the original
    ],
)
def test_nearly_recovers(gap: float, original: float, ok: bool) -> None:
    assert nearly_recovers(gap, original) is ok


@pytest.mark.parametrize(
    ("distance", "reference", "height", "ok"),
    [
        (3.0, 1.5, 1.0, True),  # exactly twice the reference
        (3.139, 1.496, 1.06, True),  # docs/results, crab-walk-long
        (2.891, 1.496, 1.06, False),  # docs/results, crab-walk: 1.93x
        (2.99, 1.5, 1.0, False),
        (4.0, 1.5, 0.79, False),  # far enough, but dragging
        (4.0, 1.5, 1.21, False),  # far enough, but too high
    ],
)
def test_beats_reference(distance: float, reference: float, height: float, ok: bool) -> None:
    assert beats_reference(distance, reference, height, BAND) is ok


@pytest.mark.parametrize(
    ("fitness", "random", "ok"), [(0.541, 1.823, True), (1.0, 1.0, False), (2.0, 1.0, False)]
)
def test_beats_random(fitness: float, random: float, ok: bool) -> None:
    assert beats_random(fitness, random) is ok


@pytest.mark.parametrize(
    ("steady", "generational", "ok"),
    [
        ([1.0] * 5, [2.0] * 5, True),
        ([1.0] * 4, [2.0] * 4, False),  # fewer seeds than MIN_SEEDS
        ([2.0] * 5, [2.0] * 5, False),  # equal means
        ([3.0] * 5, [2.0] * 5, False),
        ([0.0, 0.0, 0.0, 0.0, 4.0], [1.0] * 5, True),  # the means decide, not the wins
    ],
)
def test_steady_closer(steady: list[float], generational: list[float], ok: bool) -> None:
    assert steady_closer(steady, generational) is ok


def test_an_unmeasured_value_gives_no_verdict() -> None:
    assert drags_without_posture(None, 1.0, BAND) is None
    assert drags_without_posture(0.5, None, BAND) is None
    assert walks_straight(None, 1.0) is None
    for missing in range(4):
        values: list[float | None] = [0.3, 0.7, 6.0, 5.0]
        values[missing] = None
        assert walks_in_circles(*values) is None
    assert generational_worse(None, 1.0) is None and generational_worse(1.0, None) is None
    assert nearly_recovers(None, 1.0) is None and nearly_recovers(0.1, None) is None
    assert beats_reference(None, 1.0, 1.0, BAND) is None
    assert beats_reference(3.0, None, 1.0, BAND) is None
    assert beats_reference(3.0, 1.0, None, BAND) is None
    assert beats_random(None, 1.0) is None and beats_random(1.0, None) is None
    assert steady_closer([], [1.0] * 5) is None and steady_closer([1.0] * 5, []) is None


def _results() -> dict[str, Any]:
    data: dict[str, Any] = json.loads(RESULTS.read_text())
    return data


def test_findings_and_targets_judge_docs_results_as_stored() -> None:
    results = _results()
    band = (results["band"][0], results["band"][1])
    findings = [v.to_dict() for v in judge._findings(results, band)]
    targets = [v.to_dict() for v in judge._targets(results, band)]
    assert findings == results["findings"]
    assert targets == results["targets"]


def test_findings_use_the_criteria() -> None:
    results = _results()
    band = (results["band"][0], results["band"][1])
    # Lower the no-posture champion below the band: the drag finding turns confirmed.
    results["runs"]["crab-walk-no-posture"]["measures"]["height_blocks"] = 0.7
    # Make the no-drift lizard curved and longer: the circles finding turns confirmed.
    results["runs"]["lizard-walk-no-drift"]["measures"]["straightness"] = 0.4
    results["runs"]["lizard-walk-no-drift"]["measures"]["path_length"] = 6.0
    ok = [v.ok for v in judge._findings(results, band)]
    assert ok == [True, True, True, True, False]
    # Without sync runs and a random baseline beating gaitlab.
    results["sync"] = None
    results["baselines"]["crab-walk"]["random"]["best_fitness"] = 0.1
    ok = [v.ok for v in judge._targets(results, band)]
    assert ok == [False, False, True, None]
    assert [v.ok for v in judge._findings(results, band)][3:] == [None, None]
