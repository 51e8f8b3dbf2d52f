"""The comparison of runs (GET /compare) as one figure: curves, spread, champions."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from gaitlab.app.report import new_figure

__all__ = ["draw_comparison", "write_comparison"]

# (metric, axis label) of the curve panels.
PANELS = (
    ("best_f", "best fitness (lower is better)"),
    ("mean_f", "mean fitness"),
    ("tree_size_mean", "mean tree size (nodes)"),
    ("evaluations", "evaluations per generation"),
)


def _values(values: Sequence[Any]) -> list[float]:
    return [math.nan if v is None else float(v) for v in values]


def _label(run: Mapping[str, Any]) -> str:
    return f"{run['id']}: {run['name']} (seed {run['seed']})"


def draw_comparison(comparison: Mapping[str, Any], *, axis: str = "generation") -> Any:
    """A matplotlib Figure: each run's curves, the mean and min-max band (2 runs or more)
    against generations (or `axis="evaluations"`), and the champions' fitness and distance."""
    spread = comparison["by_generation" if axis == "generation" else "by_evaluations"]
    runs = comparison["runs"]
    fig = new_figure(12, 8)
    axes = fig.subplots(2, 3).ravel()
    for ax, (metric, label) in zip(axes[:4], PANELS, strict=True):
        for run, series in zip(runs, comparison["series"], strict=True):
            xs = series["generation"] if axis == "generation" else series["evaluations_cumulative"]
            ax.plot(xs, _values(series[metric]), lw=0.9, alpha=0.6, marker=".", label=_label(run))
        if len(runs) > 1 and spread["x"]:
            mean = _values(spread["mean"][metric])
            ax.plot(spread["x"], mean, color="black", lw=1.6, label=f"mean of {len(runs)}")
            ax.fill_between(
                spread["x"],
                _values(spread["min"][metric]),
                _values(spread["max"][metric]),
                color="grey",
                alpha=0.25,
                lw=0,
                label="min-max",
            )
        ax.set_xlabel("generation" if axis == "generation" else "evaluations so far")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, loc="best")
    names = [str(r["id"]) for r in runs]
    champions = comparison["champions"]
    fitness = [math.nan if c is None or c["fitness"] is None else c["fitness"] for c in champions]
    distance = [
        math.nan if c is None or c["distance"] is None else c["distance"] for c in champions
    ]
    axes[4].bar(names, fitness, color="tab:blue")
    axes[4].set_title("champion fitness", fontsize=10)
    axes[4].set_xlabel("run")
    axes[5].bar(names, distance, color="tab:green")
    axes[5].set_title("champion distance (m)", fontsize=10)
    axes[5].set_xlabel("run")
    differing = [k for k in comparison["differing"] if k not in ("seed", "name")]
    title = f"{len(runs)} runs compared"
    if differing:
        title += "; configs differ in " + ", ".join(differing[:4])
        title += ", ..." if len(differing) > 4 else ""
    fig.suptitle(title, fontsize=11)
    return fig


def write_comparison(
    comparison: Mapping[str, Any], path: Path, *, axis: str = "generation"
) -> Path:
    """Draw the comparison into the PNG at `path` (folders made as needed)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    draw_comparison(comparison, axis=axis).savefig(path)
    return path
