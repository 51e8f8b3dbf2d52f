"""Plain records crossing the engine's boundary: pairs, pair requests, reports, the champion."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from body.legs import LEGS
from evolution.sync import format_sync_spec

__all__ = ["Champion", "GenerationReport", "Pair", "PairRequest"]


@dataclass(frozen=True)
class Pair:
    """What the simulator runs: segment programs (LISP) with one leg synchronisation.

    The one shape of a pair everywhere it travels: job payloads, the evaluation cache's
    key, champions, the API's /evaluate and video renders.
    """

    programs: tuple[str, ...]
    function_set: str
    reversed: tuple[bool, ...]
    phases: tuple[float, ...]

    def to_payload(self) -> dict[str, Any]:
        """Plain JSON: programs, function_set, reversed, phases (docs/architecture.md)."""
        return {
            "programs": list(self.programs),
            "function_set": self.function_set,
            "reversed": list(self.reversed),
            "phases": list(self.phases),
        }

    @classmethod
    def from_payload(cls, data: Mapping[str, Any]) -> Pair:
        return cls(
            programs=tuple(str(p) for p in data["programs"]),
            function_set=str(data["function_set"]),
            reversed=tuple(bool(r) for r in data["reversed"]),
            phases=tuple(float(p) for p in data["phases"]),
        )

    @classmethod
    def from_champion(cls, champion: Any) -> Pair:
        """A stored champion (anything with programs, function_set and a sync mapping).

        A run without EA-s (one-leg) stores no sync: every leg forward, in phase 0, as the
        engine's identity genome.
        """
        sync: Mapping[str, Any] = champion.sync or {}
        return cls(
            programs=tuple(str(p) for p in champion.programs),
            function_set=str(champion.function_set),
            reversed=tuple(bool(r) for r in sync.get("reversed", (False,) * LEGS)),
            phases=tuple(float(p) for p in sync.get("phases", (0.0,) * LEGS)),
        )

    @property
    def sync_spec(self) -> str:
        """The sync as `dir:phase` text (legs FL, FR, BL, BR), e.g. `+:0,+:1/2,-:1/4,-:3/4`."""
        return format_sync_spec(self.reversed, self.phases)


@dataclass(frozen=True)
class PairRequest:
    """One pair evaluation the engine asks for: a request id with its pair."""

    id: str
    programs: tuple[str, ...]
    function_set: str
    reversed: tuple[bool, ...]
    phases: tuple[float, ...]

    @property
    def pair(self) -> Pair:
        return Pair(self.programs, self.function_set, self.reversed, self.phases)

    def to_payload(self) -> dict[str, Any]:
        """The JSON item a worker evaluates: the pair's payload with the request id."""
        return {"id": self.id, **self.pair.to_payload()}


@dataclass(frozen=True)
class GenerationReport:
    """What one completed EA-f generation produced; `stats` is flat and JSON-able."""

    generation: int  # 0-based index of the generation just completed
    stats: Mapping[str, float | int] = field(default_factory=dict)
    evaluations: int = 0  # asked during this generation
    evaluations_total: int = 0
    champion_fitness: float | None = None

    def to_dict(self) -> dict[str, Any]:
        return {
            "generation": self.generation,
            "stats": dict(self.stats),
            "evaluations": self.evaluations,
            "evaluations_total": self.evaluations_total,
            "champion_fitness": self.champion_fitness,
        }


@dataclass(frozen=True)
class Champion:
    """The best pair ever evaluated in a run (lower fitness is better)."""

    programs: tuple[str, ...]
    function_set: str
    reversed: tuple[bool, ...]
    phases: tuple[float, ...]
    representation: str
    genome: Mapping[str, Any]  # the raw EA-s genome as stored in the engine state
    fitness: float
    generation: int  # the EA-f generation in which it was evaluated
    request_id: str

    @property
    def pair(self) -> Pair:
        return Pair(self.programs, self.function_set, self.reversed, self.phases)

    def sync_dict(self) -> dict[str, Any]:
        return {
            "representation": self.representation,
            "genome": dict(self.genome),
            "reversed": list(self.reversed),
            "phases": list(self.phases),
            "spec": format_sync_spec(self.reversed, self.phases),
        }

    def to_dict(self) -> dict[str, Any]:
        return {
            "programs": list(self.programs),
            "function_set": self.function_set,
            "reversed": list(self.reversed),
            "phases": list(self.phases),
            "representation": self.representation,
            "genome": dict(self.genome),
            "fitness": self.fitness,
            "generation": self.generation,
            "request_id": self.request_id,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Champion:
        return cls(
            programs=tuple(str(p) for p in data["programs"]),
            function_set=str(data["function_set"]),
            reversed=tuple(bool(r) for r in data["reversed"]),
            phases=tuple(float(p) for p in data["phases"]),
            representation=str(data["representation"]),
            genome=dict(data["genome"]),
            fitness=float(data["fitness"]),
            generation=int(data["generation"]),
            request_id=str(data["request_id"]),
        )
