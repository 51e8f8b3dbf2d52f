"""The reproduction's targets: the champions against the reference gait, random search and
CMA-ES, and the sync comparison, judged from results.json's values by the one rule."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from gaitlab.app.reproduction import judge
from gaitlab.app.reproduction.records import Verdict
from gaitlab.app.reproduction.results import sync_budgets
from gaitlab.app.reproduction.stats import finite, median, rank_test
from gaitlab.app.reproduction.text import fmt, rank_text, spread_text
from gaitlab.app.reproduction.values import Values
from gaitlab.app.reproduction.values import baseline as _baseline
from gaitlab.app.reproduction.values import best as _best
from gaitlab.app.reproduction.values import measure as _measure
from gaitlab.app.reproduction.values import missing as _missing
from gaitlab.app.reproduction.values import sync_values as _sync_values

__all__ = ["baseline_summary", "compared_sizes", "targets"]

_REFERENCES = (
    ("reference", "in the same desk"),
    ("reference_open", "on an open floor (the same gait without the walls)"),
)
_METHODS = {"random": "random search", "cma": "CMA-ES over a sine gait"}
_MEASURES = (("best_fitness", "best fitness", False), ("distance", "distance", True))


def _line_evidence(dist: Values, ref: float | None) -> str:
    """How the champions' distances stand against REFERENCE_FACTOR x `ref`: how many seeds
    reach the line, and by how much the median (one seed: its value) clears or misses it."""
    kept = finite(dist)
    if ref is None or not kept:
        return "n/a"
    line = judge.REFERENCE_FACTOR * ref
    m = median(kept)
    assert m is not None
    margin = m / line - 1.0
    side = f"{margin:.1%} over" if margin >= 0 else f"{-margin:.1%} short of"
    reached = sum(1 for d in kept if d >= line)
    what = f"{fmt(kept[0])} m" if len(kept) == 1 else f"the median {fmt(m)} m"
    return (
        f"{what} is {side} the line {judge.REFERENCE_FACTOR} x {fmt(ref)} = {fmt(line)} m; "
        f"{reached} of {len(kept)} seed{'' if len(kept) == 1 else 's'} "
        f"reach{'es' if len(kept) == 1 else ''} it"
        + (" (one seed: no spread, no test)" if len(kept) == 1 else "")
    )


def _values(results: Mapping[str, Any], key: str, method: str, name: str) -> Values:
    """gaitlab's values of `name` on `key` (method "gaitlab") or a baseline method's."""
    if method == "gaitlab":
        return _best(results, key) if name == "best_fitness" else _measure(results, key, name)
    return _baseline(results, key, method, name)


def _comparison(
    results: Mapping[str, Any], key: str, method: str, name: str, higher: bool
) -> tuple[bool | None, str]:
    """gaitlab against `method` on `name` by the one rule: the outcome and its evidence."""
    ours, theirs = _values(results, key, "gaitlab", name), _values(results, key, method, name)
    direction = "greater" if higher else "less"
    evidence = (
        f"gaitlab {spread_text(ours)}, {_METHODS[method]} {spread_text(theirs)} "
        f"({'higher' if higher else 'lower'} is better); "
        f"{rank_text(rank_test(ours, theirs, direction), judge.MIN_SEEDS)}"
        + _missing(f"baselines of {key}", theirs)
    )
    return judge.better_than(ours, theirs, higher_is_better=higher), evidence


def targets(results: Mapping[str, Any], band: tuple[float, float]) -> list[Verdict]:
    """The reproduction's targets: the champions against the reference gait (in the desk
    and on an open floor), against random search and CMA-ES on fitness and on distance,
    then the sync comparison, every one by the rule `rules.rule_lines` states."""
    out: list[Verdict] = []
    base = results["baselines"].get("crab-walk") or {}
    for key in ("crab-walk", "crab-walk-long"):
        dist = _measure(results, key, "distance")
        heights = _measure(results, key, "height_blocks")
        for method, where in _REFERENCES:
            ref = (base.get(method) or {}).get("distance")
            out.append(
                Verdict(
                    "target",
                    f"{key} champion >= {judge.REFERENCE_FACTOR}x the reference gait's "
                    f"distance {where}, in the band",
                    judge.beats_reference(dist, ref, heights, band),
                    f"champion {spread_text(dist, unit='m')}; {_line_evidence(dist, ref)}; "
                    f"height {spread_text(heights, 2)} block heights (criterion: the median "
                    f"distance at least {judge.REFERENCE_FACTOR}x the reference's and the "
                    "median height in the band)" + _missing(key, dist),
                )
            )
    for key in ("crab-walk", "lizard-walk"):
        for method, label in _METHODS.items():
            for name, measure, higher in _MEASURES:
                ok, evidence = _comparison(results, key, method, name, higher)
                out.append(
                    Verdict(
                        "target",
                        f"{key}: gaitlab beats {label} on {measure} (same budgets)",
                        ok,
                        evidence + " (criterion: a better median and the rule's one-sided test)",
                    )
                )
    for budget in sync_budgets(results):
        sync = results["sync"].get(str(budget)) or {}
        steady, gen = _sync_values(sync, "steady", "gap"), _sync_values(sync, "generational", "gap")
        pairs = [
            (a, b) for a, b in zip(steady, gen, strict=False) if a is not None and b is not None
        ]
        wins = sum(1 for a, b in pairs if a < b)
        out.append(
            Verdict(
                "target",
                f"sync ({budget} evaluations per run): steady state ends closer to the "
                "original than generational",
                judge.generational_worse(steady, gen),
                f"gap to the original: steady {spread_text(steady)}, generational "
                f"{spread_text(gen)}; {rank_text(rank_test(steady, gen, 'less'), judge.MIN_SEEDS)}"
                f"; steady closer on {wins} of {len(pairs)} seeds paired by seed (shown, not "
                "judged; criterion: the rule's one-sided test on the gaps, the same test as the "
                "finding)" + ("" if sync else f" (part sync-{budget}: not run yet)"),
            )
        )
    return out


def compared_sizes(results: Mapping[str, Any]) -> list[tuple[int, int]]:
    """The seed counts (n_a, n_b) of every comparison the findings and targets test."""
    groups = [
        (
            _measure(results, "crab-walk-no-posture", "height_blocks"),
            _measure(results, "crab-walk", "height_blocks"),
        ),
        (
            _measure(results, "lizard-walk-no-drift", "straightness"),
            _measure(results, "lizard-walk", "straightness"),
        ),
    ]
    for key in ("crab-walk", "lizard-walk"):
        for method in _METHODS:
            for name, _, _ in _MEASURES:
                groups.append(
                    (_values(results, key, "gaitlab", name), _values(results, key, method, name))
                )
    for sync in results["sync"].values():
        groups.append(
            (_sync_values(sync, "steady", "gap"), _sync_values(sync, "generational", "gap"))
        )
    sizes = {(len(finite(a)), len(finite(b))) for a, b in groups}
    return sorted((a, b) for a, b in sizes if a >= judge.MIN_SEEDS and b >= judge.MIN_SEEDS)


def baseline_summary(results: Mapping[str, Any]) -> str:
    """One paragraph: on which measures gaitlab beats each baseline by the rule, and on
    which it does not (every p from the same one-sided tests as the targets)."""
    sentences = []
    for key in ("crab-walk", "lizard-walk"):
        for method, label in _METHODS.items():
            parts: dict[bool | None, list[str]] = {True: [], False: [], None: []}
            for name, measure, higher in _MEASURES:
                ok, _ = _comparison(results, key, method, name, higher)
                ours = _values(results, key, "gaitlab", name)
                theirs = _values(results, key, method, name)
                test = rank_test(ours, theirs, "greater" if higher else "less")
                p = "" if test is None else f" (one-sided p = {fmt(test.p)})"
                parts[ok].append(measure + p)
            joins = {True: " and ", False: " or ", None: " or "}
            said = [
                f"{verb} {{}} on {joins[ok].join(parts[ok])}"
                for ok, verb in (
                    (True, "beats"),
                    (False, "does not beat"),
                    (None, "is not judged against"),
                )
                if parts[ok]
            ]
            said[0] = said[0].format(label)
            said[1:] = [clause.format("it") for clause in said[1:]]
            sentences.append(f"On {key}, gaitlab {'; it '.join(said)}.")
    return " ".join(sentences)
