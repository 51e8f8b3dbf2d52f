"""The run store: everything the coordinator keeps or reads about a run, as one protocol.

The seam Optuna calls storage (`optuna.storages.BaseStorage`): the coordinator talks to a
`RunStore`, never to sessions and query functions, so a fast test drives its every branch
with a scripted dispatcher, and the real store (`db.store.SqlRunStore`) is tested once on
SQLite and PostgreSQL. Plain records cross it (defined in db.store, which may not import
the scheduler, and re-exported here); every argument is keyword-only.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any, Protocol

from db.models import RunStatus
from db.store import (
    CachedResult,
    ChampionRecord,
    EvaluationRecord,
    PendingEvaluation,
    RunRecord,
    SavedState,
)

__all__ = [
    "CachedResult",
    "ChampionRecord",
    "EvaluationRecord",
    "PendingEvaluation",
    "RunRecord",
    "RunStore",
    "SavedState",
]


class RunStore(Protocol):
    """Runs, their leases, their evaluations, the shared result cache and the generations."""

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

    def add_evaluations(
        self, *, run_id: int, generation: int, evaluations: Sequence[PendingEvaluation]
    ) -> list[str]:
        """Record an ask's evaluations; those already recorded are kept as they are, but a
        cancelled one (a paused run, resumed, asks it again) is pending again. Returns the
        request ids newly added, then those reopened."""
        ...

    def begin_ask(
        self, *, run_id: int, generation: int, evaluations: Sequence[PendingEvaluation]
    ) -> dict[str, float]:
        """Record an ask's evaluations (as add_evaluations) and settle those the cache
        holds at once, in one transaction; the first evaluation of each pair the cache
        lacks is marked sent (as mark_enqueued), for the coordinator sends it right after.
        Returns the cached fitness by cache key."""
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
    ) -> list[str]:
        """Settle open evaluations with their results; an evaluation already settled (or
        unknown) is left alone, so a result counts once. With `cache`, those results are
        cached in the same transaction (as cache_put). Returns the request ids settled."""
        ...

    def mark_enqueued(self, *, run_id: int, request_ids: Iterable[str]) -> int:
        """Note that these open evaluations were sent (one more attempt each)."""
        ...

    def close_evaluations(self, *, run_id: int, owner: str) -> int:
        """Settle the run's open evaluations after its jobs were withdrawn, as its status
        says: cancelled if it was paused, cancelled or ended; pending again if it is queued
        (handed back) or still `owner`'s; untouched if another coordinator holds it now.
        Returns how many changed."""
        ...

    def fail_evaluation(self, *, run_id: int, request_id: str, error: str) -> bool:
        """Settle an open evaluation as failed with `error`; False if it was not open."""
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
