"""Fitness of an episode from its sampled states (thesis 7.1.3.1), vectorised."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.config import RobotConfig, SimConfig, TaskConfig

__all__ = ["Score", "TERMS", "quat_rotate", "score", "world_target"]

# Every term is in metres and the fitness is their sum, so a report can show what each cost.
TERMS: tuple[str, ...] = ("distance", "lateral", "posture", "drift", "unstable")


@dataclass(frozen=True)
class Score:
    """What the fitness is made of, plus the distances a person wants to see."""

    fitness: float
    terms: dict[str, float]
    best_step: int
    jump_shift: float  # how far the target moved under jump prevention, m
    covered_along: float  # centre block, start to end, along the walking direction, m
    covered_straight: float  # centre block, start to end, straight line in the plane, m
    direction: tuple[float, float]  # unit walking direction in the floor plane


def quat_rotate(quats: np.ndarray, vectors: np.ndarray) -> np.ndarray:
    """Rotate vectors [..., 3] by unit quaternions [..., 4] (x, y, z, w), vectorised."""
    q = quats[..., :3]
    w = quats[..., 3:4]
    t = 2.0 * np.cross(q, vectors)
    return vectors + w * t + np.cross(q, t)


def world_target(task: TaskConfig, base_pos: np.ndarray, base_orn: np.ndarray) -> np.ndarray:
    """The target in world coordinates, per sample [n, 3].

    "world" is the target as given. "body" is relative to the initial centre pose, except for
    `touch`, whose meeting point rides with the current body at every sample.
    """
    target = np.asarray(task.target, dtype=float)
    n = len(base_pos)
    if task.frame == "world":
        return np.broadcast_to(target, (n, 3))
    if task.kind == "touch":
        riding: np.ndarray = base_pos + quat_rotate(base_orn, np.broadcast_to(target, (n, 3)))
        return riding
    start = base_pos[0] + quat_rotate(base_orn[0], target)
    return np.broadcast_to(start, (n, 3))


def score(
    task: TaskConfig,
    robot: RobotConfig,
    sim: SimConfig,
    base_pos: np.ndarray,
    base_orn: np.ndarray,
    tips: np.ndarray | None,
) -> Score:
    """Score sampled states (one row per control step, row 0 the start; all finite).

    Fitness is the shortest modified distance over the episode (lower is better).
    """
    targets = world_target(task, base_pos, base_orn)
    start = base_pos[0]
    initial = float(np.linalg.norm((targets[0] - start)[:2]))
    plane = targets[0, :2] - start[:2]
    direction = plane / initial if initial > 1e-9 else np.array([1.0, 0.0])
    across = np.array([-direction[1], direction[0]])
    moved = base_pos[-1, :2] - start[:2]
    terms = dict.fromkeys(TERMS, 0.0)
    jump_shift = 0.0

    if task.kind == "walk":
        # Jump prevention: at jump_time the displacement so far is added to the target, so
        # the distance won by a first lunge or fall is lost (thesis 7.1.3.1). Samples
        # before that time cannot be better than the start.
        k0 = min(int(round(task.jump_time / sim.control_dt)), len(base_pos) - 1)
        shift = base_pos[k0, :2] - start[:2]
        jump_shift = float(np.linalg.norm(shift))
        rest = targets[k0:, :2] + shift - base_pos[k0:, :2]
        along_d = rest @ direction
        across_d = rest @ across
        plain = np.hypot(along_d, across_d)
        # Walking direction: the component across the course is weighted (thesis 7.1.3.1).
        weighted = np.hypot(along_d, task.lateral_weight * across_d)
        best = int(np.argmin(weighted))
        terms["distance"] = float(plain[best])
        terms["lateral"] = float(weighted[best] - plain[best])
        best_step = k0 + best
        if task.drift_weight > 0:
            off_course = np.abs((base_pos[:, :2] - start[:2]) @ across)
            excess = max(float(off_course.max()) - task.drift_tolerance, 0.0)
            terms["drift"] = task.drift_weight * excess
    else:
        if tips is None:
            raise ValueError(f"a {task.kind} task needs leg tip positions")
        if task.kind == "reach":
            d = np.linalg.norm(tips[:, 0] - targets, axis=1)
        else:
            # Both tips at the meeting point means they touch there.
            d = 0.5 * (
                np.linalg.norm(tips[:, 0] - targets, axis=1)
                + np.linalg.norm(tips[:, 1] - targets, axis=1)
            )
        best_step = int(np.argmin(d))
        terms["distance"] = float(d[best_step])
        initial = float(d[0])

    if task.posture_weight > 0:
        # Posture: a penalty for the share of the episode the centre block spends outside
        # the height band, scaled by the initial distance so that dragging the body all the
        # way costs as much as not moving (thesis 7.1.3.1, band of section 7.2.3.1).
        height = base_pos[1:, 2] / robot.block_size
        outside = (height < task.posture_low) | (height > task.posture_high)
        share = float(outside.mean()) if len(outside) else 0.0
        terms["posture"] = task.posture_weight * initial * share

    fitness = float(sum(terms.values()))
    return Score(
        fitness=fitness,
        terms=terms,
        best_step=best_step,
        jump_shift=jump_shift,
        covered_along=float(moved @ direction),
        covered_straight=float(np.linalg.norm(moved)),
        direction=(float(direction[0]), float(direction[1])),
    )
