"""The findings, targets and ablation of a reproduction, judged from results.json's values."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict
from typing import Any

from gaitlab.app.reproduction import judge
from gaitlab.app.reproduction.ablation import FACTORS
from gaitlab.app.reproduction.plan import SCALES, _run_config, experiments, setting
from gaitlab.app.reproduction.records import Verdict
from gaitlab.app.reproduction.results import sync_budgets
from gaitlab.app.reproduction.stats import finite, median, rank_test
from gaitlab.app.reproduction.targets import baseline_summary, compared_sizes, targets
from gaitlab.app.reproduction.text import fmt, rank_text, spread_text
from gaitlab.app.reproduction.values import Values
from gaitlab.app.reproduction.values import measure as _measure
from gaitlab.app.reproduction.values import missing as _missing
from gaitlab.app.reproduction.values import sync_values as _sync_values

__all__ = [
    "ablation",
    "baseline_summary",
    "compared_sizes",
    "findings",
    "judge_results",
    "targets",
]


def findings(results: Mapping[str, Any], band: tuple[float, float]) -> list[Verdict]:
    """The thesis's findings (thesis 7.2), in the README's order (the sync ones per budget),
    each by the rule `rules.rule_lines` states."""
    n = judge.MIN_SEEDS
    out: list[Verdict] = []
    h_flat = _measure(results, "crab-walk-no-posture", "height_blocks")
    h_band = _measure(results, "crab-walk", "height_blocks")
    out.append(
        Verdict(
            "finding",
            "crab-walk without the posture penalty drags its body; with the "
            f"{band[0]}-{band[1]} band it walks",
            judge.drags_without_posture(h_flat, h_band, band),
            f"champion's mean centre-block height in block heights without the penalty "
            f"{spread_text(h_flat, 2)}, with the band {spread_text(h_band, 2)}; "
            f"{rank_text(rank_test(h_flat, h_band, 'less'), n)}; distance without "
            f"{spread_text(_measure(results, 'crab-walk-no-posture', 'distance'), unit='m')}, "
            f"with {spread_text(_measure(results, 'crab-walk', 'distance'), unit='m')} "
            f"(criterion: median without below {band[0]}, with inside the band, and the "
            "rule's one-sided test: lower without the penalty)" + _missing("walks-crab", h_flat),
        )
    )
    straight = _measure(results, "crab-walk", "straightness")
    turns = _measure(results, "crab-walk", "turn_degrees")
    out.append(
        Verdict(
            "finding",
            "with the band the crab walks fairly straight with a slight turn",
            judge.straight_with_slight_turn(
                straight, _measure(results, "crab-walk", "distance"), turns
            ),
            f"straightness (start-to-end displacement / path length) {spread_text(straight, 2)}; "
            f"heading change (last third of the path against the first, degrees, "
            f"counter-clockwise +) {spread_text(turns, 1)}"
            + (f", per seed {[round(t, 1) for t in finite(turns)]}" if finite(turns) else "")
            + f" (criterion: median straightness >= {judge.FAIRLY_STRAIGHT:.2f}, median "
            f"distance above {judge.STRAIGHT_MIN_DISTANCE:g} m, median |heading change| "
            f"{judge.SLIGHT_TURN_MIN_DEG:g}-{judge.SLIGHT_TURN_MAX_DEG:g} degrees)"
            + ("" if finite(turns) else " (heading change not measured in these results)"),
        )
    )
    s_free = _measure(results, "lizard-walk-no-drift", "straightness")
    s_drift = _measure(results, "lizard-walk", "straightness")
    p_free = _measure(results, "lizard-walk-no-drift", "path_length")
    p_drift = _measure(results, "lizard-walk", "path_length")
    out.append(
        Verdict(
            "finding",
            "lizard-walk without a drift measure walks fast in circles",
            judge.walks_in_circles(s_free, s_drift, p_free, p_drift),
            f"without drift: straightness {spread_text(s_free, 2)}, path "
            f"{spread_text(p_free, 2, 'm')}; with drift: straightness {spread_text(s_drift, 2)}, "
            f"path {spread_text(p_drift, 2, 'm')}; "
            f"{rank_text(rank_test(s_free, s_drift, 'less'), n)} "
            f"(criterion: median straightness < {judge.CIRCLE_STRAIGHTNESS:g}, a median path at "
            "least as long, and the rule's one-sided test: less straight without drift)"
            + _missing("walks-lizard", s_free),
        )
    )
    for budget in sync_budgets(results):
        sync = results["sync"].get(str(budget)) or {}
        steady, gen = _sync_values(sync, "steady", "gap"), _sync_values(sync, "generational", "gap")
        original = sync.get("original")
        note = "" if sync else f" (part sync-{budget}: not run yet)"
        out.append(
            Verdict(
                "finding",
                f"in sync ({budget} evaluations per run), generational ends clearly worse than "
                "steady state",
                judge.generational_worse(steady, gen),
                f"final best EA-s fitness minus the original pair's ({fmt(original)}): steady "
                f"{spread_text(steady)}; generational {spread_text(gen)}; "
                f"{rank_text(rank_test(steady, gen, 'less'), n)} (criterion: the rule's "
                "one-sided test: steady's gaps lower)" + note,
            )
        )
        flags = _sync_values(sync, "steady", "flag_mismatches")
        phases = _sync_values(sync, "steady", "phase_distance")
        parameters = (
            f"legs whose direction flag differs from the original {spread_text(flags, 1)}, "
            f"mean circular phase distance per leg (periods) {spread_text(phases)}"
            if finite(flags)
            else "the parameters were not measured in these results"
        )
        out.append(
            Verdict(
                "finding",
                f"in sync ({budget} evaluations per run), steady state nearly recovers the "
                "original parameters",
                judge.nearly_recovers(steady, original, flags, phases),
                f"steady state's gap {spread_text(steady)} against the original fitness "
                f"{fmt(original)}; {parameters} (criterion: median gap at most "
                f"{judge.NEARLY_WITHIN:.0%} of the original fitness, median flag mismatches "
                f"at most {judge.NEARLY_FLAG_MISMATCHES} of 4, median phase distance at most "
                f"{judge.NEARLY_PHASE_DISTANCE:g})" + note,
            )
        )
    return out


def ablation(results: Mapping[str, Any], band: tuple[float, float]) -> dict[str, Any]:
    """Which factor moves the no-posture crab's body height the most, and a sentence saying
    what the numbers show."""
    scale = SCALES[results["scale"]["name"]]
    exps = {e.key: e for e in experiments(scale)}
    factors = []
    effects = {}
    for factor in FACTORS:
        levels: list[dict[str, Any]] = []
        by_label: dict[str, Values] = {}
        for key in factor.keys:
            value = setting(_run_config(scale, exps[key], 1), factor.setting)
            heights = _measure(results, key, "height_blocks")
            m = median(heights)
            label = f"{value:g}" if isinstance(value, float) else str(value)
            by_label[label] = heights
            levels.append(
                {
                    "label": label,
                    "key": key,
                    "heights": heights,
                    "median": m,
                    "distance": median(_measure(results, key, "distance")),
                    "drags": None if m is None else m < band[0],
                }
            )
        effect = judge.factor_effect(by_label)
        effects[factor.name] = effect
        factors.append(
            {
                "name": factor.name,
                "setting": factor.setting,
                "note": factor.note,
                "levels": levels,
                "effect": None if effect is None else asdict(effect),
            }
        )
    strongest = judge.strongest_factor(effects)
    significant = judge.significant_factors(effects)
    return {
        "factors": factors,
        "strongest": strongest,
        "significant": significant,
        "sentence": _sentence(factors, strongest, significant, band),
    }


def _sentence(
    factors: Sequence[Mapping[str, Any]],
    strongest: str | None,
    significant: Sequence[str],
    band: tuple[float, float],
) -> str:
    """What the ablation's numbers show, in one paragraph (every number from `factors`)."""
    measured = [f for f in factors if f["effect"] is not None]
    if not measured:
        return "The ablation has not run yet (parts ablation-motors and ablation-posture)."
    base = factors[0]["levels"][0]
    text = (
        f"Without the posture penalty the champions held their bodies at a median "
        f"{fmt(base['median'], 2)} block heights (crab-walk-no-posture, "
        f"{len(finite(base['heights']))} seed{'' if len(finite(base['heights'])) == 1 else 's'}"
        f"; the band starts at {band[0]:g}). "
    )
    shifts = "; ".join(_shift(f["name"], f["effect"]) for f in measured)
    effect_of = {f["name"]: f["effect"] for f in measured}
    criterion = (
        f"a rise of {judge.ABLATION_MIN_SHIFT:g} block heights or more with p < {judge.ALPHA}"
    )
    if strongest is not None:
        text += (
            f"Of the factors tried, the {strongest} moves the median body height the most "
            f"(each factor from its level of lowest median to its level of highest, the rise "
            f"in block heights: {shifts})."
        )
    elif any(f["effect"]["p"] is None for f in measured):
        text += (
            f"Not judged yet: a level has fewer than {judge.MIN_SEEDS} seeds (each factor from "
            f"its level of lowest median to its level of highest, the rise in block heights: "
            f"{shifts})."
        )
    else:
        largest = max(measured, key=lambda f: f["effect"]["shift"])
        text += (
            f"No factor can be named the one that moves the median body height the most: the "
            f"largest rise, the {largest['name']}'s, is not significant over these seeds "
            f"({criterion} is the criterion; each factor from its level of lowest median to "
            f"its level of highest, the rise in block heights: {shifts})."
        )
    if significant and significant != [strongest]:
        text += (
            f" Significant ({criterion}): "
            + "; ".join(_shift(name, effect_of[name]) for name in significant)
            + "."
        )
    dragging = sorted({f"{lv['key']}" for f in factors for lv in f["levels"] if lv["drags"]})
    text += (
        f" Experiments whose median champion drags (below {band[0]:g} block heights): "
        + (", ".join(dragging) if dragging else "none")
        + "."
    )
    missing = [f["name"] for f in factors if f["effect"] is None]
    if missing:
        text += f" Not measured yet: {', '.join(missing)}."
    return text


def _shift(name: str, effect: Mapping[str, Any]) -> str:
    return (
        f"{name} {effect['low']} -> {effect['high']}: {effect['shift']:.2f} "
        f"({effect['test']} p = {fmt(effect['p'])})"
    )


def judge_results(results: dict[str, Any]) -> tuple[float, float]:
    """Set the results' task facts (band, block, desk, episode length, from the plan's
    crab-walk config) and their findings, targets and ablation; returns the band."""
    scale = SCALES[results["scale"]["name"]]
    crab = _run_config(scale, next(e for e in experiments(scale) if e.key == "crab-walk"), 1)
    band = (crab.task.posture_low, crab.task.posture_high)
    results.update(
        band=list(band),
        block_size=crab.robot.block_size,
        desk={
            "half_size": crab.arena.half_size,
            "wall_height": crab.arena.wall_height,
            "target": list(crab.task.target),
        },
        duration=crab.sim.duration,
    )
    results["findings"] = [v.to_dict() for v in findings(results, band)]
    results["targets"] = [v.to_dict() for v in targets(results, band)]
    figure = (results.get("ablation") or {}).get("figure")  # drawn by the part's end
    results["ablation"] = ablation(results, band)
    if figure:
        results["ablation"]["figure"] = figure
    return band
