"""Statistics over seeds: mean and spread, the Mann-Whitney U rank test and its effect size."""

from __future__ import annotations

import math
import statistics
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

__all__ = [
    "Alternative",
    "GroupTest",
    "RankTest",
    "Spread",
    "cliffs_delta",
    "finite",
    "kruskal_test",
    "median",
    "min_significant_delta",
    "rank_test",
    "spread",
]

# "less": the first sample tends to be smaller than the second (a directional claim);
# "two-sided": it differs either way.
Alternative = Literal["two-sided", "less", "greater"]


def finite(values: Iterable[float | None]) -> list[float]:
    """The measured values: None (not measured) and non-finite values dropped."""
    return [float(v) for v in values if v is not None and math.isfinite(float(v))]


def median(values: Iterable[float | None]) -> float | None:
    """The median of the measured values, None when there is none."""
    kept = finite(values)
    return statistics.median(kept) if kept else None


@dataclass(frozen=True)
class Spread:
    """Mean and spread of one measure over seeds (sd is the sample sd, None for one seed)."""

    n: int
    mean: float
    sd: float | None
    median: float
    minimum: float
    maximum: float
    q1: float  # quartiles by linear interpolation (numpy's default, statistics "inclusive")
    q3: float

    def to_dict(self) -> dict[str, Any]:
        return {
            "n": self.n,
            "mean": self.mean,
            "sd": self.sd,
            "median": self.median,
            "min": self.minimum,
            "max": self.maximum,
            "q1": self.q1,
            "q3": self.q3,
        }


def spread(values: Iterable[float | None]) -> Spread | None:
    """Mean, sd, median, min-max and quartiles of the measured values (None: nothing measured)."""
    kept = finite(values)
    if not kept:
        return None
    if len(kept) == 1:
        q1 = q3 = kept[0]
    else:
        q1, _, q3 = statistics.quantiles(kept, n=4, method="inclusive")
    return Spread(
        n=len(kept),
        mean=statistics.fmean(kept),
        sd=statistics.stdev(kept) if len(kept) > 1 else None,
        median=statistics.median(kept),
        minimum=min(kept),
        maximum=max(kept),
        q1=q1,
        q3=q3,
    )


def cliffs_delta(a: Sequence[float], b: Sequence[float]) -> float:
    """Cliff's delta, P(a > b) - P(a < b) over all pairs: -1 when every a is below every b.

    For two samples it equals the rank-biserial correlation of the Mann-Whitney U test,
    2 U_a / (n_a n_b) - 1 (Cliff 1993; Kerby 2014).
    """
    if not a or not b:
        raise ValueError("Cliff's delta needs two non-empty samples")
    above = sum(1 for x in a for y in b if x > y)
    below = sum(1 for x in a for y in b if x < y)
    return (above - below) / (len(a) * len(b))


@dataclass(frozen=True)
class RankTest:
    """A Mann-Whitney U test of sample a against sample b (scipy.stats.mannwhitneyu).

    `u` is the U statistic of a (pairs with a above b, ties counting one half), `delta`
    the effect size (Cliff's delta = the rank-biserial correlation, from -1 to 1; negative:
    a tends to be smaller), `p` the p-value of `alternative`, `method` scipy's: "auto" is
    the exact distribution when a sample has at most 8 values and there are no ties,
    else the normal approximation with the tie correction.
    """

    n_a: int
    n_b: int
    u: float
    p: float
    delta: float
    alternative: Alternative
    method: str = "auto"

    def to_dict(self) -> dict[str, Any]:
        return {
            "n_a": self.n_a,
            "n_b": self.n_b,
            "u": self.u,
            "p": self.p,
            "delta": self.delta,
            "alternative": self.alternative,
            "method": self.method,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> RankTest:
        return cls(
            data["n_a"],
            data["n_b"],
            data["u"],
            data["p"],
            data["delta"],
            data["alternative"],
            data.get("method", "auto"),
        )


def rank_test(
    a: Iterable[float | None],
    b: Iterable[float | None],
    alternative: Alternative = "two-sided",
) -> RankTest | None:
    """Mann-Whitney U of the measured values of a against b; None when a sample is empty."""
    from scipy.stats import mannwhitneyu

    xs, ys = finite(a), finite(b)
    if not xs or not ys:
        return None
    result = mannwhitneyu(xs, ys, alternative=alternative, method="auto")
    u = float(result.statistic)
    return RankTest(
        n_a=len(xs),
        n_b=len(ys),
        u=u,
        p=float(result.pvalue),
        delta=2.0 * u / (len(xs) * len(ys)) - 1.0,
        alternative=alternative,
    )


@dataclass(frozen=True)
class GroupTest:
    """A Kruskal-Wallis H test over k groups (scipy.stats.kruskal): do the levels differ?"""

    sizes: tuple[int, ...]
    h: float
    p: float

    def to_dict(self) -> dict[str, Any]:
        return {"sizes": list(self.sizes), "h": self.h, "p": self.p}


def kruskal_test(groups: Sequence[Iterable[float | None]]) -> GroupTest | None:
    """Kruskal-Wallis over the measured values of each group; None with fewer than two
    groups, an empty group, or all values equal (H is undefined)."""
    from scipy.stats import kruskal

    kept = [finite(g) for g in groups]
    if len(kept) < 2 or any(not g for g in kept):
        return None
    if len({v for g in kept for v in g}) < 2:
        return None
    result = kruskal(*kept)
    return GroupTest(tuple(len(g) for g in kept), float(result.statistic), float(result.pvalue))


def _samples_with_u(n_a: int, n_b: int, u: int) -> tuple[list[float], list[float]]:
    """Two samples of n_a and n_b distinct values (no ties at all) whose U statistic (pairs
    with a above b) is u."""
    gap = n_a + 1  # room for n_a distinct a values between two b values
    b = [float(gap * j) for j in range(n_b)]
    a = []
    left = u
    for i in range(n_a):
        above = min(left, n_b)  # this a lies above `above` of the b values
        a.append(float(gap * (above - 1) + 1 + i))
        left -= above
    return a, b


def min_significant_delta(
    n_a: int, n_b: int, alternative: Alternative = "less", alpha: float = 0.05
) -> float | None:
    """The smallest |Cliff's delta| with which `rank_test` (the same scipy method) can give
    p < alpha for samples of n_a and n_b tie-free values; None when no result can.

    With few seeds a significant test already forces a large effect (5 vs 5, one-sided:
    U <= 4 of 25, |delta| >= 0.68), so an effect-size rule below that never decides."""
    if n_a < 1 or n_b < 1:
        return None
    pairs = n_a * n_b
    found: float | None = None
    # p falls monotonically as U moves away from its middle in the claimed direction, so
    # the extreme U's are tried first and the last significant one is the threshold.
    for u in range(pairs // 2 + 1):
        u_a = pairs - u if alternative == "greater" else u
        a, b = _samples_with_u(n_a, n_b, u_a)
        test = rank_test(a, b, alternative)
        assert test is not None and test.u == u_a
        if not test.p < alpha:
            break
        found = abs(test.delta)
    return found
