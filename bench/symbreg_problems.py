"""Symbolic-regression problems and the one error and hits measure both GP engines are scored by."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

__all__ = [
    "ERROR_CAP",
    "HIT_TOLERANCE",
    "PROBLEMS",
    "Problem",
    "Score",
    "Tracker",
    "score",
]

FloatArray = npt.NDArray[np.float64]

# Koza (1992) 10.2: a fitness case is a hit when the absolute error is below 0.01.
HIT_TOLERANCE = 0.01
# A program whose error is not finite (inf or nan somewhere) gets this error: the engine's
# tell takes finite numbers only, and both engines must rank such programs alike (last).
ERROR_CAP = 1e12


@dataclass(frozen=True)
class Problem:
    name: str
    formula: str
    points: FloatArray
    target: FloatArray
    source: str


def _problem(
    name: str, formula: str, f: Callable[[FloatArray], FloatArray], x: FloatArray, source: str
) -> Problem:
    return Problem(name, formula, x, f(x), source)


# DEAP's examples/gp/symbreg.py samples x/10 for x in range(-10, 10): 20 points in [-1, 0.9].
_GRID = np.arange(-10, 10, dtype=np.float64) / 10.0

PROBLEMS: dict[str, Problem] = {
    p.name: p
    for p in (
        _problem(
            "quartic",
            "x^4 + x^3 + x^2 + x",
            lambda x: x**4 + x**3 + x**2 + x,
            _GRID,
            "Koza 1992 10.2; DEAP examples/gp/symbreg.py (20 points x/10, x in -10..9)",
        ),
        _problem(
            "sextic",
            "x^6 - 2x^4 + x^2",
            lambda x: x**6 - 2 * x**4 + x**2,
            _GRID,
            "Koza 1994 (GP II); the same 20 points",
        ),
        _problem(
            "nguyen7",
            "log(x + 1) + log(x^2 + 1)",
            lambda x: np.log(x + 1) + np.log(x**2 + 1),
            np.linspace(0.0, 2.0, 20),
            "Uy et al. 2011 (Nguyen-7) on 20 evenly spaced points in [0, 2]",
        ),
    )
}


@dataclass(frozen=True)
class Score:
    error: float  # mean absolute error over the points, ERROR_CAP if not finite
    hits: int


def score(values: npt.ArrayLike, problem: Problem) -> Score:
    """Mean absolute error and Koza's hits of a program's values at the problem's points."""
    v = np.broadcast_to(np.asarray(values, dtype=np.float64), problem.target.shape)
    with np.errstate(all="ignore"):
        deviation = np.abs(v - problem.target)
        error = float(np.mean(deviation))
    hits = int(np.count_nonzero(deviation < HIT_TOLERANCE))  # nan is never a hit
    if not np.isfinite(error) or error > ERROR_CAP:
        error = ERROR_CAP
    return Score(error, hits)


class Tracker:
    """What a run found: its best error and its most hits over every program it evaluated."""

    def __init__(self, problem: Problem) -> None:
        self.problem = problem
        self.best_error = float("inf")
        self.best_program = ""
        self.best_size = 0
        self.max_hits = 0
        self.first_success: int | None = None  # generation of the first all-hits program
        self.evaluations = 0

    def record(self, s: Score, program: str, size: int, generation: int) -> None:
        self.evaluations += 1
        if s.error < self.best_error:
            self.best_error, self.best_program, self.best_size = s.error, program, size
        self.max_hits = max(self.max_hits, s.hits)
        if s.hits == len(self.problem.points) and self.first_success is None:
            self.first_success = generation

    @property
    def success(self) -> bool:
        return self.max_hits == len(self.problem.points)
