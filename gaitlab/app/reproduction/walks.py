"""The crab's walk over the generations: its champion's body height and distance as the
budget grows, with and without the posture penalty (thesis 7.2: without the penalty the
crab drags its body). Read from the runs' curves in results.json (CurvePoint keeps the
champion's walk per generation), so no database is needed."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from gaitlab.app.reproduction.stats import finite, median
from gaitlab.app.reproduction.text import fmt

__all__ = ["WALKS", "draw_walks", "walk_lines", "walks_of"]

# (experiment, its label): the two crab walks the posture finding compares.
WALKS = (("crab-walk", "with the posture band"), ("crab-walk-no-posture", "without the penalty"))
COLOURS = {"crab-walk": "tab:blue", "crab-walk-no-posture": "tab:red"}
MEASURES = (
    ("champion_height_blocks", "champion's mean body height (block heights)"),
    ("champion_distance", "champion's distance (m)"),
)
FIGURE = "crab-walks-over-generations.png"


def _series(run: Mapping[str, Any], measure: str) -> tuple[list[float], list[float]]:
    xs, ys = [], []
    for point in run.get("curve") or []:
        value = point.get(measure)
        xs.append(float(point["generation"]))
        ys.append(math.nan if value is None else float(value))
    return xs, ys


def walks_of(results: Mapping[str, Any]) -> dict[str, list[Mapping[str, Any]]]:
    """The runs of each crab walk whose curves keep the champion's walk (others left out)."""
    found: dict[str, list[Mapping[str, Any]]] = {}
    for key, _ in WALKS:
        runs = (results.get("experiments", {}).get(key) or {}).get("runs") or []
        kept = [
            r
            for r in runs
            if any(p.get("champion_height_blocks") is not None for p in r.get("curve") or [])
        ]
        if kept:
            found[key] = kept
    return found


def draw_walks(out: Path, results: dict[str, Any]) -> Path | None:
    """figures/crab-walks-over-generations.png: per generation, the champion's body
    height and distance of every seed (thin) and their median (thick), with the posture
    band dashed; its path goes into results["walks"]. None (and nothing drawn) when no
    crab run keeps its champion's walk."""
    from gaitlab.app.report import new_figure

    walks = walks_of(results)
    if not walks:
        results.pop("walks", None)
        return None
    band = results.get("band") or [0.8, 1.2]
    fig = new_figure(11, 4.5)
    panels = fig.subplots(1, len(MEASURES))
    for ax, (measure, label) in zip(panels, MEASURES, strict=True):
        for key, title in WALKS:
            runs = walks.get(key) or []
            series = [_series(r, measure) for r in runs]
            for xs, ys in series:
                ax.plot(xs, ys, color=COLOURS[key], lw=0.7, alpha=0.35)
            if series:
                length = min(len(xs) for xs, _ in series)
                mid = [median(finite([ys[i] for _, ys in series])) for i in range(length)]
                ax.plot(
                    series[0][0][:length],
                    [math.nan if m is None else m for m in mid],
                    color=COLOURS[key],
                    lw=2,
                    label=f"{key} ({title}), median of {len(series)}",
                )
        if measure == "champion_height_blocks":
            for edge in band:
                ax.axhline(float(edge), color="gray", ls="--", lw=0.8)
        ax.set_xlabel("generation")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    fig.suptitle("the crab's champion over the generations (dashed: the posture band)")
    path = out / "figures" / FIGURE
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    results["walks"] = {"figure": path.relative_to(out).as_posix()}
    return path


def _at(runs: Sequence[Mapping[str, Any]], measure: str, generation: int) -> float | None:
    values = []
    for run in runs:
        points = [p for p in run.get("curve") or [] if p["generation"] <= generation]
        if points and points[-1].get(measure) is not None:
            values.append(float(points[-1][measure]))
    return median(finite(values))


def walk_lines(results: Mapping[str, Any], marks: int = 5) -> list[str]:
    """The README's section: the figure and, at `marks` generations evenly spread, the
    median champion's height and distance of each crab walk."""
    walks = walks_of(results)
    if not walks or "walks" not in results:
        return []
    last = max(p["generation"] for runs in walks.values() for r in runs for p in r["curve"])
    gens = sorted({round(last * (i + 1) / marks) for i in range(marks)})
    lines = [
        "## The crab over the generations",
        "",
        "Does the crab without the posture penalty start to drag as its budget grows? Its "
        "champion after every generation, against the crab with the band: body height "
        "(the posture band dashed) and distance, each seed and the median.",
        "",
        f"![the crab's champion over the generations]({results['walks']['figure']})",
        "",
        "| generation | " + " | ".join(f"{k}: height, distance" for k, _ in WALKS) + " |",
        "|---:|" + "---|" * len(WALKS),
    ]
    for g in gens:
        cells = []
        for key, _ in WALKS:
            runs = walks.get(key) or []
            height = _at(runs, "champion_height_blocks", g)
            distance = _at(runs, "champion_distance", g)
            cells.append(
                "-" if not runs else f"{fmt(height, 2)} blocks, {fmt(distance, 3)} m ({len(runs)})"
            )
        lines.append(f"| {g} | " + " | ".join(cells) + " |")
    lines += ["", "Medians over the seeds in brackets.", ""]
    return lines
