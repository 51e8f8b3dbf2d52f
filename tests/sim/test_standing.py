"""Standing still for a whole default episode: height inside the band, nothing drifts."""

from __future__ import annotations

import numpy as np
import pytest

from sim.config import RobotConfig, SimConfig, TaskConfig
from sim.runner import run_episode
from sim.tasks import task_by_name
from tests.sim.conftest import rest_array


@pytest.mark.parametrize("kind", ["crab", "lizard"])
def test_rest_pose_stands_in_the_band_for_ten_seconds(kind: str) -> None:
    robot = RobotConfig(kind=kind)
    sim = SimConfig()  # the full 10 s
    task = task_by_name("crab-walk")
    result = run_episode(rest_array(robot, sim), robot=robot, task=task, sim=sim)
    assert result.ok and result.steps == sim.steps
    heights = np.asarray(result.trajectory)[:, 3] / robot.block_size
    assert heights.min() >= task.posture_low and heights.max() <= task.posture_high
    assert result.mean_height / robot.block_size == pytest.approx(1.0, abs=0.05)
    assert result.distance_straight < 0.005  # m in 10 s
    assert result.terms["posture"] == 0.0
    assert not result.flipped


def test_zero_angles_lie_flat_and_pay_the_posture_penalty() -> None:
    """Straight legs (all angles 0) cannot hold the body up: the posture band sees that."""
    robot = RobotConfig()
    sim = SimConfig(duration=3.0)
    task = TaskConfig(kind="walk", target=(0.0, 3.0, 0.0))
    result = run_episode(np.zeros((sim.steps, 12)), robot=robot, task=task, sim=sim)
    assert result.ok
    assert result.mean_height / robot.block_size < task.posture_low
    assert result.terms["posture"] > 0.5 * 3.0  # most of the episode outside the band
    assert result.distance_straight < 0.02


def test_inactive_legs_hold_the_rest_pose_whatever_their_columns_say() -> None:
    robot = RobotConfig()
    sim = SimConfig(duration=2.0)
    task = task_by_name("one-leg")  # only FL is active
    calm = rest_array(robot, sim)
    wild = calm.copy()
    wild[:, 3:] = np.random.default_rng(0).uniform(-1.5, 1.5, size=(sim.steps, 9))
    a = run_episode(calm, robot=robot, task=task, sim=sim)
    b = run_episode(wild, robot=robot, task=task, sim=sim)
    assert a.to_dict() | {"seconds": 0} == b.to_dict() | {"seconds": 0}
