"""What the motors are told and how time steps: target checks, servo limits, stepping."""

from __future__ import annotations

import numpy as np
import pybullet as p

from body.legs import JOINTS
from sim.config import RobotConfig, SimConfig
from sim.exceptions import TargetsError

__all__ = ["configure_world", "servo_targets", "validate_targets"]


def validate_targets(targets: object, sim: SimConfig) -> np.ndarray:
    """A float64 copy of a [steps, 12] array of finite joint angles, or TargetsError."""
    try:
        array = np.array(targets, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TargetsError(f"targets are not a numeric array: {exc}") from None
    expected = (sim.steps, JOINTS)
    if array.shape != expected:
        raise TargetsError(
            f"targets have shape {array.shape}, expected {expected} "
            f"(steps = duration / control_dt, one column per leg segment)"
        )
    bad = ~np.isfinite(array)
    if bad.any():
        step, column = (int(i) for i in np.argwhere(bad)[0])
        raise TargetsError(
            f"targets hold {int(bad.sum())} non-finite values (first at step {step}, "
            f"column {column}: {array[step, column]})"
        )
    return array


def servo_targets(
    targets: np.ndarray, start: np.ndarray, robot: RobotConfig, sim: SimConfig
) -> np.ndarray:
    """What the motors are told each step: targets clipped to the hinge range, then moved
    from the start pose at most max_joint_velocity * control_dt per step, as a servo would.
    """
    clipped = np.clip(targets, -robot.joint_limit, robot.joint_limit)
    most = robot.max_joint_velocity * sim.control_dt
    out: np.ndarray = np.empty_like(clipped)
    current = np.asarray(start, dtype=np.float64).copy()
    for k, row in enumerate(clipped):
        current += np.clip(row - current, -most, most)
        out[k] = current
    return out


def configure_world(client: int, sim: SimConfig) -> None:
    """Gravity and time stepping of a fresh client.

    One stepSimulation per control step runs `substeps` internal steps (numSubSteps): the
    same physics as calling stepSimulation `substeps` times at control_dt / substeps, for
    one Python call instead of five. PyBullet caps a motor's impulse per internal step at
    force * control_dt, so the runner divides motor forces by `substeps` to keep them true.
    """
    p.setGravity(0.0, 0.0, sim.gravity, physicsClientId=client)
    p.setPhysicsEngineParameter(
        fixedTimeStep=sim.control_dt,
        numSubSteps=sim.substeps,
        numSolverIterations=sim.solver_iterations,
        deterministicOverlappingPairs=1,
        physicsClientId=client,
    )
