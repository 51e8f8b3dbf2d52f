"""What the champion's top view draws besides the path: the run's episode length, its
arena's walls and its walk target, from the run's config and by the same rule as
`gaitlab eval --plot` (sim.recording.plot_episode), so the page and the figure agree."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from api.schemas_pairs import ArenaOut

__all__ = ["top_view"]


def top_view(config: Mapping[str, Any], start: Sequence[float]) -> dict[str, Any]:
    """`episode_seconds`, `arena` and `target` ([x, y] of a walk task, else None) of a run
    whose centre block started at `start` ([t, x, y, z], the trajectory's first point)."""
    from core.config import ExperimentConfig
    from sim.fitness import world_target  # numpy only: no physics is loaded

    experiment = ExperimentConfig.model_validate(config)
    arena, task = experiment.arena, experiment.task
    target = None
    if task.kind == "walk":
        # As plot_episode: a body-frame target is placed from the start, unrotated.
        base = np.zeros((1, 3))
        base[0, :2] = start[1:3]
        identity = np.array([[0.0, 0.0, 0.0, 1.0]])
        target = [float(v) for v in world_target(task, base, identity)[0, :2]]
    return {
        "episode_seconds": float(experiment.sim.duration),
        "arena": ArenaOut(
            half_size=arena.half_size,
            wall_height=arena.wall_height,
            wall_thickness=arena.wall_thickness,
        ),
        "target": target,
    }
