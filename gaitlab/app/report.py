"""PNG figures of a run: fitness curves, tree size, evaluations, the champion's path."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

__all__ = ["new_figure", "plot_spread", "write_report", "write_seeds_figure"]


def new_figure(width: float = 8.0, height: float = 4.5) -> Any:
    # A bare Figure renders with Agg and keeps no pyplot state across calls.
    from matplotlib.figure import Figure

    return Figure(figsize=(width, height), dpi=100, layout="constrained")


def _series(rows: Sequence[Mapping[str, Any]], key: str) -> list[float]:
    out = []
    for row in rows:
        value = row.get(key)
        out.append(float(value) if value is not None else math.nan)
    return out


def _fitness(run: Mapping[str, Any], rows: Sequence[Mapping[str, Any]], path: Path) -> Path:
    x = [int(r["generation"]) for r in rows]
    fig = new_figure(10, 4.5)
    axes = fig.subplots(1, 2)
    for ax, population, title in (
        (axes[0], "f", "EA-f (programs)"),
        (axes[1], "s", "EA-s (synchronisation; orphans carry the penalty)"),
    ):
        seen: list[float] = []
        for stat, style in (("best", "-"), ("mean", "--"), ("worst", ":")):
            series = _series(rows, f"{stat}_{population}")
            seen += [v for v in series if math.isfinite(v)]
            ax.plot(x, series, style, label=stat, marker=".")
        # Orphans' penalty and failed pairs sit orders of magnitude above the best: on a
        # linear axis the best curve would be a flat line at zero.
        if seen and min(seen) > 0 and max(seen) / min(seen) > 20:
            ax.set_yscale("log")
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("generation")
        ax.set_ylabel("fitness (lower is better)")
        ax.grid(alpha=0.3, which="both")
        ax.legend(loc="best", fontsize=8)
    fig.suptitle(f"run {run['id']} ({run.get('name', '')}): fitness")
    fig.savefig(path)
    return path


def _tree_size(run: Mapping[str, Any], rows: Sequence[Mapping[str, Any]], path: Path) -> Path:
    fig = new_figure()
    ax = fig.subplots()
    ax.plot([int(r["generation"]) for r in rows], _series(rows, "tree_size_mean"), marker=".")
    ax.set_xlabel("generation")
    ax.set_ylabel("mean nodes per segment tree")
    ax.set_title(f"run {run['id']}: mean tree size")
    ax.grid(alpha=0.3)
    fig.savefig(path)
    return path


def _evaluations(run: Mapping[str, Any], rows: Sequence[Mapping[str, Any]], path: Path) -> Path:
    x = [int(r["generation"]) for r in rows]
    fig = new_figure()
    ax = fig.subplots()
    evaluations = [int(r.get("evaluations") or 0) for r in rows]
    hits = [int(r.get("cache_hits") or 0) for r in rows]
    ax.bar(x, evaluations, color="tab:blue", label="evaluations")
    ax.bar(x, hits, color="tab:orange", label="of which cache hits")
    ax.set_xlabel("generation")
    ax.set_ylabel("pair evaluations")
    ax.set_title(f"run {run['id']}: evaluations per generation")
    ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3, axis="y")
    fig.savefig(path)
    return path


def _trajectory(run: Mapping[str, Any], trajectory: Mapping[str, Any], path: Path) -> Path:
    points = trajectory["points"]
    t = [p[0] for p in points]
    xs = [p[1] for p in points]
    ys = [p[2] for p in points]
    fig = new_figure(11, 4.6)
    top, dist = fig.subplots(1, 2)
    top.plot(xs, ys, color="magenta", lw=1.8, label="centre block")
    top.plot(xs[0], ys[0], "o", color="black", label="start")
    top.plot(xs[-1], ys[-1], "s", color="magenta", label="end")
    top.set_aspect("equal", adjustable="datalim")
    top.set_xlabel("x (m, forward)")
    top.set_ylabel("y (m, left)")
    top.set_title("champion's trajectory, top view")
    top.legend(loc="best", fontsize=8)
    top.grid(alpha=0.3)
    dist.plot([d[0] for d in trajectory["distance"]], [d[1] for d in trajectory["distance"]])
    dist.set_xlabel("time (s)")
    dist.set_ylabel("distance from the start (m)")
    dist.set_title("distance over time")
    dist.grid(alpha=0.3)
    dist.set_xlim(min(t), max(t) if max(t) > min(t) else min(t) + 1)
    fig.suptitle(f"run {run['id']}: champion")
    fig.savefig(path)
    return path


def write_report(
    run: Mapping[str, Any],
    generations: Sequence[Mapping[str, Any]],
    trajectory: Mapping[str, Any] | None,
    out: Path,
) -> list[Path]:
    """Write the figures into `out` and return their paths.

    `run`, `generations` and `trajectory` are the API's JSON (GET /runs/ID, the items of
    /generations, /champion/trajectory). With no generation yet, nothing is plotted; with
    no champion, the trajectory figure is left out.
    """
    out.mkdir(parents=True, exist_ok=True)
    rid = run["id"]
    written: list[Path] = []
    if generations:
        written.append(_fitness(run, generations, out / f"run-{rid}-fitness.png"))
        written.append(_tree_size(run, generations, out / f"run-{rid}-tree-size.png"))
        written.append(_evaluations(run, generations, out / f"run-{rid}-evaluations.png"))
    if trajectory and trajectory.get("points"):
        written.append(_trajectory(run, trajectory, out / f"run-{rid}-trajectory.png"))
    return written


def _step_at(xs: Sequence[float], ys: Sequence[float], x: float) -> float:
    """A best-so-far curve's value at `x`: the last point at or before it (nan before)."""
    value = math.nan
    for xi, yi in zip(xs, ys, strict=True):
        if xi > x:
            break
        value = yi
    return value


