"""One generational step of EA-f: select, cross over, mutate, inherit links (thesis 5.1)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from evolution.config import ProgramsConfig
from evolution.operators import Limits, crossover_programs, mutate_programs
from evolution.selection import ranks, select_proportional_tournament
from evolution.tree import Tree

__all__ = ["Offspring", "Parent", "breed_programs"]


@dataclass(frozen=True)
class Parent:
    trees: tuple[Tree, ...]
    link: int  # uid of the EA-s individual it is linked to
    fitness: float


@dataclass(frozen=True)
class Offspring:
    trees: tuple[Tree, ...]
    link: int
    parent: int  # index of the parent whose trees it was built on (and whose link it has)


def breed_programs(
    rng: np.random.Generator, parents: Sequence[Parent], config: ProgramsConfig
) -> list[Offspring]:
    """The next generation, the same size as the old one (generational model, thesis 5.1.2).

    Pairs of parents come from proportional tournaments (size 7, thesis 5.1.4 and 5.1.6);
    with p = 0.9 each pair is crossed over segment by segment, each child is then mutated
    with p = 0.005 (thesis 5.1.5). A child is built on one parent (it received the other's
    subtree) and inherits that parent's EA-s link (thesis 5.3.1).
    """
    n = len(parents)
    fitness = np.array([p.fitness for p in parents], dtype=np.float64)
    sizes = np.array([sum(t.size for t in p.trees) for p in parents], dtype=np.int64)
    limits = Limits(config.max_depth, config.max_size)
    erc = (config.erc_low, config.erc_high)
    children: list[Offspring] = []
    if config.elitism:
        for index in np.argsort(ranks(fitness, sizes))[: min(config.elitism, n)]:
            children.append(Offspring(parents[index].trees, parents[index].link, int(index)))
    pairs = (n - len(children) + 1) // 2
    if pairs <= 0:
        return children[:n]
    chosen = select_proportional_tournament(
        rng, fitness, sizes, config.tournament_size, config.bloat_r, 2 * pairs
    )
    cross = rng.random(pairs) < config.crossover_p
    mutate = rng.random(2 * pairs) < config.mutation_p
    for pair in range(pairs):
        ia, ib = int(chosen[2 * pair]), int(chosen[2 * pair + 1])
        a, b = parents[ia].trees, parents[ib].trees
        if cross[pair]:
            a, b = crossover_programs(rng, a, b, limits)
        for slot, (trees, origin) in enumerate(((a, ia), (b, ib))):
            if mutate[2 * pair + slot]:
                trees = mutate_programs(rng, trees, erc, limits)
            children.append(Offspring(trees, parents[origin].link, origin))
    return children[:n]
