"""Unstable physics ends an episode as a result ("unstable"), never as an exception."""

from __future__ import annotations

import json
import math

import numpy as np
import pybullet as p

from sim.config import RobotConfig, SimConfig, TaskConfig
from sim.runner import Episode, run_episode


def _bang_bang(sim: SimConfig) -> np.ndarray:
    t = np.arange(sim.steps)[:, None] * sim.control_dt
    return 1.5 * np.sign(np.sin(2 * math.pi * 3 * t + np.arange(12)[None, :]))


def _check_unstable(result, sim: SimConfig, *, early: bool = True) -> None:
    assert result.status == "unstable"
    assert result.reason
    assert result.fitness == sim.unstable_fitness
    assert result.terms["unstable"] == sim.unstable_fitness
    if early:
        assert result.steps < sim.steps
    json.dumps(result.to_dict(), allow_nan=False)


def test_absurd_motors_on_feather_blocks_explode() -> None:
    robot = RobotConfig(
        motor_force=10_000, position_gain=1.0, max_joint_velocity=100, body_mass=0.01, arm_mass=0.0
    )
    sim = SimConfig(control_dt=0.05, substeps=1, duration=5.0, solver_iterations=1)
    result = run_episode(_bang_bang(sim), robot=robot, task=TaskConfig(), sim=sim)
    _check_unstable(result, sim)


def test_tiny_blocks_with_huge_steps_fall_through_the_floor() -> None:
    robot = RobotConfig(
        motor_force=10_000,
        position_gain=1.0,
        max_joint_velocity=100,
        block_size=0.02,
        body_mass=0.01,
        arm_mass=0.0,
    )
    sim = SimConfig(control_dt=0.1, substeps=1, duration=5.0, check_every=1)
    result = run_episode(_bang_bang(sim), robot=robot, task=TaskConfig(), sim=sim)
    _check_unstable(result, sim, early=False)
    assert "floor" in (result.reason or "") or "m/s" in (result.reason or "")


def test_nan_state_is_caught() -> None:
    sim = SimConfig(duration=1.0)
    robot = RobotConfig()
    targets = np.zeros((sim.steps, 12))
    with Episode(targets, robot=robot, task=TaskConfig(), sim=sim) as ep:
        for _ in range(5):
            ep.step()
        p.resetBaseVelocity(ep.body, [math.nan, 0.0, 0.0], physicsClientId=ep.client)
        result = ep.run()
    _check_unstable(result, sim)
    assert all(math.isfinite(v) for row in result.trajectory for v in row)
