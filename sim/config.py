"""Configuration of the physics: robot, arena, task and simulation settings."""

from __future__ import annotations

import math
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from body.legs import LEGS

__all__ = [
    "ArenaConfig",
    "RobotConfig",
    "SimConfig",
    "TaskConfig",
]


class _Frozen(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class RobotConfig(_Frozen):
    """The 17-block creature of thesis section 2.3; every number is a default."""

    kind: Literal["crab", "lizard"] = "crab"
    block_size: float = Field(0.1254, gt=0.01, le=1.0, description="cube edge, m")
    body_mass: float = Field(1.0, gt=0, le=100, description="block body with wheels, kg")
    arm_mass: float = Field(0.2, ge=0, le=100, description="the movable arm, kg")
    torso_blocks: int = Field(5, ge=3, le=9, description="odd; the centre one is turned")
    torso_twist: float = Field(math.pi / 4, ge=-math.pi, le=math.pi, description="rad")
    joint_limit: float = Field(math.pi / 2, gt=0, le=math.pi, description="hinge range ±, rad")
    motor_force: float = Field(
        200.0, gt=0, le=10_000, description="leg motor max force (a hinge torque, N m)"
    )
    torso_motor_force: float = Field(
        50.0, ge=0, le=10_000, description="torso hold force; the real motor's 50 (thesis 2.2)"
    )
    max_joint_velocity: float = Field(
        10.0, gt=0, le=100, description="servo speed: targets move at most this, rad/s"
    )
    lateral_friction: float = Field(0.8, ge=0, le=5, description="of every block")
    spinning_friction: float = Field(0.0, ge=0, le=1, description="torsional, at contacts")
    joint_damping: float = Field(0.0, ge=0, le=100, description="passive, on every hinge")
    position_gain: float = Field(0.1, gt=0, le=1, description="PyBullet motor kp")
    velocity_gain: float = Field(1.0, ge=0, le=10, description="PyBullet motor kd")
    leg_inset: int = Field(0, ge=0, le=4, description="torso blocks from each end to a leg")
    rest_pose: tuple[float, float, float] = Field(
        (0.0, -math.pi / 6, -math.pi / 3),
        description="standing segment angles (left-leg sense) held by inactive legs, rad",
    )
    self_collision: Literal["legs", "all", "none"] = Field(
        "legs",
        description="which blocks of one creature collide: 'legs' = the outer two segments "
        "of each leg with the torso and with other legs (the first segment sits against "
        "the torso and would only rub on the cube corners); 'all'; 'none'",
    )
    spawn_clearance: float = Field(0.002, ge=0, le=0.5, description="m above the floor")

    @model_validator(mode="after")
    def _buildable(self) -> RobotConfig:
        if self.torso_blocks % 2 == 0:
            raise ValueError("torso_blocks must be odd: the turned block is the centre one")
        if self.leg_inset >= self.torso_blocks // 2:
            raise ValueError("leg_inset must leave front and back legs on distinct outer blocks")
        return self


class ArenaConfig(_Frozen):
    """A flat desk with four low walls (thesis section 6.3.1)."""

    half_size: float = Field(1.5, gt=0.2, le=50, description="desk half-width, m")
    wall_height: float = Field(0.04, ge=0, le=1, description="m; 0 removes the walls")
    wall_thickness: float = Field(0.05, gt=0, le=1, description="m")
    friction: float = Field(0.8, ge=0, le=5, description="of floor and walls")
    floor_half_size: float = Field(
        20.0, gt=1, le=1000, description="floor reach from the centre, m"
    )


class TaskConfig(_Frozen):
    """What the creature must do and how the fitness (a distance, lower is better) is made."""

    kind: Literal["reach", "touch", "walk"] = "walk"
    active_legs: tuple[int, ...] = Field((0, 1, 2, 3), min_length=1, max_length=4)
    # reach: leg tip to target; touch: tips of active_legs[0], [1] to each other above the body;
    # walk: centre torso block to target.
    target: tuple[float, float, float] = (0.0, 3.0, 0.0)
    frame: Literal["world", "body"] = "world"
    posture_low: float = Field(0.8, ge=0, le=10, description="band, in block heights")
    posture_high: float = Field(1.2, ge=0, le=10, description="band, in block heights")
    posture_weight: float = Field(1.0, ge=0, le=1000, description="0 disables the band")
    lateral_weight: float = Field(2.0, ge=0, le=1000, description="weight across the course")
    jump_time: float = Field(1.0, ge=0, le=60, description="s; 0 disables jump prevention")
    drift_weight: float = Field(0.0, ge=0, le=1000, description="penalty off the course")
    drift_tolerance: float = Field(0.3, ge=0, le=50, description="m before drift counts")

    @model_validator(mode="after")
    def _consistent(self) -> TaskConfig:
        legs = self.active_legs
        if any(not 0 <= leg < LEGS for leg in legs) or len(set(legs)) != len(legs):
            raise ValueError(f"active_legs must be distinct leg indices 0..3, got {legs}")
        if self.kind == "touch" and len(legs) < 2:
            raise ValueError("a touch task needs two active legs")
        if self.posture_low > self.posture_high:
            raise ValueError("posture_low must not exceed posture_high")
        return self


class SimConfig(_Frozen):
    """Time discretisation of an episode: control step, physics sub-steps, length."""

    control_dt: float = Field(0.01, gt=0.0005, le=0.1, description="s per control step")
    substeps: int = Field(5, ge=1, le=50, description="physics steps per control step")
    duration: float = Field(10.0, gt=0, le=600, description="s per episode")
    gravity: float = Field(-9.81, ge=-100, le=0, description="m/s^2 along z")
    trajectory_every: int = Field(10, ge=1, le=1000, description="control steps per sample")
    solver_iterations: int = Field(20, ge=1, le=500, description="constraint solver passes")
    check_every: int = Field(10, ge=1, le=1000, description="control steps per stability check")
    max_speed: float = Field(
        20.0, gt=0, le=1e4, description="m/s of the centre block; faster is unstable"
    )
    unstable_fitness: float = Field(
        1.0e6, gt=0, le=1e12, description="fitness of an unstable episode"
    )

    @property
    def steps(self) -> int:
        return int(round(self.duration / self.control_dt))
