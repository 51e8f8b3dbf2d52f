"""The reproduction's verdicts: each criterion on both sides of each of its thresholds, and
on the published results (read from docs/results/results.json, never copied here)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from gaitlab.app.reproduction import judge
from gaitlab.app.reproduction.judge import (
    FactorEffect,
    all_of,
    beats_reference,
    better_than,
    clearly,
    drags_without_posture,
    factor_effect,
    generational_worse,
    in_band,
    nearly_recovers,
    significant_factors,
    slight_turn,
    straight_with_slight_turn,
    strongest_factor,
    walks_in_circles,
    walks_straight,
)
from gaitlab.app.reproduction.results import load_results
from gaitlab.app.reproduction.stats import RankTest, rank_test
from gaitlab.app.reproduction.values import baseline, best, measure, sync_values

PUBLISHED = Path(__file__).resolve().parents[2] / "docs" / "results" / "results.json"

BAND = (0.8, 1.2)
LOW = [0.1, 0.2, 0.3, 0.4, 0.5]
HIGH = [1.0, 1.1, 1.2, 1.3, 1.4]
# Interleaved: the medians differ, the ranks barely (U = 10 of 25, one-sided p ~ 0.35).
MIXED_A = [0.1, 0.3, 0.5, 0.7, 0.9]
MIXED_B = [0.2, 0.4, 0.6, 0.8, 1.0]


def test_the_thresholds() -> None:
    assert judge.ALPHA == 0.05
    assert judge.CLEAR_EFFECT == 0.474
    assert judge.MIN_SEEDS == 5
    assert judge.FAIRLY_STRAIGHT == 0.8
    assert judge.STRAIGHT_MIN_DISTANCE == 0.2
    assert (judge.SLIGHT_TURN_MIN_DEG, judge.SLIGHT_TURN_MAX_DEG) == (3.0, 30.0)
    assert judge.CIRCLE_STRAIGHTNESS == 0.5
    assert judge.NEARLY_WITHIN == 0.25
    assert judge.NEARLY_FLAG_MISMATCHES == 1
    assert judge.NEARLY_PHASE_DISTANCE == 0.1
    assert judge.REFERENCE_FACTOR == 2
    assert judge.ABLATION_MIN_SHIFT == 0.1


def test_all_of_is_a_three_valued_and() -> None:
    assert all_of(True, True) is True
    assert all_of(True, None) is None
    assert all_of(None, False) is False


@pytest.mark.parametrize(
    ("height", "inside"),
    [(0.79, False), (0.8, True), (1.0, True), (1.2, True), (1.21, False)],
)
def test_the_band_includes_its_ends(height: float, inside: bool) -> None:
    assert in_band(height, BAND) is inside


@pytest.mark.parametrize(
    ("p", "delta", "direction", "ok"),
    [
        (0.01, -0.5, "less", True),
        (0.049, -0.474, "less", True),  # both at their thresholds
        (0.05, -0.9, "less", False),  # p at ALPHA is not below it
        (0.01, -0.47, "less", False),  # significant, but not a large effect
        (0.01, 0.9, "less", False),  # large, the other way
        (0.01, 0.6, "greater", True),
    ],
)
def test_clearly_needs_significance_and_a_large_effect(
    p: float, delta: float, direction: str, ok: bool
) -> None:
    test = RankTest(5, 5, 0.0, p, delta, "less" if direction == "less" else "greater")
    assert clearly(test, direction) is ok  # type: ignore[arg-type]


def test_clearly_needs_min_seeds_per_group() -> None:
    assert clearly(RankTest(4, 5, 0.0, 0.001, -1.0, "less"), "less") is None
    assert clearly(None, "less") is None


def test_drags_without_posture() -> None:
    flat = [0.5, 0.55, 0.6, 0.65, 0.7]
    banded = [0.95, 1.0, 1.05, 1.1, 1.15]
    assert drags_without_posture(flat, banded, BAND) is True
    assert drags_without_posture([0.8, 0.8, 0.8, 0.9, 0.7], banded, BAND) is False  # median 0.8
    assert drags_without_posture(flat, [0.7, 0.75, 0.79, 0.9, 1.0], BAND) is False  # below
    assert drags_without_posture(flat, [1.21, 1.22, 1.3, 1.0, 0.9], BAND) is False  # above
    # Medians on the right sides, but the heights overlap: U = 9 of 25, not clearly lower.
    overlap_flat = [0.3, 0.4, 0.7, 0.75, 1.25]
    overlap_band = [0.85, 0.9, 0.95, 1.0, 0.2]
    assert drags_without_posture(overlap_flat, overlap_band, BAND) is False
    assert drags_without_posture(flat[:4], banded[:4], BAND) is None  # 4 seeds: no test
    assert drags_without_posture([], banded, BAND) is None


def test_drags_follows_the_band_it_is_given() -> None:
    flat = [0.82, 0.84, 0.85, 0.86, 0.88]
    banded = [1.0, 1.01, 1.02, 1.03, 1.04]
    assert drags_without_posture(flat, banded, (0.9, 1.3)) is True
    assert drags_without_posture(flat, banded, BAND) is False


@pytest.mark.parametrize(
    ("straightness", "distance", "ok"),
    [
        ([0.8, 0.7, 0.9], [0.21, 0.3, 0.1], True),  # medians 0.8 and 0.21
        ([0.79, 0.9, 0.7], [2.0], False),
        ([0.9], [0.2], False),  # "above 0.2 m": 0.2 itself is not enough
        ([0.9], [None], False),  # no distance counts as none walked
    ],
)
def test_walks_straight(straightness: list[float], distance: list[float], ok: bool) -> None:
    assert walks_straight(straightness, distance) is ok


@pytest.mark.parametrize(
    ("turns", "ok"),
    [
        ([-2.0, 4.0, 5.0, 6.0, -40.0], True),  # median |turn| 5
        ([3.0], True),
        ([-30.0], True),
        ([2.9, -2.0, 1.0], False),
        ([30.1], False),
        ([None], None),
    ],
)
def test_slight_turn(turns: list[float | None], ok: bool | None) -> None:
    assert slight_turn(turns) is ok


def test_straight_with_slight_turn_needs_both() -> None:
    assert straight_with_slight_turn([0.9], [1.0], [10.0]) is True
    assert straight_with_slight_turn([0.9], [1.0], [1.0]) is False
    assert straight_with_slight_turn([0.7], [1.0], [10.0]) is False
    assert straight_with_slight_turn([0.9], [1.0], [None]) is None  # turn not measured
    assert straight_with_slight_turn([0.7], [1.0], [None]) is False


def test_walks_in_circles() -> None:
    free, drift = [0.2, 0.25, 0.3, 0.35, 0.4], [0.7, 0.75, 0.8, 0.85, 0.9]
    long, short = [6.0] * 5, [5.0] * 5
    assert walks_in_circles(free, drift, long, short) is True
    assert walks_in_circles(free, drift, short, short) is True  # a path as long is enough
    assert walks_in_circles(free, drift, [4.9] * 5, short) is False  # shorter
    assert walks_in_circles([0.5, 0.45, 0.55, 0.5, 0.6], drift, long, short) is False  # 0.5
    # Curved, but not clearly more than with drift.
    assert walks_in_circles([0.1, 0.2, 0.3, 0.4, 0.9], [0.15, 0.25, 0.35, 0.45, 0.3],
                            long, short) is False  # fmt: skip
    assert walks_in_circles(free[:4], drift[:4], long, short) is None
    assert walks_in_circles([None], drift, long, short) is None


def test_generational_worse_is_a_one_sided_rank_test() -> None:
    assert generational_worse(LOW, HIGH) is True
    assert generational_worse(HIGH, LOW) is False
    assert generational_worse(MIXED_A, MIXED_B) is False  # lower means, no clear difference
    assert generational_worse(LOW[:4], HIGH[:4]) is None


def test_nearly_recovers_on_the_fitness_and_on_the_parameters() -> None:
    ok_gaps = [0.4, 0.5, 0.6]  # median 0.5: 25 % of 2.0
    assert nearly_recovers(ok_gaps, 2.0, [0, 1, 2], [0.05, 0.1, 0.2]) is True
    assert nearly_recovers([0.4, 0.51, 0.6], 2.0, [0], [0.0]) is False  # gap
    assert nearly_recovers(ok_gaps, 2.0, [1, 2, 2], [0.0]) is False  # flags: median 2
    assert nearly_recovers(ok_gaps, 2.0, [0], [0.05, 0.11, 0.2]) is False  # phases: 0.11
    assert nearly_recovers(ok_gaps, 2.0, [None], [None]) is None  # parameters unmeasured
    assert nearly_recovers([1.1], 0.5, [None], [None]) is False  # the gap alone fails
    assert nearly_recovers([0.0], 0.0, [0], [0.0]) is True  # a zero original, a zero gap
    assert nearly_recovers([1e-6], 0.0, [0], [0.0]) is False
    assert nearly_recovers([-0.1], 1.0, [0], [0.0]) is True  # better than the original
    assert nearly_recovers(ok_gaps, None, [0], [0.0]) is None


@pytest.mark.parametrize(
    ("distances", "reference", "heights", "ok"),
    [
        ([3.0, 2.0, 4.0], 1.5, [1.0], True),  # exactly twice at the median
        ([3.0], 1.5, [1.06], True),  # one seed exactly on the line
        ([2.99], 1.5, [1.06], False),
        ([4.0], 1.5, [0.79], False),  # far enough, but dragging
        ([4.0], 1.5, [1.21], False),
        ([None], 1.5, [1.0], None),
        ([4.0], None, [1.0], None),
    ],
)
def test_beats_reference(
    distances: list[float | None], reference: float | None, heights: list[float], ok: bool | None
) -> None:
    assert beats_reference(distances, reference, heights, BAND) is ok


def test_better_than_needs_a_better_median_and_the_one_sided_rule() -> None:
    assert better_than(LOW, HIGH, higher_is_better=False) is True  # fitness: lower
    assert better_than(HIGH, LOW, higher_is_better=True) is True  # distance: higher
    assert better_than(HIGH, LOW, higher_is_better=False) is False  # significant, against
    assert better_than(MIXED_A, MIXED_B, higher_is_better=False) is False  # not clearly
    assert better_than(LOW[:4], HIGH, higher_is_better=False) is None  # too few seeds
    assert better_than([0.5], [1.8], higher_is_better=False) is None  # one seed: no test
    assert better_than([2.0], [1.0], higher_is_better=False) is False  # a worse median
    assert better_than([None], [1.0], higher_is_better=False) is None
    # One-sided: U = 4 of 25 (p = 0.048) is significant where the two-sided p (0.095) is not.
    a, b = [1.0, 2.0, 3.0, 4.5, 6.5], [4.0, 5.0, 6.0, 7.0, 8.0]
    test = rank_test(a, b, "less")
    assert test is not None and test.u == 4 and test.p < judge.ALPHA
    assert better_than(a, b, higher_is_better=False) is True


def _published() -> dict[str, Any]:
    return load_results(PUBLISHED)


def test_the_published_crab_clears_the_desk_line_on_one_seed_only() -> None:
    results = _published()
    refs = results["baselines"]["crab-walk"]
    desk, open_floor = refs["reference"]["distance"], refs["reference_open"]["distance"]
    assert open_floor > desk  # the walls cost the reference gait distance
    for key in ("crab-walk", "crab-walk-long"):
        dist, heights = measure(results, key, "distance"), measure(results, key, "height_blocks")
        reached = [d for d in dist if d is not None and d >= judge.REFERENCE_FACTOR * desk]
        ok = beats_reference(dist, desk, heights, BAND)
        assert ok is (len(reached) * 2 > len(dist))  # on the median, here: most seeds
        assert beats_reference(dist, open_floor, heights, BAND) is False
    assert len(measure(results, "crab-walk-long", "distance")) == 1


def test_the_published_comparisons_follow_the_one_rule() -> None:
    results = _published()
    for key in ("crab-walk", "lizard-walk"):
        ours, theirs = (
            measure(results, key, "distance"),
            baseline(results, key, "random", "distance"),
        )
        test = rank_test(ours, theirs, "greater")
        assert test is not None and test.p >= judge.ALPHA  # not on distance
        assert better_than(ours, theirs, higher_is_better=True) is False
        fitness = baseline(results, key, "random", "best_fitness")
        assert better_than(best(results, key), fitness, higher_is_better=False) is True
    for sync in results["sync"].values():  # the finding and the target: the same test
        steady, generational = (
            sync_values(sync, "steady", "gap"),
            sync_values(sync, "generational", "gap"),
        )
        test = rank_test(steady, generational, "less")
        assert test is not None
        assert generational_worse(steady, generational) is (
            test.p < judge.ALPHA and -test.delta >= judge.CLEAR_EFFECT
        )


def test_factor_effect_of_two_levels() -> None:
    effect = factor_effect({"50": LOW, "200": HIGH})
    assert effect is not None
    assert (effect.low, effect.high, effect.test) == ("50", "200", "mann-whitney")
    assert effect.shift == pytest.approx(0.9)
    assert effect.p is not None and effect.p < 0.05
    few = factor_effect({"50": LOW[:4], "200": HIGH[:4]})
    assert few is not None and few.p is None
    assert factor_effect({"50": LOW, "200": [None]}) is None


def test_factor_effect_of_more_levels_uses_kruskal_wallis() -> None:
    effect = factor_effect({"0": LOW, "1": MIXED_A, "4": HIGH})
    assert effect is not None and effect.test == "kruskal-wallis"
    assert (effect.low, effect.high) == ("0", "4")
    assert effect.p is not None and effect.p < 0.05


def test_strongest_factor_needs_a_shift_and_significance() -> None:
    big = FactorEffect("a", "b", 0.3, 0.01, "mann-whitney")
    small = FactorEffect("a", "b", 0.09, 0.001, "mann-whitney")
    assert strongest_factor({"force": big, "cap": small}) == "force"
    assert strongest_factor({"force": FactorEffect("a", "b", 0.1, 0.049, "x")}) == "force"
    assert strongest_factor({"cap": small}) is None  # below ABLATION_MIN_SHIFT
    assert strongest_factor({"force": FactorEffect("a", "b", 0.3, 0.05, "x")}) is None
    assert strongest_factor({"force": FactorEffect("a", "b", 0.3, None, "x")}) is None
    # The largest shift decides even when a smaller one is significant too.
    assert strongest_factor({"force": big, "weight": FactorEffect("a", "b", 0.5, 0.2, "x")}) is None
    assert strongest_factor({"force": None}) is None


def test_significant_factors_are_every_large_significant_shift_largest_first() -> None:
    effects = {
        "force": FactorEffect("a", "b", 0.3, 0.01, "mann-whitney"),
        "cap": FactorEffect("a", "b", 1.2, 0.056, "mann-whitney"),  # the largest: p too big
        "weight": FactorEffect("a", "b", 0.75, 0.008, "mann-whitney"),
        "tiny": FactorEffect("a", "b", 0.09, 0.001, "mann-whitney"),  # below the shift
        "few": FactorEffect("a", "b", 2.0, None, "mann-whitney"),  # too few seeds to test
        "edge": FactorEffect("a", "b", 0.1, 0.049, "x"),
        "unmeasured": None,
    }
    assert significant_factors(effects) == ["weight", "force", "edge"]
    assert strongest_factor(effects) is None  # the largest tested shift is not significant
    assert significant_factors({"cap": effects["cap"], "unmeasured": None}) == []
