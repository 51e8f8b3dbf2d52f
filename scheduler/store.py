"""The run store: everything the coordinator keeps or reads about a run, as one protocol.

The seam Optuna calls storage (`optuna.storages.BaseStorage`): the coordinator talks to a
`RunStore`, never to sessions and query functions, so a fast test drives its every branch
with a scripted dispatcher, on the in-memory store (scheduler.memory.MemoryRunStore) as on
the SQL one (`db.store.SqlRunStore`, tested on SQLite and PostgreSQL). Plain records cross
it (core.runs, below both the coordinator and db/, re-exported here); every argument is
keyword-only.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any, Protocol

from core.runs import (
    CachedResult,
    ChampionRecord,
    EvaluationRecord,
    KeptResult,
    PendingEvaluation,
    RunRecord,
    RunStatus,
    SavedState,
    ServedAsk,
)

__all__ = [
    "CachedResult",
    "ChampionRecord",
    "EvaluationRecord",
    "KeptResult",
    "PendingEvaluation",
    "RunRecord",
    "RunStatus",
    "RunStore",
    "SavedState",
    "ServedAsk",
]


class RunStore(Protocol):
    """Runs, their leases, their finished evaluations, the shared result cache and the
    generations. An evaluation waiting for its result is not the store's: it lives in the
    coordinator's flight and on the queue, and a run driven again rebuilds it from its
    engine state."""

    def claim(self, *, owner: str, lease_seconds: float, run_id: int | None = None) -> int | None:
        """Lease the oldest queued run (or one whose lease expired), or only `run_id`;
        the id of the run claimed, or None."""
        ...

    def load(self, *, run_id: int) -> RunRecord | None:
        """The run's config (validated: an invalid one raises), creation time and latest
        engine state; None if there is no such run."""
        ...

    def renew(self, *, run_id: int, owner: str, lease_seconds: float) -> bool:
        """Extend `owner`'s lease; False once it lost it or the run stopped running."""
        ...

    def release(
        self, *, run_id: int, owner: str, status: RunStatus, reason: str | None = None
    ) -> bool:
        """Let go of the run, leaving it in `status`; False if `owner` no longer held it."""
        ...

    def serve_ask(
        self, *, run_id: int, generation: int, evaluations: Sequence[PendingEvaluation]
    ) -> ServedAsk:
        """Serve an ask from the cache, in one transaction: each evaluation the cache holds
        is recorded done (cached) at once, unless the run recorded it already (it was
        interrupted in this generation: that one is returned as kept, to count as it did);
        nothing is written for the others, which go to the queue."""
        ...

    def cached(self, *, keys: Iterable[str]) -> dict[str, CachedResult]:
        """The cached result of each key found; keys never evaluated are absent."""
        ...

    def record_results(
        self,
        *,
        run_id: int,
        results: Sequence[EvaluationRecord],
        cache: Mapping[str, CachedResult] | None = None,
    ) -> int:
        """Record finished evaluations (results, or failures), each once: one multi-row
        insert; an evaluation already recorded keeps its row, so a result counts once.
        With `cache`, those results are cached in the same transaction (as cache_put).
        Returns the rows written."""
        ...

    def cache_put(self, *, results: Mapping[str, CachedResult]) -> int:
        """Cache results by key; a key already cached keeps its result. Returns the new."""
        ...

    def commit_generation(
        self,
        *,
        run_id: int,
        owner: str,
        generation: int,
        stats: Mapping[str, Any],
        individuals: Sequence[Mapping[str, Any]],
        champion: ChampionRecord | None,
        engine_state: dict[str, Any],
        evaluations: int,
        cache_hits: int,
        eval_seconds: float,
        seconds: float,
    ) -> bool:
        """Persist a completed generation at once: its stats, both populations, the
        champion (if better), the engine state and the run's counters. False if it was
        already committed; db.exceptions.LeaseLost (nothing written) if `owner` no
        longer holds the run."""
        ...
