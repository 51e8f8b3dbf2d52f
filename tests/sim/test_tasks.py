"""The reach and touch presets can be solved by a pose the hinges allow."""

from __future__ import annotations

import numpy as np

from sim.config import RobotConfig, SimConfig
from sim.runner import run_episode
from sim.tasks import task_by_name
from tests.sim.conftest import rest_array

# Both front legs folded up and inward: worked out by hand so that the outer faces of the two
# last segments meet at the two-legs target, 1.5 blocks above the front torso block.
TOUCH_POSE = (1.232, 1.319, 0.590)


def test_two_front_legs_touch_above_the_body() -> None:
    robot = RobotConfig()
    sim = SimConfig(duration=2.0)
    targets = rest_array(robot, sim)
    targets[:, 0:3] = TOUCH_POSE
    targets[:, 3:6] = TOUCH_POSE  # the same angles: the mirrored motion
    result = run_episode(targets, robot=robot, task=task_by_name("two-legs"), sim=sim)
    assert result.ok
    assert result.fitness < 0.02  # m, mean distance of the two tips to the meeting point
    rest = run_episode(rest_array(robot, sim), robot=robot, task=task_by_name("two-legs"), sim=sim)
    assert rest.fitness > 10 * result.fitness


def test_one_leg_reaches_toward_its_point() -> None:
    robot = RobotConfig()
    sim = SimConfig(duration=2.0)
    task = task_by_name("one-leg")
    still = run_episode(rest_array(robot, sim), robot=robot, task=task, sim=sim)
    # Sweep the front-left leg up through its range: somewhere on the way it passes near.
    sweep = rest_array(robot, sim)
    ramp = np.linspace(0.0, 1.0, sim.steps)
    sweep[:, 0] = 0.9 * ramp
    sweep[:, 1] = -0.5 + 1.5 * ramp
    sweep[:, 2] = -1.0 + 1.0 * ramp
    moving = run_episode(sweep, robot=robot, task=task, sim=sim)
    assert moving.fitness < 0.5 * still.fitness
    assert len(moving.tip_trajectory[0]) == 4  # t and one tip
