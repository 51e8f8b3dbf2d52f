"""Which pairs a round evaluates: the relink search and the partners of new EA-s individuals."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np

from evolution.config import SyncConfig
from evolution.enginestate import ProgramMember
from evolution.selection import select_tournament
from evolution.sync import BinaryCodec, RationalCodec, SyncGenome
from evolution.syncpop import SyncPopulation

__all__ = ["Item", "offspring_items", "relink_items"]

Item = tuple[str, int, int]  # (request id, EA-f index, EA-s uid)


def relink_items(
    rng: np.random.Generator,
    prefix: str,
    programs: Sequence[ProgramMember],
    uids: Sequence[int],
    wanted: int | Literal["all"],
) -> list[Item]:
    """Local search (thesis 5.3.1): each EA-f individual meets `wanted` other EA-s
    individuals, drawn without replacement ('all': every other one)."""
    items: list[Item] = []
    for i, program in enumerate(programs):
        others = [u for u in uids if u != program.link]
        if wanted != "all" and wanted < len(others):
            picks = rng.choice(len(others), size=wanted, replace=False)
            others = [others[int(j)] for j in picks]
        items += [(f"{prefix}.r.{i:04d}.c{c}", i, u) for c, u in enumerate(others)]
    return items


def offspring_items(
    rng: np.random.Generator,
    prefix: str,
    programs: Sequence[ProgramMember],
    population: SyncPopulation,
    codec: RationalCodec | BinaryCodec,
    config: SyncConfig,
    *,
    count: int,
    first_ordinal: int,
    first_uid: int,
) -> tuple[list[Item], dict[int, SyncGenome]]:
    """`count` new EA-s individuals bred by tournament (size 3, thesis 5.2.3), each to be
    evaluated with the best, the worst and random_partners other random EA-f individuals
    (thesis 5.3.3); a partner is never asked twice for the same newcomer."""
    rank = population.standing(programs).rank
    mates = select_tournament(rng, rank, config.tournament_size, 2 * count)
    fitness = np.array(
        [np.inf if p.fitness is None else p.fitness for p in programs], dtype=np.float64
    )
    best, worst = int(np.argmin(fitness)), int(np.argmax(fitness))
    fixed = [best] if best == worst else [best, worst]
    rest = [i for i in range(len(programs)) if i not in fixed]
    k = min(config.random_partners, len(rest))
    items: list[Item] = []
    offspring: dict[int, SyncGenome] = {}
    for o in range(count):
        a = population.members[int(mates[2 * o])].genome
        b = population.members[int(mates[2 * o + 1])].genome
        uid = first_uid + o
        offspring[uid] = codec.breed(rng, a, b)
        partners = list(fixed)
        if k:
            partners += [rest[int(j)] for j in rng.choice(len(rest), size=k, replace=False)]
        ordinal = first_ordinal + o
        items += [(f"{prefix}.s.{ordinal:03d}.p{n}", f, uid) for n, f in enumerate(partners)]
    return items, offspring
