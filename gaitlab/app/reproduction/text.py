"""How the README, the evidence and the log write measured values, spreads and tests."""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

from gaitlab.app.reproduction.rules import needed_text
from gaitlab.app.reproduction.stats import GroupTest, RankTest, spread

__all__ = ["fmt", "group_text", "minutes", "rank_text", "spread_text"]


def fmt(value: Any, digits: int = 3) -> str:
    """A measured value as the README, the evidence and the log show it ("n/a": unmeasured)."""
    # Only floats get digits: counts and run ids stay integers in the text.
    if value is None:
        return "n/a"
    if isinstance(value, float):
        if not math.isfinite(value):
            return "n/a"
        return f"{value:.{digits}f}"
    return str(value)


def minutes(seconds: float) -> str:
    """A wall time in seconds below a minute, in minutes from there, in hours from 2 h."""
    if seconds >= 7200:
        return f"{seconds / 3600:.1f} h"
    return f"{seconds / 60:.1f} min" if seconds >= 60 else f"{seconds:.1f} s"


def spread_text(values: Iterable[float | None], digits: int = 3, unit: str = "") -> str:
    """ "median M, mean A +- SD (min-max LO-HI), n seeds", or the one value with its seed count."""
    s = spread(values)
    if s is None:
        return "n/a"
    u = f" {unit}" if unit else ""
    if s.n == 1:
        return f"{fmt(s.mean, digits)}{u} (1 seed)"
    return (
        f"median {fmt(s.median, digits)}{u}, mean {fmt(s.mean, digits)} +- "
        f"{fmt(s.sd, digits)} (min-max {fmt(s.minimum, digits)}-{fmt(s.maximum, digits)}), "
        f"{s.n} seeds"
    )


def _p(p: float) -> str:
    return f"{p:.2g}" if p < 0.001 else f"{p:.3f}"


def rank_text(test: RankTest | None, needed: int) -> str:
    """A Mann-Whitney U test as the evidence states it (or why there is none)."""
    if test is None:
        return "no rank test (a group has no value)"
    if min(test.n_a, test.n_b) < needed:
        return f"no rank test ({test.n_a} and {test.n_b} seeds; it needs {needed} per group)"
    side = "two-sided" if test.alternative == "two-sided" else f"one-sided ({test.alternative})"
    return (
        f"Mann-Whitney U = {test.u:g} ({test.n_a} vs {test.n_b} seeds), {side} "
        f"p = {_p(test.p)}, Cliff's delta {test.delta:+.2f} "
        f"({needed_text(test.n_a, test.n_b, test.alternative, short=True)})"
    )


def group_text(test: GroupTest | None) -> str:
    """A Kruskal-Wallis test as the evidence states it."""
    if test is None:
        return "no Kruskal-Wallis test"
    return f"Kruskal-Wallis H = {test.h:.2f}, p = {_p(test.p)}"
