"""Shared helpers of the sim tests: real PyBullet, short episodes."""

from __future__ import annotations

import numpy as np
import pytest

from sim.config import RobotConfig, SimConfig
from sim.robot import rest_targets


def rest_array(robot: RobotConfig, sim: SimConfig) -> np.ndarray:
    """The rest pose held for a whole episode."""
    return np.tile(rest_targets(robot), (sim.steps, 1))


@pytest.fixture
def crab() -> RobotConfig:
    return RobotConfig(kind="crab")


@pytest.fixture
def lizard() -> RobotConfig:
    return RobotConfig(kind="lizard")
