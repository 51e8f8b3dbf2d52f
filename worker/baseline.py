"""Job function of the sine-gait baseline: raw parameters → target arrays → run_episode.

A parameter vector (already in physical units) is, per active joint of the task, an
amplitude, an offset and a phase, then one shared period:
joint j of an active leg follows offset_j + amplitude_j * sin(2 pi t / period + phase_j),
clipped to the hinge range. Inactive legs hold 0 (the sim keeps them at rest).
The payload mirrors worker.jobs.evaluate_batch: {"setup": {...}, "items": [{"id", "params"}]};
an item {"id", "reference": "crab" | "lizard"} runs the hand-written gait of sim.reference.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from evolution.targets import JOINT_LIMIT
from worker.jobs import _setup, episode_item, worker_id

__all__ = ["evaluate_sine_batch", "sine_parameter_count", "sine_targets"]

SEGMENTS = 3
LEGS = 4


def sine_parameter_count(active_legs: Sequence[int]) -> int:
    """3 numbers (amplitude, offset, phase) per active joint, plus the shared period."""
    return 3 * SEGMENTS * len(active_legs) + 1


def sine_targets(
    params: Sequence[float], active_legs: Sequence[int], *, steps: int, dt: float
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
    out = np.zeros((steps, LEGS * SEGMENTS), dtype=np.float64)
    joint = 0
    for leg in legs:
        for segment in range(SEGMENTS):
            amplitude, offset, phase = values[3 * joint : 3 * joint + 3]
            column = offset + amplitude * np.sin(2.0 * math.pi * t / period + phase)
            out[:, leg * SEGMENTS + segment] = np.clip(column, -JOINT_LIMIT, JOINT_LIMIT)
            joint += 1
    return out


def _evaluate(item: dict[str, Any], setup: Any) -> dict[str, Any]:
    _robot, _arena, task, sim, _gait = setup
    start = time.perf_counter()
    if item.get("reference"):
        from sim.reference import reference_targets

        targets = reference_targets(str(item["reference"]), sim)
    else:
        targets = sine_targets(item["params"], task.active_legs, steps=sim.steps, dt=sim.control_dt)
    return episode_item(item["id"], targets, setup, start)


def evaluate_sine_batch(payload: dict[str, Any]) -> dict[str, Any]:
    """Evaluate every parameter vector of the batch, each in its own fresh world."""
    setup = _setup(json.dumps(payload["setup"], sort_keys=True))
    start = time.perf_counter()
    results = [_evaluate(item, setup) for item in payload["items"]]
    return {"worker": worker_id(), "results": results, "seconds": time.perf_counter() - start}
