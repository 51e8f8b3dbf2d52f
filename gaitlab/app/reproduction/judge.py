"""The criteria of the thesis findings and the reproduction's targets: pure functions of
measured values over seeds, each threshold a named constant."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Literal

from gaitlab.app.reproduction.stats import (
    GroupTest,
    RankTest,
    finite,
    kruskal_test,
    median,
    rank_test,
)

__all__ = [
    "ABLATION_MIN_SHIFT",
    "ALPHA",
    "CIRCLE_STRAIGHTNESS",
    "CLEAR_EFFECT",
    "FAIRLY_STRAIGHT",
    "MIN_SEEDS",
    "NEARLY_FLAG_MISMATCHES",
    "NEARLY_PHASE_DISTANCE",
    "NEARLY_WITHIN",
    "ORIGINAL_FLOOR",
    "REFERENCE_FACTOR",
    "SLIGHT_TURN_MAX_DEG",
    "SLIGHT_TURN_MIN_DEG",
    "STRAIGHT_MIN_DISTANCE",
    "FactorEffect",
    "all_of",
    "beats_reference",
    "better_than",
    "clearly",
    "drags_without_posture",
    "factor_effect",
    "generational_worse",
    "in_band",
    "nearly_recovers",
    "significant_factors",
    "slight_turn",
    "straight_with_slight_turn",
    "strongest_factor",
    "walks_in_circles",
    "walks_straight",
]

# Every criterion returns True, False, or None when a value it needs was not measured (or,
# for a rank test, when a group has fewer than MIN_SEEDS seeds). One rule for every
# comparison of two groups of seeds (`clearly`): a one-sided Mann-Whitney U test in the
# claimed direction, p < ALPHA, and Cliff's delta at least CLEAR_EFFECT that way. Level
# conditions are on the median over seeds (one seed: its value). The posture band is not a
# constant here: it is the crab-walk task's (posture_low, posture_high), from the config.

# Significance level of every rank test.
ALPHA = 0.05
# |Cliff's delta| from which an effect is "large" (Romano et al. 2006): "clearly" worse or
# better needs p < ALPHA and at least this effect in the claimed direction.
CLEAR_EFFECT = 0.474
# Seeds per group below which no rank test is judged (the reproduction's choice).
MIN_SEEDS = 5
# "Fairly straight": start-to-end displacement over path length.
FAIRLY_STRAIGHT = 0.8
# m: a champion that barely moved would be "straight" by the ratio alone.
STRAIGHT_MIN_DISTANCE = 0.2
# "A slight turn": |heading change| between the first and last third of the path, degrees.
SLIGHT_TURN_MIN_DEG = 3.0
SLIGHT_TURN_MAX_DEG = 30.0
# "Walks in circles": straightness below this (and clearly below the drift runs').
CIRCLE_STRAIGHTNESS = 0.5
# Sync "nearly recovers": a final gap of at most this share of the original fitness,
NEARLY_WITHIN = 0.25
# ... at most this many legs whose direction flag differs from the original (of 4),
NEARLY_FLAG_MISMATCHES = 1
# ... and a mean circular phase distance per leg of at most this (periods; random: 0.25).
NEARLY_PHASE_DISTANCE = 0.1
# An original fitness of 0 would allow no gap at all; this keeps the share positive.
ORIGINAL_FLOOR = 1e-9
# The champion covers at least this many times the reference gait's distance (an int, so
# the evidence shows "2x"); judged against the reference in the desk and on an open floor.
REFERENCE_FACTOR = 2
# Ablation: block heights by which a factor must move the median body height to count.
ABLATION_MIN_SHIFT = 0.1


def all_of(*oks: bool | None) -> bool | None:
    """Three-valued and: False if any is False, else None if any is unmeasured."""
    if any(ok is False for ok in oks):
        return False
    if any(ok is None for ok in oks):
        return None
    return True


def in_band(height: float, band: tuple[float, float]) -> bool:
    """A mean body height (block heights) inside the posture band, ends included."""
    return band[0] <= height <= band[1]


def clearly(test: RankTest | None, direction: Literal["less", "greater"]) -> bool | None:
    """A one-sided test that a is `direction` than b: p < ALPHA and a large effect that way."""
    if test is None or min(test.n_a, test.n_b) < MIN_SEEDS:
        return None
    effect = -test.delta if direction == "less" else test.delta
    return bool(test.p < ALPHA and effect >= CLEAR_EFFECT)


def _level(value: float | None, ok: bool) -> bool | None:
    return None if value is None else bool(ok)


def drags_without_posture(
    flat: Sequence[float | None], banded: Sequence[float | None], band: tuple[float, float]
) -> bool | None:
    """Without the posture penalty the body sits below the band (median), with it inside,
    and the heights without are clearly lower (one-sided: without < with)."""
    h_flat, h_band = median(flat), median(banded)
    if h_flat is None or h_band is None:
        return None
    if not (h_flat < band[0] and in_band(h_band, band)):
        return False
    return clearly(rank_test(flat, banded, "less"), "less")


def walks_straight(
    straightness: Sequence[float | None], distance: Sequence[float | None]
) -> bool | None:
    """Fairly straight (median), and far enough (median) for the ratio to mean something."""
    s = median(straightness)
    if s is None:
        return None
    return bool(s >= FAIRLY_STRAIGHT and (median(distance) or 0.0) > STRAIGHT_MIN_DISTANCE)


def slight_turn(turns: Sequence[float | None]) -> bool | None:
    """The median |heading change| lies within [SLIGHT_TURN_MIN_DEG, SLIGHT_TURN_MAX_DEG]."""
    m = median(abs(t) for t in finite(turns))
    return _level(m, m is not None and SLIGHT_TURN_MIN_DEG <= m <= SLIGHT_TURN_MAX_DEG)


def straight_with_slight_turn(
    straightness: Sequence[float | None],
    distance: Sequence[float | None],
    turns: Sequence[float | None],
) -> bool | None:
    """Fairly straight and a slight turn (both on the medians over seeds)."""
    return all_of(walks_straight(straightness, distance), slight_turn(turns))


def walks_in_circles(
    free: Sequence[float | None],
    drift: Sequence[float | None],
    free_path: Sequence[float | None],
    drift_path: Sequence[float | None],
) -> bool | None:
    """Without the drift measure: curved (median straightness below CIRCLE_STRAIGHTNESS), a
    path at least as long (medians), and clearly less straight than with drift (one-sided)."""
    s_free, p_free, p_drift = median(free), median(free_path), median(drift_path)
    if s_free is None or median(drift) is None or p_free is None or p_drift is None:
        return None
    if not (s_free < CIRCLE_STRAIGHTNESS and p_free >= p_drift):
        return False
    return clearly(rank_test(free, drift, "less"), "less")


def generational_worse(
    steady: Sequence[float | None], generational: Sequence[float | None]
) -> bool | None:
    """Generational EA-s ends clearly farther from the original than steady state: the gaps
    of steady state clearly lower (one-sided Mann-Whitney U, p < ALPHA, |delta| >= CLEAR_EFFECT)."""
    return clearly(rank_test(steady, generational, "less"), "less")


def nearly_recovers(
    gaps: Sequence[float | None],
    original: float | None,
    flags: Sequence[float | None],
    phases: Sequence[float | None],
) -> bool | None:
    """Steady state ends near the original pair on the fitness (median gap at most
    NEARLY_WITHIN of the original fitness) and on the parameters (median direction-flag
    mismatches at most NEARLY_FLAG_MISMATCHES, median phase distance at most
    NEARLY_PHASE_DISTANCE)."""
    gap = median(gaps)
    fitness = (
        None
        if gap is None or original is None
        else gap <= NEARLY_WITHIN * max(float(original), ORIGINAL_FLOOR)
    )
    f, p = median(flags), median(phases)
    return all_of(
        fitness,
        _level(f, f is not None and f <= NEARLY_FLAG_MISMATCHES),
        _level(p, p is not None and p <= NEARLY_PHASE_DISTANCE),
    )


def beats_reference(
    distances: Sequence[float | None],
    reference: float | None,
    heights: Sequence[float | None],
    band: tuple[float, float],
) -> bool | None:
    """The champions walk REFERENCE_FACTOR times the reference gait's distance (median), in
    the band (median height)."""
    d, h = median(distances), median(heights)
    if d is None or reference is None or h is None:
        return None
    return bool(d >= REFERENCE_FACTOR * reference and in_band(h, band))


def better_than(
    a: Sequence[float | None], b: Sequence[float | None], *, higher_is_better: bool
) -> bool | None:
    """a is better than b: a better median (a worse one fails without a test), and clearly
    better by the one rule (one-sided Mann-Whitney U in a's favour, p < ALPHA, |delta| >=
    CLEAR_EFFECT); None below MIN_SEEDS seeds or unmeasured."""
    m_a, m_b = median(a), median(b)
    if m_a is None or m_b is None:
        return None
    if not (m_a > m_b if higher_is_better else m_a < m_b):
        return False
    direction: Literal["less", "greater"] = "greater" if higher_is_better else "less"
    return clearly(rank_test(a, b, direction), direction)


@dataclass(frozen=True)
class FactorEffect:
    """How far one factor's levels move a measure: the levels with the lowest and highest
    median, the shift between those medians, and the test that the levels differ
    (Mann-Whitney U between two levels, Kruskal-Wallis over more)."""

    low: str
    high: str
    shift: float  # median at `high` minus median at `low` (>= 0)
    p: float | None  # None: a level has fewer than MIN_SEEDS values
    test: str  # "mann-whitney" or "kruskal-wallis"


def factor_effect(levels: Mapping[str, Sequence[float | None]]) -> FactorEffect | None:
    """The effect of a factor given each level's values; None with fewer than two measured
    levels."""
    medians = {k: median(v) for k, v in levels.items()}
    measured = {k: m for k, m in medians.items() if m is not None}
    if len(measured) < 2:
        return None
    low = min(measured, key=lambda k: measured[k])
    high = max(measured, key=lambda k: measured[k])
    groups = [finite(levels[k]) for k in measured]
    enough = min(len(g) for g in groups) >= MIN_SEEDS
    p: float | None = None
    if len(groups) == 2:
        test = rank_test(levels[low], levels[high], "two-sided")
        p = test.p if test is not None and enough else None
        name = "mann-whitney"
    else:
        group_test: GroupTest | None = kruskal_test(groups)
        p = group_test.p if group_test is not None and enough else None
        name = "kruskal-wallis"
    return FactorEffect(low, high, measured[high] - measured[low], p, name)


def strongest_factor(effects: Mapping[str, FactorEffect | None]) -> str | None:
    """The factor that moves the measure the most, if it moves it by ABLATION_MIN_SHIFT and
    its levels differ significantly (p < ALPHA); None otherwise (or unmeasured)."""
    measured = {k: e for k, e in effects.items() if e is not None}
    if not measured:
        return None
    name = max(measured, key=lambda k: measured[k].shift)
    best = measured[name]
    if best.shift >= ABLATION_MIN_SHIFT and best.p is not None and best.p < ALPHA:
        return name
    return None


def significant_factors(effects: Mapping[str, FactorEffect | None]) -> list[str]:
    """The factors whose levels differ significantly (p < ALPHA) by ABLATION_MIN_SHIFT or
    more, the largest shift first: what the ablation can claim even when the largest shift
    of all is not significant and no factor is the strongest."""
    found = [
        (e.shift, k)
        for k, e in effects.items()
        if e is not None and e.shift >= ABLATION_MIN_SHIFT and e.p is not None and e.p < ALPHA
    ]
    return [k for _, k in sorted(found, key=lambda item: -item[0])]
