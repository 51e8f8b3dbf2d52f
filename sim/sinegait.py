"""A sine gait from raw parameters: the joint-target arrays of the CMA-ES baseline.

A parameter vector (already in physical units) is, per active joint of the task, an
amplitude, an offset and a phase, then one shared period: joint j of an active leg follows
offset_j + amplitude_j * sin(2 pi t / period + phase_j), clipped to the hinge range.
Inactive legs hold 0 (the sim keeps them at rest). Pure numpy, so the baselines can size
their search space without importing pybullet.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from body.legs import JOINTS, SEGMENTS

__all__ = ["sine_parameter_count", "sine_targets"]


def sine_parameter_count(active_legs: Sequence[int]) -> int:
    """3 numbers (amplitude, offset, phase) per active joint, plus the shared period."""
    return 3 * SEGMENTS * len(active_legs) + 1


def sine_targets(
    params: Sequence[float],
    active_legs: Sequence[int],
    *,
    steps: int,
    dt: float,
    joint_limit: float = math.pi / 2,
) -> npt.NDArray[np.float64]:
    """The [steps, 12] target array of one parameter vector (see the module docstring)."""
    legs = sorted({int(leg) for leg in active_legs})
    values = np.asarray(params, dtype=np.float64)
    if values.shape != (sine_parameter_count(legs),):
        raise ValueError(
            f"expected {sine_parameter_count(legs)} parameters for legs {legs}, got {values.size}"
        )
    period = float(values[-1])
    if not math.isfinite(period) or period <= 0:
        raise ValueError(f"the period must be positive, got {period}")
    t = np.arange(steps, dtype=np.float64) * dt
    out = np.zeros((steps, JOINTS), dtype=np.float64)
    joint = 0
    for leg in legs:
        for segment in range(SEGMENTS):
            amplitude, offset, phase = values[3 * joint : 3 * joint + 3]
            column = offset + amplitude * np.sin(2.0 * math.pi * t / period + phase)
            out[:, leg * SEGMENTS + segment] = np.clip(column, -joint_limit, joint_limit)
            joint += 1
    return out
