"""The verdicts on the thesis findings and issue 8's targets, from measured values only."""

from __future__ import annotations

import statistics
from collections.abc import Mapping, Sequence
from typing import Any

from gaitlab.app.reproduction.records import Verdict
from gaitlab.app.reproduction.render import _fmt

__all__ = [
    "CIRCLE_STRAIGHTNESS",
    "MIN_SEEDS",
    "NEARLY_WITHIN",
    "ORIGINAL_FLOOR",
    "REFERENCE_FACTOR",
    "STRAIGHT_MIN_DISTANCE",
    "FAIRLY_STRAIGHT",
    "beats_random",
    "beats_reference",
    "drags_without_posture",
    "generational_worse",
    "in_band",
    "nearly_recovers",
    "steady_closer",
    "walks_in_circles",
    "walks_straight",
]

# Each criterion is a pure function of measured values that returns None when one of them
# was not measured. The posture band is not a constant here: it is the crab-walk task's
# (posture_low, posture_high), passed in from the config the runs used.

# "Fairly straight with a slight turn": start-to-end displacement over path length.
FAIRLY_STRAIGHT = 0.8
# m: a champion that barely moved would be "straight" by the ratio alone.
STRAIGHT_MIN_DISTANCE = 0.2
# "Walks in circles": straightness below this (and below the drift run's, on a path at
# least as long).
CIRCLE_STRAIGHTNESS = 0.5
# Sync "nearly recovers": a final gap of at most this share of the original fitness.
NEARLY_WITHIN = 0.25
# An original fitness of 0 would allow no gap at all; this keeps the share positive.
ORIGINAL_FLOOR = 1e-9
# Issue 8: the champion covers at least this many times the reference gait's distance
# (an int, so the evidence shows "2x" and the doubled distance formats as it always has).
REFERENCE_FACTOR = 2
# Issue 8: the sync comparison counts only over at least this many seeds.
MIN_SEEDS = 5


def in_band(height: float, band: tuple[float, float]) -> bool:
    """A mean body height (block heights) inside the posture band, ends included."""
    return band[0] <= height <= band[1]


def drags_without_posture(
    flat: float | None, banded: float | None, band: tuple[float, float]
) -> bool | None:
    """Without the posture penalty the body sits below the band; with it, inside it."""
    if flat is None or banded is None:
        return None
    return bool(flat < band[0] and in_band(banded, band))


def walks_straight(straightness: float | None, distance: float | None) -> bool | None:
    """Fairly straight, and far enough for the straightness to mean something."""
    if straightness is None:
        return None
    return bool(straightness >= FAIRLY_STRAIGHT and (distance or 0) > STRAIGHT_MIN_DISTANCE)


def walks_in_circles(
    free: float | None, drift: float | None, free_path: float | None, drift_path: float | None
) -> bool | None:
    """Without the drift measure: curved, more curved than with it, and no shorter a path."""
    if free is None or drift is None or free_path is None or drift_path is None:
        return None
    return bool(free < CIRCLE_STRAIGHTNESS and free < drift and free_path >= drift_path)


def generational_worse(steady: float | None, generational: float | None) -> bool | None:
    """Generational EA-s ends with a larger mean gap to the original than steady state."""
    if steady is None or generational is None:
        return None
    return bool(steady < generational)


def nearly_recovers(gap: float | None, original: float | None) -> bool | None:
    """Steady state's mean gap is at most NEARLY_WITHIN of the original pair's fitness."""
    if gap is None or original is None:
        return None
    return bool(gap <= NEARLY_WITHIN * max(float(original), ORIGINAL_FLOOR))


def beats_reference(
    distance: float | None,
    reference: float | None,
    height: float | None,
    band: tuple[float, float],
) -> bool | None:
    """The champion walks REFERENCE_FACTOR times the reference gait's distance, in the band."""
    if distance is None or reference is None or height is None:
        return None
    return bool(distance >= REFERENCE_FACTOR * reference and in_band(height, band))


def beats_random(fitness: float | None, random: float | None) -> bool | None:
    """gaitlab's best fitness is lower (better) than random search's on the same budget."""
    if fitness is None or random is None:
        return None
    return bool(fitness < random)


def steady_closer(steady: Sequence[float], generational: Sequence[float]) -> bool | None:
    """Over at least MIN_SEEDS seeds, steady state's mean gap is below generational's."""
    if not steady or not generational:
        return None
    return bool(
        len(steady) >= MIN_SEEDS and statistics.mean(steady) < statistics.mean(generational)
    )


def _measures(run: Mapping[str, Any]) -> Mapping[str, Any]:
    # A run that did not happen, or has no champion yet, has nothing measured: {}.
    measures: Mapping[str, Any] = run.get("measures", {})
    return measures


