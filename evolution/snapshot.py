"""Rows describing both populations, for persistence and dashboards (no engine internals)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from evolution.enginestate import ProgramMember
from evolution.sync import BinaryCodec, RationalCodec, format_sync_spec
from evolution.syncpop import SyncPopulation

__all__ = ["population_rows"]


def population_rows(
    programs: Sequence[ProgramMember],
    population: SyncPopulation,
    codec: RationalCodec | BinaryCodec,
    function_set: str,
) -> list[dict[str, Any]]:
    """EA-f rows ("population": "f") then EA-s rows ("population": "s").

    Every row has the columns db.generations stores: population, idx, program (EA-f: the three
    s-expressions, one per line; EA-s: the sync spec "+:0,-:1/2,..."), size, depth,
    fitness, link, birth_generation. EA-f `link` is the EA-s row index (`link_uid` the
    stable id); EA-s rows have `link` None and say how many EA-f individuals link to them
    in `linked`; an EA-s `fitness` is None for a never-evaluated orphan.
    """
    standing = population.standing(programs)
    slot = {m.uid: j for j, m in enumerate(population.members)}
    rows: list[dict[str, Any]] = [
        {
            "population": "f",
            "idx": i,
            "program": "\n".join(p.lisp),
            "programs": list(p.lisp),
            "function_set": function_set,
            "size": sum(t.size for t in p.trees),
            "depth": max(t.depth for t in p.trees),
            "fitness": p.fitness,
            "link": slot.get(p.link),
            "link_uid": p.link,
            "birth_generation": p.birth,
        }
        for i, p in enumerate(programs)
    ]
    for j, m in enumerate(population.members):
        value = float(standing.fitness[j])
        rows.append(
            {
                "population": "s",
                "idx": j,
                "program": format_sync_spec(m.reversed, m.phases),
                "size": None,
                "depth": None,
                "link": None,
                "uid": m.uid,
                "representation": codec.representation,
                "genome": codec.to_json(m.genome),
                "reversed": list(m.reversed),
                "phases": list(m.phases),
                "fitness": value if np.isfinite(value) else None,
                "remembered": m.remembered,
                "linked": int(standing.linked[j]),
                "birth_generation": m.birth,
            }
        )
    return rows
