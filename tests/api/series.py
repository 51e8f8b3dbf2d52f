"""A seeded run's generations as a real run commits them: a curve of its own for each seed
(fitness falling towards a floor, trees growing), both populations with their links and
orphans, and the statistics evolution.stats computes from them.

Deterministic per (seed, generation), so a test can seed the same run twice; different
seeds give different curves, so a comparison over seeds has a spread to show.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from evolution.links import sync_standing
from evolution.stats import generation_stats

__all__ = ["SeededGeneration", "seeded_generation"]

PROGRAMS = "(sin x)\n(* 0.5 (cos x))\n(- (* 0.3 x) 0.9)"
SYNC = "+:0,+:1/2,-:1/4,-:3/4"


@dataclass(frozen=True)
class SeededGeneration:
    stats: dict[str, float | int]
    individuals: list[dict[str, Any]]
    best: float  # the generation's best pair: the champion so far, as the curve only falls


def _curve(seed: int) -> tuple[float, float, float]:
    """(how far above the floor a run starts, in floors; how many generations that takes
    to shrink e-fold; tree growth per generation, nodes): one draw per seed."""
    rng = np.random.default_rng([seed, 0x5EED])
    return float(rng.uniform(1.5, 3.5)), float(rng.uniform(1.5, 6.0)), float(rng.uniform(0.3, 2.0))


def seeded_generation(
    seed: int,
    generation: int,
    *,
    floor: float,
    programs: int,
    sync: int,
    evaluations: int,
    penalty: float = 1000.0,
) -> SeededGeneration:
    """Generation `generation` of a run of `seed` whose best pair tends to `floor`."""
    start, tau, growth = _curve(seed)
    best = floor * (1.0 + start * np.exp(-generation / tau))
    rng = np.random.default_rng([seed, generation])
    fitness = best * (1.0 + rng.lognormal(-0.7, 0.6, programs))
    fitness[rng.integers(programs)] = best  # the best pair is someone's
    trees = 3 + growth * generation + rng.poisson(3.0, 3 * programs)  # three per individual
    sizes = np.round(trees).astype(int)
    depths = np.maximum(1, np.round(np.log2(sizes + 1))).astype(int)
    links = rng.integers(0, sync, programs)  # some EA-s genomes end up without a partner
    remembered = best * (1.0 + rng.uniform(0.1, 1.2, sync))
    standing = sync_standing(links, list(fitness), list(remembered), penalty)
    stats = generation_stats(
        program_fitness=[float(f) for f in fitness],
        tree_sizes=sizes.tolist(),
        tree_depths=depths.tolist(),
        standing=standing,
        evaluations=evaluations,
        evaluations_total=evaluations * (generation + 1),
        champion=float(best),
    )
    individuals: list[dict[str, Any]] = [
        {
            "population": "f",
            "idx": i,
            "program": PROGRAMS,
            "size": int(sizes[3 * i : 3 * i + 3].sum()),
            "depth": int(depths[3 * i : 3 * i + 3].max()),
            "fitness": float(fitness[i]),
            "link": int(links[i]),
            "birth_generation": generation,
        }
        for i in range(programs)
    ]
    individuals += [
        {
            "population": "s",
            "idx": j,
            "program": SYNC,
            "fitness": float(standing.fitness[j]),
            "link": None,
            "birth_generation": 0,
        }
        for j in range(sync)
    ]
    return SeededGeneration(stats=stats, individuals=individuals, best=float(best))
