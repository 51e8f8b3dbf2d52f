"""The run store in memory: the RunStore protocol on plain dicts, for fast coordinator tests.

Optuna's `InMemoryStorage` beside its RDB storage: the same seam, no database. It keeps
what the SQL store (db.store.SqlRunStore) keeps, with the same rules (a lease per run,
evaluations written once and finished, a cache whose first result of a key stands,
generations committed once and in order, the champion replaced only by a better one), so
the coordinator's scripted tests run on either. One process, one lock: its calls are as
atomic as the SQL store's transactions.
"""

from __future__ import annotations

import threading
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from datetime import UTC, datetime, timedelta
from typing import Any

from core.config import ExperimentConfig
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
from db.exceptions import GenerationOrderError, LeaseLost

__all__ = ["MemoryRun", "MemoryRunStore"]

# Where a run ends: its finished_at is set when it is released into one of these.
_TERMINAL = (RunStatus.FINISHED, RunStatus.FAILED, RunStatus.CANCELLED)


def _now() -> datetime:
    return datetime.now(UTC)


@dataclass
class MemoryRun:
    """One run as the store keeps it: its config, lease, counters and what it committed."""

    id: int
    config: ExperimentConfig
    created_at: datetime
    status: RunStatus = RunStatus.QUEUED
    reason: str | None = None
    lease_owner: str | None = None
    lease_expires_at: datetime | None = None
    started_at: datetime | None = None
    finished_at: datetime | None = None
    generation: int = 0  # generations committed
    best_fitness: float | None = None
    evaluations_done: int = 0
    cache_hits: int = 0
    eval_seconds: float = 0.0
    evaluations: dict[str, EvaluationRecord] = field(default_factory=dict)  # by request id
    generations: dict[int, dict[str, Any]] = field(default_factory=dict)
    states: dict[int, dict[str, Any]] = field(default_factory=dict)
    champion: ChampionRecord | None = None


