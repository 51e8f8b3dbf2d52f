"""The hand-written gaits really walk: the crab sideways, the lizard forward."""

from __future__ import annotations

import numpy as np
import pytest

from sim.config import ArenaConfig, RobotConfig, SimConfig
from sim.reference import GAITS, reference_targets
from sim.runner import run_episode
from sim.tasks import task_by_name

SIM = SimConfig()  # the full 10 s


@pytest.mark.parametrize(
    ("kind", "task", "axis"),
    [("crab", "crab-walk", 1), ("lizard", "lizard-walk", 0)],
)
def test_reference_gait_walks_toward_its_target(kind: str, task: str, axis: int) -> None:
    robot = RobotConfig(kind=kind)
    result = run_episode(
        reference_targets(kind, SIM), robot=robot, task=task_by_name(task), sim=SIM
    )
    assert result.ok and not result.flipped
    start, end = np.asarray(result.trajectory[0]), np.asarray(result.trajectory[-1])
    moved = end[1:3] - start[1:3]
    assert moved[axis] > 0.9  # m in 10 s: crab along +y (sideways), lizard along +x
    assert abs(moved[1 - axis]) < 0.6 * moved[axis]  # mostly in that direction
    assert result.distance > 0.9
    assert result.mean_height / robot.block_size == pytest.approx(1.0, abs=0.15)
    assert result.fitness < 3.0 - 0.7  # started 3 m away


def test_reference_gait_is_periodic_and_in_range() -> None:
    for kind, gait in GAITS.items():
        targets = reference_targets(kind, SIM)
        assert targets.shape == (SIM.steps, 12)
        per = int(round(gait.period / SIM.control_dt))
        assert np.allclose(targets[per:], targets[:-per], atol=1e-9)
        assert np.abs(targets).max() < 2.0


def test_unknown_reference_gait() -> None:
    with pytest.raises(KeyError, match="crab"):
        reference_targets("spider", SIM)


def test_walls_stop_nothing_when_removed() -> None:
    """Without walls the crab keeps going beyond the desk edge (1.5 m)."""
    robot = RobotConfig()
    result = run_episode(
        reference_targets("crab", SIM),
        robot=robot,
        task=task_by_name("crab-walk"),
        sim=SIM,
        arena=ArenaConfig(wall_height=0.0),
    )
    assert result.trajectory[-1][2] > 1.5