def plot_spread(
    ax: Any,
    curves: Sequence[tuple[Sequence[float], Sequence[float]]],
    *,
    label: str,
    color: str,
    points: int = 200,
) -> None:
    """Step curves of several seeds as their median (a line) and min-max (a band)."""
    import numpy as np

    curves = [(list(xs), list(ys)) for xs, ys in curves if len(xs)]
    if not curves:
        return
    top = max(xs[-1] for xs, _ in curves)
    low = min(xs[0] for xs, _ in curves)
    grid = np.linspace(low, top, points) if top > low else np.array([low])
    rows = np.array([[_step_at(xs, ys, float(x)) for x in grid] for xs, ys in curves])
    with np.errstate(all="ignore"):
        mid = np.nanmedian(rows, axis=0) if len(curves) > 1 else rows[0]
        lo, hi = np.nanmin(rows, axis=0), np.nanmax(rows, axis=0)
    n = len(curves)
    ax.plot(grid, mid, color=color, label=f"{label} (median of {n})" if n > 1 else label)
    if n > 1:
        ax.fill_between(grid, lo, hi, color=color, alpha=0.2, lw=0)


def write_seeds_figure(
    title: str,
    curves: Sequence[tuple[Sequence[float], Sequence[float]]],
    trajectories: Sequence[Sequence[Sequence[float]]],
    path: Path,
) -> Path:
    """One experiment over seeds: best fitness so far against generations (median and
    min-max band) and every seed's champion trajectory from the top."""
    fig = new_figure(11, 4.6)
    left, right = fig.subplots(1, 2)
    plot_spread(left, curves, label="best fitness so far", color="tab:blue")
    for xs, ys in curves:
        left.plot(xs, ys, color="tab:blue", alpha=0.25, lw=0.8)
    left.set_xlabel("generation")
    left.set_ylabel("fitness (lower is better)")
    left.set_title("champion fitness, every seed (band: min-max)", fontsize=10)
    left.grid(alpha=0.3)
    left.legend(loc="best", fontsize=8)
    for index, points in enumerate(trajectories):
        if points:
            right.plot(
                [p[1] for p in points], [p[2] for p in points], lw=1.2, label=f"seed {index + 1}"
            )
            right.plot(points[0][1], points[0][2], "o", color="black", ms=3)
    right.set_aspect("equal", adjustable="datalim")
    right.set_xlabel("x (m, forward)")
    right.set_ylabel("y (m, left)")
    right.set_title("champions' trajectories, top view", fontsize=10)
    right.grid(alpha=0.3)
    if trajectories:
        right.legend(loc="best", fontsize=7)
    fig.suptitle(title)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    return path