class MemoryRunStore:
    """`scheduler.store.RunStore` in memory; `add_run` and `set_status` stand in for the API.

    `keep_states` engine states are kept per run, the newest; None keeps them all.
    """

    def __init__(self, *, keep_states: int | None = 2) -> None:
        self.keep_states = keep_states
        self.runs: dict[int, MemoryRun] = {}
        self.cache: dict[str, CachedResult] = {}
        self._lock = threading.Lock()

    # -- what the API does: a new run, a pause, a resume ---------------------------------
    def add_run(self, config: ExperimentConfig) -> int:
        """Queue a run of `config`; its id."""
        with self._lock:
            run_id = max(self.runs, default=0) + 1
            self.runs[run_id] = MemoryRun(run_id, config, _now())
            return run_id

    def set_status(self, *, run_id: int, status: RunStatus) -> None:
        """Put the run in `status` as the API does (a pause, a resume as queued, a cancel):
        the lease goes, and its coordinator notices at its next renewal."""
        with self._lock:
            run = self.runs[run_id]
            run.status = status
            if status != RunStatus.RUNNING:
                run.lease_owner = run.lease_expires_at = None

    # -- the run and its lease ------------------------------------------------------------
    def claim(self, *, owner: str, lease_seconds: float, run_id: int | None = None) -> int | None:
        now = _now()
        with self._lock:
            claimable = [
                run
                for run in self.runs.values()
                if (run_id is None or run.id == run_id)
                and (
                    run.status == RunStatus.QUEUED
                    or (
                        run.status == RunStatus.RUNNING
                        and (run.lease_expires_at is None or run.lease_expires_at < now)
                    )
                )
            ]
            if not claimable:
                return None
            run = min(claimable, key=lambda r: (r.created_at, r.id))
            run.status, run.lease_owner = RunStatus.RUNNING, owner
            run.lease_expires_at = now + timedelta(seconds=lease_seconds)
            run.started_at = run.started_at or now
            return run.id

    def load(self, *, run_id: int) -> RunRecord | None:
        with self._lock:
            run = self.runs.get(run_id)
            if run is None:
                return None
            saved = None
            if run.states:
                newest = max(run.states)
                saved = SavedState(newest, run.states[newest])
            # Validated again, as the SQL store validates the stored config.
            config = ExperimentConfig.model_validate(run.config.model_dump(mode="json"))
            return RunRecord(config=config, created_at=run.created_at, engine_state=saved)

    def renew(self, *, run_id: int, owner: str, lease_seconds: float) -> bool:
        with self._lock:
            run = self.runs.get(run_id)
            if run is None or run.lease_owner != owner or run.status != RunStatus.RUNNING:
                return False
            run.lease_expires_at = _now() + timedelta(seconds=lease_seconds)
            return True

    def release(
        self, *, run_id: int, owner: str, status: RunStatus, reason: str | None = None
    ) -> bool:
        if status == RunStatus.RUNNING:
            raise ValueError("release: a released run cannot stay running")
        with self._lock:
            run = self.runs.get(run_id)
            if run is None or run.lease_owner != owner or run.status != RunStatus.RUNNING:
                return False
            run.status, run.reason = status, reason
            run.lease_owner = run.lease_expires_at = None
            if status in _TERMINAL:
                run.finished_at = _now()
            return True

    # -- evaluations and the cache --------------------------------------------------------
    def serve_ask(
        self, *, run_id: int, generation: int, evaluations: Sequence[PendingEvaluation]
    ) -> ServedAsk:
        with self._lock:
            run = self.runs[run_id]
            found = [e.cache_key for e in evaluations if e.cache_key in self.cache]
            hits = {key: self.cache[key].fitness for key in found}
            kept: dict[str, KeptResult] = {}
            for e in evaluations:
                if e.cache_key not in hits:
                    continue  # to the queue: no record until its result is in
                recorded = run.evaluations.get(e.request_id)
                if recorded is not None:
                    kept[e.request_id] = KeptResult(
                        recorded.fitness, recorded.cached, recorded.seconds
                    )
                    continue
                run.evaluations[e.request_id] = EvaluationRecord(
                    e.request_id,
                    generation,
                    e.cache_key,
                    e.payload,
                    hits[e.cache_key],
                    cached=True,
                    attempts=0,
                )
            return ServedAsk(hits, kept)

    def cached(self, *, keys: Iterable[str]) -> dict[str, CachedResult]:
        with self._lock:
            return {key: self.cache[key] for key in set(keys) if key in self.cache}

    def record_results(
        self,
        *,
        run_id: int,
        results: Sequence[EvaluationRecord],
        cache: Mapping[str, CachedResult] | None = None,
    ) -> int:
        with self._lock:
            if cache:
                for key, result in cache.items():
                    self.cache.setdefault(key, result)
            run, written = self.runs[run_id], 0
            for record in results:
                if record.request_id not in run.evaluations:  # written once
                    run.evaluations[record.request_id] = record
                    written += 1
            return written

    def cache_put(self, *, results: Mapping[str, CachedResult]) -> int:
        with self._lock:
            new = [key for key in results if key not in self.cache]
            for key in new:
                self.cache[key] = results[key]
            return len(new)

    # -- a completed generation -----------------------------------------------------------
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
        with self._lock:
            run = self.runs.get(run_id)
            if run is None or run.status != RunStatus.RUNNING or run.lease_owner != owner:
                raise LeaseLost(run_id, owner)
            if generation in run.generations:
                return False
            if generation != run.generation:
                raise GenerationOrderError(
                    f"run {run_id}: generation {generation} committed, {run.generation} expected"
                )
            run.generations[generation] = {
                "stats": dict(stats),
                "individuals": [dict(i) for i in individuals],
                "evaluations": evaluations,
                "cache_hits": cache_hits,
                "seconds": seconds,
            }
            run.states[generation] = engine_state
            if self.keep_states is not None:
                for old in [g for g in run.states if g <= generation - self.keep_states]:
                    del run.states[old]
            if champion is not None:
                if run.champion is None or champion.fitness < run.champion.fitness:
                    run.champion = champion
                if champion.cache_key is not None:  # its whole result joins the cache
                    self.cache[champion.cache_key] = CachedResult(champion.fitness, champion.result)
            best = [f for f in (run.best_fitness, stats.get("f_best")) if f is not None]
            if champion is not None:
                best.append(champion.fitness)
            run.best_fitness = min(best) if best else None
            run.generation = generation + 1
            run.evaluations_done += evaluations
            run.cache_hits += cache_hits
            run.eval_seconds += eval_seconds
            return True

    def replace_run(self, run_id: int, **changes: Any) -> None:
        """Change a run's fields as another party would (a lease that ran out, say)."""
        with self._lock:
            self.runs[run_id] = replace(self.runs[run_id], **changes)