def _findings(results: Mapping[str, Any], band: tuple[float, float]) -> list[Verdict]:
    """SPEC section 7's findings, in the README's order."""
    runs = results["runs"]
    out: list[Verdict] = []
    crab, flat = runs.get("crab-walk", {}), runs.get("crab-walk-no-posture", {})
    h_band = _measures(crab).get("height_blocks")
    h_flat = _measures(flat).get("height_blocks")
    out.append(
        Verdict(
            "finding",
            "crab-walk without the posture penalty drags its body; with the "
            f"{band[0]}-{band[1]} band it walks",
            drags_without_posture(h_flat, h_band, band),
            f"mean centre-block height of the champion without the penalty "
            f"{_fmt(h_flat, 2)} block heights, with the band {_fmt(h_band, 2)} "
            f"(band {band[0]}-{band[1]}); distance without "
            f"{_fmt(_measures(flat).get('distance'))} m, with "
            f"{_fmt(_measures(crab).get('distance'))} m",
        )
    )
    s_band = _measures(crab).get("straightness")
    out.append(
        Verdict(
            "finding",
            "with the band the crab walks fairly straight with a slight turn",
            walks_straight(s_band, _measures(crab).get("distance")),
            f"straightness (start-to-end displacement / path length) "
            f"{_fmt(s_band, 2)}, criterion >= {FAIRLY_STRAIGHT:.2f} and a distance above "
            f"{STRAIGHT_MIN_DISTANCE:g} m",
        )
    )
    liz, circ = runs.get("lizard-walk", {}), runs.get("lizard-walk-no-drift", {})
    s_drift = _measures(liz).get("straightness")
    s_free = _measures(circ).get("straightness")
    p_drift = _measures(liz).get("path_length")
    p_free = _measures(circ).get("path_length")
    out.append(
        Verdict(
            "finding",
            "lizard-walk without a drift measure walks fast in circles",
            walks_in_circles(s_free, s_drift, p_free, p_drift),
            f"without drift: straightness {_fmt(s_free, 2)}, path "
            f"{_fmt(p_free, 2)} m; with drift: straightness {_fmt(s_drift, 2)}, "
            f"path {_fmt(p_drift, 2)} m (criterion: straightness < {CIRCLE_STRAIGHTNESS:g}, "
            "lower than with drift, and a path at least as long)",
        )
    )
    sync = results.get("sync") or {}
    gaps = sync.get("gaps") or {}
    steady, gen = gaps.get("steady") or [], gaps.get("generational") or []
    original = sync.get("original")
    mean_steady = statistics.mean(steady) if steady else None
    mean_gen = statistics.mean(gen) if gen else None
    budget = (
        f"evaluations per run steady {sync.get('evaluations', {}).get('steady')}, "
        f"generational {sync.get('evaluations', {}).get('generational')}"
    )
    out.append(
        Verdict(
            "finding",
            "in sync, generational ends clearly worse than steady state",
            generational_worse(mean_steady, mean_gen),
            f"final best EA-s fitness minus the original pair's fitness "
            f"({_fmt(original)}), mean over {len(steady)} seeds: steady {_fmt(mean_steady)}, "
            f"generational {_fmt(mean_gen)}; {budget}",
        )
    )
    out.append(
        Verdict(
            "finding",
            "in sync, steady state nearly recovers the original parameters",
            nearly_recovers(mean_steady, original),
            f"steady state's mean gap {_fmt(mean_steady)} against the original "
            f"fitness {_fmt(original)} (criterion: a gap of at most {NEARLY_WITHIN:.0%} of "
            f"it); {budget}",
        )
    )
    return out


def _targets(results: Mapping[str, Any], band: tuple[float, float]) -> list[Verdict]:
    """Issue 8's targets: crab-walk (and crab-walk-long) against the baselines, then sync."""
    out: list[Verdict] = []
    for key in ("crab-walk", "crab-walk-long"):
        if key not in results["runs"]:
            continue
        crab = results["runs"][key]
        # crab-walk-long has no baselines of its own: the same desk, crab-walk's yardstick.
        base = results["baselines"].get(key) or results["baselines"].get("crab-walk", {})
        ref = base.get("reference", {}).get("distance")
        ref_open = base.get("reference_open", {}).get("distance")
        dist = _measures(crab).get("distance")
        height = _measures(crab).get("height_blocks")
        ratio = f"{dist / ref:.2f}x" if ref and dist is not None else "n/a"
        budget = f"{crab['config']['programs.population']} x {crab['config']['generations']}"
        out.append(
            Verdict(
                "target",
                f"{key} ({budget}) champion >= {REFERENCE_FACTOR}x the reference gait's "
                "distance, in the band",
                beats_reference(dist, ref, height, band),
                f"champion {_fmt(dist)} m ({ratio}) at {_fmt(height, 2)} block "
                f"heights; reference {_fmt(ref)} m in the same desk ({REFERENCE_FACTOR}x = "
                f"{_fmt(REFERENCE_FACTOR * ref if ref else None)} m), {_fmt(ref_open)} m "
                "without walls",
            )
        )
        if key not in results["baselines"]:
            continue
        rnd = base.get("random", {}).get("best_fitness")
        fit = crab.get("best_fitness")
        out.append(
            Verdict(
                "target",
                f"{key} ({budget}): gaitlab beats random search on the same budget",
                beats_random(fit, rnd),
                f"gaitlab best fitness {_fmt(fit)}, random search {_fmt(rnd)} "
                f"({base.get('random', {}).get('evaluations')} evaluations each)",
            )
        )
    sync = results.get("sync") or {}
    gaps = sync.get("gaps") or {}
    steady, gen = gaps.get("steady") or [], gaps.get("generational") or []
    wins = sum(1 for a, b in zip(steady, gen, strict=False) if a < b)
    out.append(
        Verdict(
            "target",
            "sync: steady state ends closer to the original than generational, "
            f"over >= {MIN_SEEDS} seeds",
            steady_closer(steady, gen),
            f"{len(steady)} seeds; steady closer on {wins} of them; mean gap "
            f"steady {_fmt(statistics.mean(steady) if steady else None)}, "
            f"generational {_fmt(statistics.mean(gen) if gen else None)}",
        )
    )
    return out
