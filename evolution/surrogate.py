"""A physics-free stand-in task: match a fixed gait's joint targets (for tests and benches).

The target is a known pair (three phase functions and a leg synchronisation), so both
populations have something to find: EA-f the shapes, EA-s the per-leg shifts and
directions. Fitness is the mean squared error of the pair's targets against it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
import numpy.typing as npt

from evolution.config import EvolutionConfig
from evolution.engine import Coevolution
from evolution.lisp import parse_tree
from evolution.records import GenerationReport, PairRequest
from evolution.targets import pair_targets, tree_targets

__all__ = [
    "SURROGATE_PHASES",
    "SURROGATE_PROGRAMS",
    "SURROGATE_REVERSED",
    "SurrogateRun",
    "run_surrogate",
    "surrogate_fitness",
    "surrogate_target",
]

# A crab-like cycle: the first segment lifts, the second swings, the third follows.
SURROGATE_PROGRAMS = (
    "(* 0.8 (sin x))",
    "(* 0.5 (cos x))",
    "(* 0.6 (sin (+ x 0.5)))",
)
# Diagonal legs in phase, the two sides half a cycle apart, right legs reversed; all four
# shifts are admissible in both representations (denominator 4 <= 11, k/1024).
SURROGATE_REVERSED = (False, True, False, True)
SURROGATE_PHASES = (0.0, 0.5, 0.5, 0.0)

FloatArray = npt.NDArray[np.float64]


@lru_cache(maxsize=16)
def surrogate_target(steps: int = 100, dt: float = 0.01, period: float = 1.0) -> FloatArray:
    """The [steps, 12] trajectory to match (read-only)."""
    trees = [parse_tree(p) for p in SURROGATE_PROGRAMS]
    target = tree_targets(
        trees, SURROGATE_REVERSED, SURROGATE_PHASES, steps=steps, dt=dt, period=period
    )
    target.setflags(write=False)
    return target


def surrogate_fitness(
    request: PairRequest, *, steps: int = 100, dt: float = 0.01, period: float = 1.0
) -> float:
    """Mean squared joint-angle error against the target, rad²; 0 is a perfect match."""
    targets = pair_targets(request.pair, steps=steps, dt=dt, period=period)
    return float(np.mean((targets - surrogate_target(steps, dt, period)) ** 2))


@dataclass
class SurrogateRun:
    """The engine after the run and one report per completed generation."""

    engine: Coevolution
    reports: list[GenerationReport] = field(default_factory=list)

    @property
    def best(self) -> list[float]:
        """The champion's fitness after each generation."""
        return [float(r.champion_fitness or 0.0) for r in self.reports]


def run_surrogate(
    config: EvolutionConfig,
    seed: int,
    generations: int | None = None,
    *,
    steps: int = 100,
    dt: float = 0.01,
    period: float = 1.0,
) -> SurrogateRun:
    """The full co-evolution on the surrogate task, ask/tell like the coordinator does."""
    if generations is not None:
        config = config.model_copy(update={"generations": generations})
    run = SurrogateRun(Coevolution(config, seed))
    while not run.engine.finished:
        requests = run.engine.ask()
        told = {r.id: surrogate_fitness(r, steps=steps, dt=dt, period=period) for r in requests}
        report = run.engine.tell(told)
        if report is not None:
            run.reports.append(report)
    return run
