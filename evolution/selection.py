"""Tournament selection, plain and proportional (bloat control), vectorised over a population."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

__all__ = ["ranks", "select_proportional_tournament", "select_tournament"]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


def ranks(*keys: npt.ArrayLike) -> IntArray:
    """0 for the best: ordered by the first key, ties by the next, then by index (lower wins).

    Ranks turn every comparison into one integer argmin with no tie left to chance.
    """
    columns = [np.asarray(k) for k in keys]
    n = len(columns[0])
    order = np.lexsort((np.arange(n), *reversed(columns)))
    result = np.empty(n, dtype=np.int64)
    result[order] = np.arange(n)
    return result


def select_tournament(rng: np.random.Generator, rank: npt.ArrayLike, k: int, n: int) -> IntArray:
    """n winners of tournaments of k drawn with replacement; lower rank (or fitness) wins.

    Thesis 5.1.4 (k = 7 for EA-f) and 5.2.3 (k = 3 for EA-s).
    """
    keys = np.asarray(rank)
    contestants = rng.integers(0, len(keys), size=(n, k))
    winners = np.argmin(keys[contestants], axis=1)
    chosen: IntArray = contestants[np.arange(n), winners].astype(np.int64)
    return chosen


def select_proportional_tournament(
    rng: np.random.Generator,
    fitness: npt.ArrayLike,
    sizes: npt.ArrayLike,
    k: int,
    r: float,
    n: int,
) -> IntArray:
    """Proportional tournament (Luke & Panait 2002; thesis 5.1.6).

    With probability r a tournament is decided on fitness (lower wins, ties to the smaller
    tree), otherwise on size (smaller wins, ties to the fitter). r = 1 is plain tournament.
    """
    fit = np.asarray(fitness, dtype=np.float64)
    size = np.asarray(sizes, dtype=np.int64)
    on_fitness = ranks(fit, size)
    on_size = ranks(size, fit)
    contestants = rng.integers(0, len(fit), size=(n, k))
    by_fitness = rng.random(n) < r
    keys = np.where(by_fitness[:, None], on_fitness[contestants], on_size[contestants])
    winners = np.argmin(keys, axis=1)
    chosen: IntArray = contestants[np.arange(n), winners].astype(np.int64)
    return chosen
