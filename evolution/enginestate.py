"""The engine's members and outstanding round, and their plain-JSON form for state()."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from evolution.exceptions import EngineError
from evolution.lisp import MAX_DEPTH, MAX_NODES, parse_tree
from evolution.records import PairRequest
from evolution.sync import BinaryCodec, RationalCodec, SyncGenome
from evolution.tree import Tree

__all__ = [
    "STATE_FORMAT",
    "Counters",
    "ProgramMember",
    "Round",
    "SyncMember",
    "programs_from_json",
    "programs_to_json",
    "rng_from_json",
    "rng_to_json",
    "round_from_json",
    "round_to_json",
    "sync_from_json",
    "sync_to_json",
    "told_values",
]

STATE_FORMAT = "gaitlab-coevolution-1"
Codec = RationalCodec | BinaryCodec


@dataclass
class Counters:
    """Where the run stands; `stage` is "start" or the kind of the next round to plan."""

    generation: int = 0  # completed EA-f generations
    evaluations: int = 0
    generation_evaluations: int = 0
    stage: str = "start"
    bred: int = 0  # EA-s newcomers planned in the current generation
    finished: bool = False
    next_uid: int = 0

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> Counters:
        return cls(
            int(data["generation"]),
            int(data["evaluations"]),
            int(data["generation_evaluations"]),
            str(data["stage"]),
            int(data["bred"]),
            bool(data["finished"]),
            int(data["next_uid"]),
        )


@dataclass
class ProgramMember:
    """An EA-f individual: its trees (and their LISP), its one link, its pair's fitness."""

    trees: tuple[Tree, ...]
    lisp: tuple[str, ...]
    link: int  # uid of the linked EA-s individual
    fitness: float | None
    birth: int


@dataclass
class SyncMember:
    """An EA-s individual: genome, decoded values, the best fitness it ever achieved."""

    uid: int
    genome: SyncGenome
    reversed: tuple[bool, ...]
    phases: tuple[float, ...]
    remembered: float | None
    birth: int


@dataclass(frozen=True)
class Round:
    """The outstanding ask: request i pairs EA-f targets[i][0] with EA-s uid targets[i][1]."""

    kind: str
    ids: tuple[str, ...]
    targets: tuple[tuple[int, int], ...]
    offspring: Mapping[int, SyncGenome]  # EA-s individuals bred for this round, by uid
    requests: tuple[PairRequest, ...] = field(compare=False)


def rng_to_json(rng: np.random.Generator) -> dict[str, Any]:
    # PCG64's 128-bit words as decimal strings: not every JSON store keeps such integers.
    state = rng.bit_generator.state
    return {
        "bit_generator": state["bit_generator"],
        "state": {k: str(v) for k, v in state["state"].items()},
        "has_uint32": int(state["has_uint32"]),
        "uinteger": int(state["uinteger"]),
    }


def rng_from_json(data: Mapping[str, Any]) -> np.random.Generator:
    if data["bit_generator"] != "PCG64":
        raise ValueError(f"unsupported bit generator {data['bit_generator']!r}")
    bit_generator = np.random.PCG64()
    state: dict[str, Any] = {
        "bit_generator": "PCG64",
        "state": {k: int(v) for k, v in data["state"].items()},
        "has_uint32": int(data["has_uint32"]),
        "uinteger": int(data["uinteger"]),
    }
    bit_generator.state = state  # type: ignore[assignment]
    return np.random.Generator(bit_generator)


def programs_to_json(members: Sequence[ProgramMember]) -> list[dict[str, Any]]:
    return [
        {"trees": list(m.lisp), "link": m.link, "fitness": m.fitness, "birth": m.birth}
        for m in members
    ]


def programs_from_json(rows: Sequence[Mapping[str, Any]], function_set: str) -> list[ProgramMember]:
    members: list[ProgramMember] = []
    for row in rows:
        lisp = tuple(str(t) for t in row["trees"])
        trees = tuple(
            parse_tree(t, function_set, max_nodes=MAX_NODES, max_depth=MAX_DEPTH) for t in lisp
        )
        fitness = row["fitness"]
        members.append(
            ProgramMember(
                trees,
                lisp,
                int(row["link"]),
                None if fitness is None else float(fitness),
                int(row["birth"]),
            )
        )
    return members


def sync_to_json(members: Sequence[SyncMember], codec: Codec) -> list[dict[str, Any]]:
    return [
        {
            "uid": m.uid,
            "genome": codec.to_json(m.genome),
            "remembered": m.remembered,
            "birth": m.birth,
        }
        for m in members
    ]


def sync_from_json(rows: Sequence[Mapping[str, Any]], codec: Codec) -> list[SyncMember]:
    members: list[SyncMember] = []
    for row in rows:
        genome = codec.from_json(row["genome"])
        reversed_, phases = codec.decode(genome)
        remembered = row["remembered"]
        members.append(
            SyncMember(
                int(row["uid"]),
                genome,
                reversed_,
                phases,
                None if remembered is None else float(remembered),
                int(row["birth"]),
            )
        )
    return members


def round_to_json(pending: Round | None, codec: Codec) -> dict[str, Any] | None:
    if pending is None:
        return None
    return {
        "kind": pending.kind,
        "ids": list(pending.ids),
        "targets": [list(t) for t in pending.targets],
        "offspring": [[uid, codec.to_json(g)] for uid, g in pending.offspring.items()],
    }


def round_from_json(
    data: Mapping[str, Any] | None, codec: Codec
) -> tuple[str, list[str], list[tuple[int, int]], dict[int, SyncGenome]] | None:
    """(kind, ids, targets, offspring); the engine rebuilds the requests from its members."""
    if data is None:
        return None
    offspring = {int(uid): codec.from_json(g) for uid, g in data["offspring"]}
    targets = [(int(f), int(u)) for f, u in data["targets"]]
    return str(data["kind"]), [str(i) for i in data["ids"]], targets, offspring


def told_values(ids: Sequence[str], fitness: Mapping[str, Any]) -> list[float]:
    """The told values in round order; exactly the outstanding ids, each a finite number.

    Partial tells are refused: a round is applied as a whole so that the order results
    arrive in can never matter.
    """
    known = set(ids)
    missing = [i for i in ids if i not in fitness]
    unknown = sorted(str(k) for k in fitness if k not in known)
    if missing or unknown:
        raise EngineError(
            f"tell needs exactly the {len(ids)} outstanding ids: "
            f"{len(missing)} missing {missing[:3]}, {len(unknown)} unknown {unknown[:3]}"
        )
    values: list[float] = []
    for rid in ids:
        raw = fitness[rid]
        if isinstance(raw, bool) or not isinstance(raw, int | float | np.integer | np.floating):
            raise EngineError(f"fitness of {rid} is not a number: {raw!r}")
        if not np.isfinite(raw):
            raise EngineError(f"fitness of {rid} is not finite: {raw!r}")
        values.append(float(raw))
    return values
