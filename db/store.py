"""The run store on the system of record: the coordinator's calls, one transaction each.

`SqlRunStore` is the SQL backend of `scheduler.store.RunStore` (the seam Optuna calls
storage). Each method opens one transaction on the sessionmaker and issues the db.queries
statements the coordinator issued itself before the seam existed; only plain records go
in and out (core.runs), never ORM objects.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from sqlalchemy.orm import Session, sessionmaker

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
from db import queries
from db.models import EvaluationStatus, evaluation_id, split_evaluation_id

# The records are core.runs'; re-exported here for the store's callers.
__all__ = [
    "CachedResult",
    "ChampionRecord",
    "EvaluationRecord",
    "KeptResult",
    "PendingEvaluation",
    "RunRecord",
    "SavedState",
    "ServedAsk",
    "SqlRunStore",
]


def _evaluation_rows(run_id: int, records: Sequence[EvaluationRecord]) -> list[dict[str, Any]]:
    return [
        {
            "id": evaluation_id(run_id, r.request_id),
            "run_id": run_id,
            "generation": r.generation,
            "request_id": r.request_id,
            "cache_key": r.cache_key,
            "payload": r.payload,
            "status": EvaluationStatus.DONE if r.error is None else EvaluationStatus.FAILED,
            "fitness": r.fitness,
            "result": r.result,
            "worker": r.worker,
            "seconds": r.seconds,
            "cached": r.cached,
            "attempts": r.attempts,
            "error": r.error,
        }
        for r in records
    ]


def _cache_rows(results: Mapping[str, CachedResult]) -> list[dict[str, Any]]:
    return [{"key": k, "fitness": r.fitness, "result": r.result} for k, r in results.items()]


class SqlRunStore:
    """`scheduler.store.RunStore` on a SQLAlchemy sessionmaker (SQLite or PostgreSQL).

    `keep_states` engine states are kept per run, the newest (a resume reads the latest
    alone); None keeps them all.
    """

    def __init__(self, sessions: sessionmaker[Session], *, keep_states: int | None = 2) -> None:
        self.sessions = sessions
        self.keep_states = keep_states

    # -- the run and its lease ------------------------------------------------------------
    def claim(self, *, owner: str, lease_seconds: float, run_id: int | None = None) -> int | None:
        with self.sessions.begin() as session:
            run = queries.claim_run(
                session=session, owner=owner, lease_seconds=lease_seconds, run_id=run_id
            )
            return None if run is None else int(run.id)

    def load(self, *, run_id: int) -> RunRecord | None:
        with self.sessions.begin() as session:
            run = queries.get_run(session=session, run_id=run_id)
            if run is None:
                return None
            config = ExperimentConfig.model_validate(run.config)
            created_at = run.created_at
            saved = queries.latest_engine_state(session=session, run_id=run_id)
        engine_state = None if saved is None else SavedState(saved[0], saved[1])
        return RunRecord(config=config, created_at=created_at, engine_state=engine_state)

    def renew(self, *, run_id: int, owner: str, lease_seconds: float) -> bool:
        with self.sessions.begin() as session:
            return queries.renew_lease(
                session=session, run_id=run_id, owner=owner, lease_seconds=lease_seconds
            )

    def release(
        self, *, run_id: int, owner: str, status: RunStatus, reason: str | None = None
    ) -> bool:
        with self.sessions.begin() as session:
            return queries.release_run(
                session=session, run_id=run_id, owner=owner, status=status, reason=reason
            )

    # -- evaluations and the cache --------------------------------------------------------
    def serve_ask(
        self, *, run_id: int, generation: int, evaluations: Sequence[PendingEvaluation]
    ) -> ServedAsk:
        rows = [
            {
                "id": evaluation_id(run_id, e.request_id),
                "run_id": run_id,
                "generation": generation,
                "request_id": e.request_id,
                "cache_key": e.cache_key,
                "payload": e.payload,
            }
            for e in evaluations
        ]
        with self.sessions.begin() as session:
            hits, kept = queries.serve_from_cache(session=session, rows=rows)
        return ServedAsk(
            hits,
            {
                split_evaluation_id(evaluation)[1]: KeptResult(*values)
                for evaluation, values in kept.items()
            },
        )

    def cached(self, *, keys: Iterable[str]) -> dict[str, CachedResult]:
        with self.sessions.begin() as session:
            hits = queries.cache_get_many(session=session, keys=keys)
        return {key: CachedResult(fitness, result) for key, (fitness, result) in hits.items()}

    def record_results(
        self,
        *,
        run_id: int,
        results: Sequence[EvaluationRecord],
        cache: Mapping[str, CachedResult] | None = None,
    ) -> int:
        rows = _evaluation_rows(run_id, results)
        with self.sessions.begin() as session:
            if cache:
                queries.cache_put_many(session=session, rows=_cache_rows(cache), count=False)
            return queries.record_evaluations(session=session, rows=rows)

    def cache_put(self, *, results: Mapping[str, CachedResult]) -> int:
        with self.sessions.begin() as session:
            return queries.cache_put_many(session=session, rows=_cache_rows(results))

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
        champion_row = None
        if champion is not None:
            champion_row = {
                "generation": champion.generation,
                "fitness": champion.fitness,
                "programs": list(champion.programs),
                "function_set": champion.function_set,
                "sync": champion.sync,
                "result": champion.result,
            }
        with self.sessions.begin() as session:
            committed = queries.commit_generation(
                session=session,
                run_id=run_id,
                owner=owner,
                generation=generation,
                stats=dict(stats),
                individuals=individuals,
                champion=champion_row,
                engine_state=engine_state,
                evaluations=evaluations,
                cache_hits=cache_hits,
                eval_seconds=eval_seconds,
                seconds=seconds,
                keep_states=self.keep_states,
            )
            if committed and champion is not None and champion.cache_key is not None:
                queries.cache_replace_many(
                    session=session,
                    rows=[
                        {
                            "key": champion.cache_key,
                            "fitness": champion.fitness,
                            "result": champion.result,
                        }
                    ],
                )
            return committed
