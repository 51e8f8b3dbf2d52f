"""The dragging ablation's factors: which settings, at which levels, in which experiments."""

from __future__ import annotations

from dataclasses import dataclass

from gaitlab.app.reproduction.plan import MAX_JOINT_VELOCITY

__all__ = ["FACTORS", "Factor"]


@dataclass(frozen=True)
class Factor:
    """One factor of the dragging ablation: a setting and the experiments at its levels."""

    name: str
    setting: str  # the override path whose value labels each level
    keys: tuple[str, ...]  # one experiment per level, the first the baseline level
    note: str = ""


# Without the posture penalty the crab should drag its body (thesis 7.2.3.1); these are the
# candidate reasons it does not here.
FACTORS: tuple[Factor, ...] = (
    Factor(
        "torso motor force",
        "robot.torso_motor_force",
        ("crab-walk-no-posture", "crab-walk-no-posture-torso-200"),
    ),
    Factor(
        "servo speed cap",
        "robot.max_joint_velocity",
        ("crab-walk-no-posture", "crab-walk-no-posture-no-speed-cap"),
        f"off = {MAX_JOINT_VELOCITY:g} rad/s, the largest value the config allows",
    ),
    Factor(
        "posture weight",
        "task.posture_weight",
        ("crab-walk-no-posture", "crab-walk-posture-0.25", "crab-walk", "crab-walk-posture-4"),
    ),
)
