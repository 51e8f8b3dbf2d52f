"""The run store as the coordinator sees it through a database outage: each call is tried
again, with backoff, for as long as the database is unreachable.

Every call of the store is safe to make again after a failure, as each is one transaction
that either committed or did not: what an ask records, a result settles, a generation
commits or a lease renews is left as it is when it was already done (the store's contract,
scheduler.store). So a coordinator waits the outage out where it stands, its jobs still
out on the fleet, and goes on when the database answers: its lease renewed if nobody took
the run over meanwhile, else (the lease ran out and another coordinator claimed the run)
it stops driving it on the renewal's LeaseLost, as after any lost lease. Told once per
outage (core.outages), and once when it is over.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any, TypeVar

from core.outages import Backoff, Outage
from core.runs import RunStatus
from db.reachability import unreachable
from scheduler.exceptions import DatabaseUnreachable
from scheduler.store import (
    CachedResult,
    ChampionRecord,
    EvaluationRecord,
    PendingEvaluation,
    RunRecord,
    RunStore,
    ServedAsk,
)

__all__ = ["PatientStore"]

log = logging.getLogger("gaitlab.scheduler")

T = TypeVar("T")


class PatientStore:
    """A RunStore whose calls wait out a database outage (db.reachability.unreachable);
    any other error passes through at once. `stopping()` true ends the wait: the call
    raises DatabaseUnreachable (the service is shutting down with the database away)."""

    def __init__(
        self,
        store: RunStore,
        *,
        backoff: Backoff,
        stopping: Callable[[], bool] = lambda: False,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        self.inner = store
        self.backoff = backoff
        self.stopping = stopping
        self.sleep = sleep
        self.outage = Outage("database", log)

    def _patiently(self, call: Callable[[], T]) -> T:
        while True:
            try:
                value = call()
            except Exception as error:
                if not unreachable(error):
                    raise
                self.outage.failed(error, "the coordinator waits for it, its jobs still out")
                if self.stopping():
                    raise DatabaseUnreachable(str(error).splitlines()[0]) from error
                self.sleep(self.backoff.delay())
                continue
            if self.outage.answered():
                self.backoff.reset()
            return value

    def claim(self, *, owner: str, lease_seconds: float, run_id: int | None = None) -> int | None:
        return self._patiently(
            lambda: self.inner.claim(owner=owner, lease_seconds=lease_seconds, run_id=run_id)
        )

    def load(self, *, run_id: int) -> RunRecord | None:
        return self._patiently(lambda: self.inner.load(run_id=run_id))

    def renew(self, *, run_id: int, owner: str, lease_seconds: float) -> bool:
        return self._patiently(
            lambda: self.inner.renew(run_id=run_id, owner=owner, lease_seconds=lease_seconds)
        )

    def release(
        self, *, run_id: int, owner: str, status: RunStatus, reason: str | None = None
    ) -> bool:
        return self._patiently(
            lambda: self.inner.release(run_id=run_id, owner=owner, status=status, reason=reason)
        )

    def serve_ask(
        self, *, run_id: int, generation: int, evaluations: Sequence[PendingEvaluation]
    ) -> ServedAsk:
        return self._patiently(
            lambda: self.inner.serve_ask(
                run_id=run_id, generation=generation, evaluations=evaluations
            )
        )

    def cached(self, *, keys: Iterable[str]) -> dict[str, CachedResult]:
        wanted = list(keys)  # an iterator would be spent by a failed try
        return self._patiently(lambda: self.inner.cached(keys=wanted))

    def record_results(
        self,
        *,
        run_id: int,
        results: Sequence[EvaluationRecord],
        cache: Mapping[str, CachedResult] | None = None,
    ) -> int:
        return self._patiently(
            lambda: self.inner.record_results(run_id=run_id, results=results, cache=cache)
        )

    def cache_put(self, *, results: Mapping[str, CachedResult]) -> int:
        return self._patiently(lambda: self.inner.cache_put(results=results))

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
        return self._patiently(
            lambda: self.inner.commit_generation(
                run_id=run_id,
                owner=owner,
                generation=generation,
                stats=stats,
                individuals=individuals,
                champion=champion,
                engine_state=engine_state,
                evaluations=evaluations,
                cache_hits=cache_hits,
                eval_seconds=eval_seconds,
                seconds=seconds,
            )
        )
