"""The EA-f → EA-s links and the fitness of EA-s individuals they imply (thesis 5.3)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from evolution.selection import ranks

__all__ = ["SyncStanding", "sync_standing"]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


class SyncStanding:
    """Fitness, link counts and rank of every EA-s individual, for one moment of the run.

    Thesis 5.3.3: linked once → that pair's fitness; linked several times → the best of
    them; not linked → the best value it ever achieved plus a penalty. Orphans rank behind
    every linked individual whatever the penalty (thesis 5.3.3: they 'always loose'), so the
    penalty only orders orphans among themselves in reports. A never-evaluated orphan has
    fitness +inf. Ties rank the older (lower slot) individual first, so on a tie the
    newcomer is the one replaced.
    """

    __slots__ = ("fitness", "linked", "rank")

    def __init__(self, fitness: FloatArray, linked: IntArray, rank: IntArray) -> None:
        self.fitness = fitness
        self.linked = linked
        self.rank = rank

    @property
    def best(self) -> int:
        return int(np.argmin(self.rank))

    @property
    def worst(self) -> int:
        return int(np.argmax(self.rank))


def sync_standing(
    link_slots: Sequence[int] | IntArray,
    program_fitness: Sequence[float | None] | FloatArray,
    remembered: Sequence[float | None] | FloatArray,
    penalty: float,
) -> SyncStanding:
    """link_slots[i]: the EA-s slot EA-f individual i links to; None/nan = not yet known."""
    remembered_arr = np.array([np.inf if r is None else r for r in remembered], dtype=np.float64)
    remembered_arr = np.where(np.isnan(remembered_arr), np.inf, remembered_arr)
    slots = np.asarray(link_slots, dtype=np.int64)
    f_fit = np.array([np.nan if v is None else v for v in program_fitness], dtype=np.float64)
    size = len(remembered_arr)
    linked = np.bincount(slots, minlength=size).astype(np.int64)
    best = np.full(size, np.inf)
    known = ~np.isnan(f_fit)
    np.minimum.at(best, slots[known], f_fit[known])
    has_known = np.isfinite(best)
    fitness = np.where(
        linked > 0,
        np.where(has_known, best, remembered_arr),  # linked, pair not yet evaluated
        remembered_arr + penalty,
    )
    rank = ranks((linked == 0).astype(np.int64), fitness)
    return SyncStanding(fitness, linked, rank)
