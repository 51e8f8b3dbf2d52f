"""The run store's vocabulary: a run's statuses and the plain records a coordinator and its
run store (scheduler.store.RunStore) exchange.

Below both: the coordinator speaks them to any store, the SQL store (db.store) and the
in-memory one (scheduler.memory) answer in them, and db.models keeps RunStatus in its
runs table. Plain frozen dataclasses, never ORM objects.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from datetime import datetime
from enum import StrEnum
from typing import Any

from core.config import ExperimentConfig

__all__ = [
    "CachedResult",
    "ChampionRecord",
    "EvaluationRecord",
    "KeptResult",
    "PendingEvaluation",
    "RunRecord",
    "RunStatus",
    "SavedState",
    "ServedAsk",
]


class RunStatus(StrEnum):
    QUEUED = "queued"
    RUNNING = "running"
    PAUSED = "paused"
    CANCELLED = "cancelled"
    FINISHED = "finished"
    FAILED = "failed"


@dataclass(frozen=True)
class SavedState:
    """The engine state committed with a generation: what a resumed run restores."""

    generation: int  # 0-based number of the generation it was taken after
    state: dict[str, Any]


@dataclass(frozen=True)
class RunRecord:
    """What driving a run starts from: its validated config, its creation time, its state."""

    config: ExperimentConfig
    created_at: datetime
    engine_state: SavedState | None = None


@dataclass(frozen=True)
class PendingEvaluation:
    """One pair evaluation of an ask, as the cache is asked for it (nothing is written
    for it unless the cache holds its result)."""

    request_id: str
    cache_key: str
    payload: dict[str, Any]  # the pair (its request id is the row's own)


@dataclass(frozen=True)
class KeptResult:
    """An evaluation of an ask the run recorded before it was interrupted (a crash, a
    pause): what it counted for the first time."""

    fitness: float | None
    cached: bool
    seconds: float | None


@dataclass(frozen=True)
class ServedAsk:
    """What the store served of an ask: the cached fitness by cache key, and the run's
    own recorded evaluations among it by request id (those count as they did)."""

    hits: dict[str, float]
    kept: dict[str, KeptResult] = field(default_factory=dict)


@dataclass(frozen=True)
class CachedResult:
    """A pair's measured fitness and result, by cache key, shared by every run."""

    fitness: float
    result: dict[str, Any] | None = None


@dataclass(frozen=True)
class EvaluationRecord:
    """A finished evaluation of a run, written once: its pair, and its result from a
    worker (or its twin's in the same ask, `cached`), or its failure (`error`)."""

    request_id: str
    generation: int
    cache_key: str
    payload: dict[str, Any]  # the pair, as PendingEvaluation's
    fitness: float | None
    result: dict[str, Any] | None = None
    worker: str | None = None
    seconds: float | None = None
    cached: bool = False
    attempts: int = 1
    error: str | None = None  # set: the evaluation failed


@dataclass(frozen=True)
class ChampionRecord:
    """The best pair of a run so far, with its whole result (None if it is not new).

    With `cache_key`, the result (simulated once more: the cache held only its summary)
    also replaces what the evaluation cache holds under that key.
    """

    generation: int
    fitness: float
    programs: tuple[str, ...]
    function_set: str
    sync: dict[str, Any] = field(default_factory=dict)
    result: dict[str, Any] | None = None
    cache_key: str | None = None
