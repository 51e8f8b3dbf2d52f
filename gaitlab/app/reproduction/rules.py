"""The one rule every verdict of the reproduction follows, stated once, and what it asks of a
comparison with so many seeds."""

from __future__ import annotations

from collections.abc import Iterable, Mapping

from gaitlab.app.reproduction import judge
from gaitlab.app.reproduction.stats import Alternative, min_significant_delta

__all__ = ["needed_effect", "needed_text", "rule_lines"]


def needed_effect(n_a: int, n_b: int, alternative: Alternative = "less") -> float | None:
    """The smallest |Cliff's delta| a significant test of n_a against n_b seeds can have
    (None: no result of so few seeds is significant)."""
    return min_significant_delta(n_a, n_b, alternative, judge.ALPHA)


def needed_text(
    n_a: int, n_b: int, alternative: Alternative = "less", *, short: bool = False
) -> str:
    """What a significant result of n_a vs n_b seeds needs, and (unless `short`) whether
    the effect-size rule can then decide anything: not once significance alone forces a
    larger effect."""
    needed = needed_effect(n_a, n_b, alternative)
    if needed is None:
        return f"at {n_a} vs {n_b} seeds no result can reach p < {judge.ALPHA}"
    text = f"at {n_a} vs {n_b} seeds p < {judge.ALPHA} needs |delta| >= {needed:.2f}"
    if short:
        return text
    if needed >= judge.CLEAR_EFFECT:
        return f"{text}: the effect rule ({judge.CLEAR_EFFECT}) never decides"
    return f"{text}: the effect rule ({judge.CLEAR_EFFECT}) can decide"


def rule_lines(
    sizes: Iterable[tuple[int, int]], planned: Mapping[str, int] | None = None
) -> list[str]:
    """The README's statement of the rule, with the effect a significant result needs at
    each pair of group sizes the verdicts compare and at the seeds `planned` per part."""
    planned = dict(planned or {})
    shown = sorted(set(sizes) | {(n, n) for n in planned.values()})
    lines = [
        "## How the verdicts are judged",
        "",
        "One rule for every comparison of two groups of seeds: a one-sided Mann-Whitney U "
        "test in the direction the claim states, p < "
        f"{judge.ALPHA}, and Cliff's delta at least {judge.CLEAR_EFFECT} in that direction "
        "(a large effect, Romano et al. 2006); a claim that one method beats another also "
        "needs the better median. Each group needs at least "
        f"{judge.MIN_SEEDS} seeds, else the line is not judged. A claim about a level (a "
        "median against a threshold: the posture band, 2x the reference gait's distance, "
        "a straightness) is judged on the median over seeds, and on one seed's value where "
        "an experiment ran one seed; where a claim has a level and a comparison, both must "
        "hold. The ablation asks whether a factor's levels differ at all, so its tests are "
        "two-sided (Mann-Whitney U for two levels, Kruskal-Wallis for more), p < "
        f"{judge.ALPHA}, with a rise of the median of {judge.ABLATION_MIN_SHIFT:g} block "
        "heights or more.",
        "",
    ]
    if shown:
        lines += [
            "What a significant one-sided result needs, computed from the seed counts (the "
            "test's own method, scipy's: the exact distribution when a group has at most 8 "
            "seeds, the normal approximation otherwise; no ties): "
            + "; ".join(needed_text(a, b) for a, b in shown)
            + ".",
            "",
        ]
    if planned:
        lines += [
            "Seeds the plan asks for where the results above have fewer (the sync runs are "
            "cheap, and from 10 seeds a group on, equal groups, the effect rule can decide): "
            + "; ".join(f"{name}: {n} a model" for name, n in planned.items())
            + ".",
            "",
        ]
    return lines
