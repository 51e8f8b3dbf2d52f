"""The leg tips of one-leg and two-legs champions: measured again in a real episode from the
stored champion pair, and drawn as the thesis draws them (thesis 7.2.1-7.2.2, Figs 7.2, 7.4)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from gaitlab.app.report import new_figure

__all__ = ["LIMB_TASKS", "draw_tips", "is_limb", "measure_tips", "tip_distances"]

# The tasks scored on leg tips, not on the centre block (sim.fitness.score).
LIMB_TASKS = ("reach", "touch")


def measure_tips(source: Mapping[str, Any]) -> dict[str, Any] | None:
    """Run the champion of a figure source (figures/KEY/runs.json) once more and return its
    leg tips and target per sample: {"legs", "points" ([t, x, y, z per tip]), "target"
    ([t, x, y, z]), "fitness", "status"}; None for a walk or a run without a champion.

    The episode is deterministic, so its fitness is the champion's stored one; the figure
    shows both, so a difference would be seen."""
    from types import SimpleNamespace

    from core.config import ExperimentConfig
    from core.records import EvaluationSetup
    from evolution.records import Pair
    from sim.fitness import world_target
    from sim.runner import run_episode

    champion = source.get("champion")
    config = ExperimentConfig.model_validate(source["config"])
    if champion is None or config.task.kind not in LIMB_TASKS:
        return None
    pair = Pair.from_champion(SimpleNamespace(**champion))
    targets = EvaluationSetup.from_config(config).targets(pair)
    result = run_episode(
        targets,
        robot=config.robot,
        task=config.task,
        sim=config.sim,
        arena=config.arena,
        record=True,
    )
    assert result.recording is not None
    base = result.recording.base
    goal = world_target(config.task, base[:, :3], base[:, 3:])
    dt = config.sim.control_dt
    rows = result.tip_trajectory
    legs = config.task.active_legs[: 2 if config.task.kind == "touch" else 1]
    at = [min(int(round(row[0] / dt)), len(goal) - 1) for row in rows]
    return {
        "legs": list(legs),
        "points": [[float(v) for v in row] for row in rows],
        "target": [[float(rows[k][0]), *(float(v) for v in goal[i])] for k, i in enumerate(at)],
        "fitness": float(result.fitness),
        "stored_fitness": float(champion["fitness"]),
        "status": result.status,
    }


def tip_distances(tips: Mapping[str, Any]) -> list[float]:
    """Per sample, the distance the task scores: the tip's to the target (reach), the mean of
    the two tips' (touch: both at the meeting point means they touch)."""
    out = []
    for row, goal in zip(tips["points"], tips["target"], strict=True):
        per_tip = [
            math.dist(row[1 + 3 * i : 4 + 3 * i], goal[1:]) for i in range(len(tips["legs"]))
        ]
        out.append(sum(per_tip) / len(per_tip))
    return out


def draw_tips(run: Mapping[str, Any], tips: Mapping[str, Any], path: Path) -> Path:
    """Top and front view of each leg tip's path with the target, and the scored distance
    over time with its minimum."""
    fig = new_figure(14, 4.6)
    top, front, dist = fig.subplots(1, 3)
    points, goal = tips["points"], tips["target"]
    colours = ("tab:red", "tab:blue")
    for i, leg in enumerate(tips["legs"]):
        xs = [p[1 + 3 * i] for p in points]
        ys = [p[2 + 3 * i] for p in points]
        zs = [p[3 + 3 * i] for p in points]
        label = f"tip of leg {leg}"
        top.plot(xs, ys, color=colours[i % 2], lw=1.2, label=label)
        front.plot(ys, zs, color=colours[i % 2], lw=1.2, label=label)
    gx, gy, gz = ([g[k] for g in goal] for k in (1, 2, 3))
    moving = max(gx) - min(gx) + max(gy) - min(gy) + max(gz) - min(gz) > 1e-6
    style: dict[str, Any] = {"color": "black", "label": "target"}
    if moving:  # touch: the meeting point rides with the body
        top.plot(gx, gy, ls=":", **style)
        front.plot(gy, gz, ls=":", **style)
    else:
        top.plot(gx[0], gy[0], "x", ms=10, **style)
        front.plot(gy[0], gz[0], "x", ms=10, **style)
    for ax, (xl, yl), title in (
        (top, ("x (m, forward)", "y (m, left)"), "leg tips, top view"),
        (front, ("y (m, left)", "z (m, up)"), "leg tips, front view"),
    ):
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel(xl)
        ax.set_ylabel(yl)
        ax.set_title(title)
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    d = tip_distances(tips)
    t = [p[0] for p in points]
    best = min(range(len(d)), key=d.__getitem__)
    dist.plot(t, d, color="black")
    # The fitness is the minimum over every control step; the samples are coarser.
    dist.plot(t[best], d[best], "o", color="tab:red", label=f"closest sample: {d[best]:.4f} m")
    dist.set_xlabel("time (s)")
    dist.set_ylabel("tip to target (m)" if len(tips["legs"]) == 1 else "tips to target, mean (m)")
    dist.set_title("the distance the task scores")
    dist.grid(alpha=0.3)
    dist.legend(loc="best", fontsize=8)
    fig.suptitle(
        f"run {run['id']}: champion's leg tips, measured again (fitness {tips['fitness']:.4f}; "
        f"stored {tips['stored_fitness']:.4f})"
    )
    fig.savefig(path)
    return path


def is_limb(source: Mapping[str, Any]) -> bool:
    """Whether a figure source's run is of a task scored on leg tips (its config's task)."""
    return ((source.get("config") or {}).get("task") or {}).get("kind") in LIMB_TASKS
