"""What one episode returns: plain, frozen, JSON-able."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

__all__ = ["EpisodeResult", "Recording"]


@dataclass(frozen=True)
class Recording:
    """Every block's state per control step, for replay and rendering (not sent as JSON).

    `base` is [steps + 1, 7] (position, quaternion x y z w) of the centre block, `joints`
    [steps + 1, joints] the hinge angles, `blocks` [steps + 1, 17, 7] each block's pose.
    """

    dt: float
    base: np.ndarray
    joints: np.ndarray
    blocks: np.ndarray


@dataclass(frozen=True)
class EpisodeResult:
    """The measurements of one episode; fitness is finite and lower is better."""

    status: str  # "ok" or "unstable"
    fitness: float
    terms: dict[str, float]
    distance: float  # centre block, start to end, along the walking direction, m
    distance_straight: float  # centre block, start to end, straight line on the floor, m
    trajectory: list[list[float]]  # [t, x, y, z] of the centre block, sampled
    tip_trajectory: list[list[float]]  # [t, x, y, z per active tip] (reach, touch), sampled
    mean_height: float  # centre block, m
    flipped: bool  # the centre block ended upside down
    steps: int  # control steps run
    seconds: float  # wall time
    reason: str | None = None  # why an episode is unstable
    task: str = "walk"
    robot: str = "crab"
    best_time: float = 0.0  # s, when the best (shortest) distance was reached
    jump_shift: float = 0.0  # m, the target shift of jump prevention
    recording: Recording | None = field(default=None, compare=False, repr=False)

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def to_dict(self) -> dict[str, Any]:
        """Plain floats, ints, strings and lists only: json.dumps(strict) accepts it."""
        out: dict[str, Any] = {}
        for f in fields(self):
            if f.name == "recording":
                continue
            out[f.name] = _plain(getattr(self, f.name))
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> EpisodeResult:
        names = {f.name for f in fields(cls)} - {"recording"}
        unknown = set(data) - names
        if unknown:
            raise ValueError(f"unknown EpisodeResult fields: {sorted(unknown)}")
        values = dict(data)
        values["terms"] = {str(k): float(v) for k, v in values["terms"].items()}
        for name in ("fitness", "distance", "distance_straight", "mean_height", "seconds"):
            values[name] = float(values[name])
        values["trajectory"] = [[float(x) for x in row] for row in values["trajectory"]]
        values["tip_trajectory"] = [[float(x) for x in row] for row in values["tip_trajectory"]]
        return cls(**values)


def _plain(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple | np.ndarray):
        return [_plain(v) for v in value]
    if isinstance(value, bool | np.bool_):
        return bool(value)
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        v = float(value)
        return v if math.isfinite(v) else 0.0
    return value
