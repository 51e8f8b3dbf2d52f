"""Target arrays are checked before any physics runs."""

from __future__ import annotations

import numpy as np
import pytest

from sim.config import RobotConfig, SimConfig, TaskConfig
from sim.exceptions import TargetsError
from sim.runner import run_episode, servo_targets, validate_targets

SIM = SimConfig(duration=0.5)


@pytest.mark.parametrize(
    ("targets", "words"),
    [
        (np.zeros((SIM.steps, 11)), "shape"),
        (np.zeros((SIM.steps + 1, 12)), "shape"),
        (np.zeros(12), "shape"),
        ([["a"] * 12] * SIM.steps, "numeric"),
        (np.full((SIM.steps, 12), np.nan), "non-finite"),
        (np.where(np.eye(SIM.steps, 12) > 0, np.inf, 0.0), "non-finite"),
    ],
)
def test_bad_targets_raise_targets_error(targets: object, words: str) -> None:
    with pytest.raises(TargetsError, match=words):
        run_episode(targets, robot=RobotConfig(), task=TaskConfig(), sim=SIM)


def test_targets_error_is_a_value_error() -> None:
    with pytest.raises(ValueError):
        validate_targets(np.zeros((3, 3)), SIM)


def test_servo_targets_clip_and_limit_speed() -> None:
    robot = RobotConfig(joint_limit=1.0, max_joint_velocity=10.0)
    sim = SimConfig(duration=0.5)
    wanted = np.full((sim.steps, 12), 5.0)
    out = servo_targets(wanted, np.zeros(12), robot, sim)
    assert out.max() == pytest.approx(1.0)  # clipped to the hinge range
    assert np.diff(out[:, 0]).max() <= 10.0 * sim.control_dt + 1e-12
    assert out[0, 0] == pytest.approx(0.1)  # one step from the start pose


@pytest.mark.parametrize(
    "fields",
    [
        {"active_legs": (4,)},
        {"active_legs": (0, 0)},
        {"kind": "touch", "active_legs": (0,)},
        {"posture_low": 1.3, "posture_high": 1.2},
    ],
)
def test_inconsistent_tasks_are_refused(fields: dict) -> None:
    from pydantic import ValidationError

    with pytest.raises(ValidationError):
        TaskConfig(**fields)
