"""Hand-written periodic gaits that walk: proof that the model can, and a yardstick."""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from body.legs import JOINTS, LEGS, SEGMENTS
from sim.config import SimConfig

__all__ = ["GAITS", "SineGait", "reference_targets"]


@dataclass(frozen=True)
class SineGait:
    """Segment j of a leg follows offset_j + amplitude_j * sin(x_leg + phase_j).

    x_leg(t) = 2 pi frac(direction_leg * t / period + shift_leg) is the gait phase of
    docs/thesis.md, so a SineGait is exactly a program pair: three one-line programs and a sync
    genome (directions and shifts), e.g. segment j as (+ c (* a (sin (+ x p)))).
    """

    period: float
    offset: tuple[float, float, float]  # rad, left-leg sense (right legs mirror)
    amplitude: tuple[float, float, float]  # rad
    phase: tuple[float, float, float]  # rad
    shift: tuple[float, float, float, float]  # fraction of the period, legs FL FR BL BR
    direction: tuple[int, int, int, int]  # +1 forward in time, -1 reversed

    def targets(self, steps: int, dt: float) -> np.ndarray:
        t = np.arange(steps) * dt
        out = np.empty((steps, JOINTS))
        for leg in range(LEGS):
            x = 2.0 * math.pi * np.mod(self.direction[leg] * t / self.period + self.shift[leg], 1.0)
            for s in range(SEGMENTS):
                out[:, leg * SEGMENTS + s] = self.offset[s] + self.amplitude[s] * np.sin(
                    x + self.phase[s]
                )
        return out


GAITS: MappingProxyType[str, SineGait] = MappingProxyType(
    {
        "crab": SineGait(
            period=0.5,
            offset=(0.245, 0.003, -1.372),
            amplitude=(0.288, 0.817, 0.542),
            phase=(0.0, 1.205, 3.887),
            shift=(0.0, 0.75, 0.5, 0.75),
            direction=(1, 1, 1, 1),
        ),
        "lizard": SineGait(
            period=0.5,
            offset=(-0.365, -0.428, -1.255),
            amplitude=(0.509, 0.0, 0.531),
            phase=(0.0, 4.165, 2.484),
            shift=(0.0, 0.25, 0.75, 0.25),
            direction=(1, 1, 1, 1),
        ),
    }
)


def reference_targets(kind: str, sim_config: SimConfig) -> np.ndarray:
    """The reference gait of a creature ("crab" walks sideways to +y, "lizard" forward to +x)
    as a [steps, 12] target array for `sim_config`."""
    try:
        gait = GAITS[kind]
    except KeyError:
        raise KeyError(f"no reference gait for {kind!r}; known: {', '.join(GAITS)}") from None
    return gait.targets(sim_config.steps, sim_config.control_dt)
