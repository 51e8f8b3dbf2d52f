"""One ask's jobs in flight: its batches, their copies, and what each outcome does to them."""

from __future__ import annotations

import logging
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from core.config import ExperimentConfig
from core.keys import job_id
from core.records import BatchResult, EvaluationSetup
from dispatch.backends import Dispatcher, Outcome
from evolution.engine import PairRequest
from scheduler.exceptions import EvaluationFailed
from scheduler.store import CachedResult, EvaluationRecord, RunStore
from scheduler.stragglers import Pace

__all__ = ["MAX_LOSSES", "Batch", "Flight", "GenerationTally", "RunContext"]

log = logging.getLogger("gaitlab.scheduler")

# Losses (a vanished job, a dead worker) are not the payload's fault; they don't count as
# failed attempts, but a bound keeps a broken fleet from looping forever.
MAX_LOSSES = 20


@dataclass(frozen=True)
class RunContext:
    """What every step of driving one run needs to know about it."""

    run_id: int
    config: ExperimentConfig
    setup: EvaluationSetup
    setup_payload: dict[str, Any]
    setup_hash: str
    token: str


@dataclass
class GenerationTally:
    started: float = field(default_factory=time.monotonic)
    evaluations: int = 0
    cache_hits: int = 0
    eval_seconds: float = 0.0


@dataclass
class Batch:
    """Pairs sent as one job; a backup sends the same pairs again as a second copy."""

    requests: list[PairRequest]
    keys: list[str]
    attempt: int = 1
    losses: int = 0
    backups: int = 0
    copies: list[str] = field(default_factory=list)  # its job ids out now


class Flight:
    """The batches of one ask, on the fleet until each of its evaluations has a fitness.

    `todo` holds the ask's requests to evaluate, grouped by cache key (the same pair twice
    in one ask is evaluated once); each result found lands in `fitness`. The first result
    of a batch wins: its other copy is withdrawn, and any later outcome of that copy (or of
    an earlier attempt) is ignored.
    """

    def __init__(
        self,
        *,
        ctx: RunContext,
        store: RunStore,
        dispatcher: Dispatcher,
        pace: Pace,
        tally: GenerationTally,
        todo: Mapping[str, list[PairRequest]],
        fitness: dict[str, float],
    ) -> None:
        self.ctx = ctx
        self.store = store
        self.dispatcher = dispatcher
        self.pace = pace
        self.tally = tally
        self.todo = todo
        self.fitness = fitness
        self.batches: dict[str, Batch] = {}  # job id -> batch, for every copy out

    @property
    def open(self) -> bool:
        return bool(self.batches)

    def launch(self, batch_size: int) -> None:
        unique = [(group[0], key) for key, group in self.todo.items()]
        for start in range(0, len(unique), batch_size):
            chunk = unique[start : start + batch_size]
            self._submit(Batch([r for r, _ in chunk], [k for _, k in chunk]))

    def take(self, outcome: Outcome) -> bool:
        """Act on one outcome; True when it settled a batch (results, or a resubmission)."""
        batch = self.batches.pop(outcome.job_id, None)
        if batch is None:
            return False  # a withdrawn copy or an earlier attempt: its batch is settled
        batch.copies.remove(outcome.job_id)
        if outcome.kind != "finished" and batch.copies:
            log.info(
                "run %s: job %s %s; its other copy goes on",
                self.ctx.run_id,
                outcome.job_id,
                outcome.kind,
            )
            return False
        self._withdraw(batch)
        self._settle(outcome, batch)
        return True

    def back_up(self) -> None:
        """Send a backup of each job far past its expected time (scheduler.stragglers)."""
        dispatch = self.ctx.config.dispatch
        if dispatch.backup_tasks == 0:
            return
        running = self.dispatcher.running()
        if not running:
            return
        sizes = {
            jid: len(batch.requests)
            for jid, batch in self.batches.items()
            if jid in running and len(batch.copies) == 1 and batch.backups < dispatch.backup_tasks
        }
        for straggler in self.pace.stragglers(dispatch, running, sizes):
            batch = self.batches[straggler.job_id]
            log.warning(
                "run %s: job %s has run %.1f s, past its %.1f s; sending a backup",
                self.ctx.run_id,
                straggler.job_id,
                straggler.seconds,
                straggler.limit,
            )
            self.dispatcher.mark_straggler(straggler.job_id, limit_seconds=straggler.limit)
            batch.backups += 1
            self._submit(batch, backup=True)

    def _submit(self, batch: Batch, *, backup: bool = False) -> None:
        ctx = self.ctx
        ids = [r.id for r in batch.requests]
        jid = job_id(ctx.token, ids, batch.attempt + batch.losses * 100)
        if backup:
            jid = f"{jid}-b{batch.backups}"
        payload = {"setup": ctx.setup_payload, "items": [r.to_payload() for r in batch.requests]}
        self.store.mark_enqueued(run_id=ctx.run_id, request_ids=ids)
        self.dispatcher.submit(jid, payload)
        batch.copies.append(jid)
        self.batches[jid] = batch

    def _withdraw(self, batch: Batch) -> None:
        if batch.copies:
            for jid in batch.copies:
                self.batches.pop(jid, None)
            self.dispatcher.cancel(batch.copies)
            batch.copies = []

    def _settle(self, outcome: Outcome, batch: Batch) -> None:
        run_id = self.ctx.run_id
        if outcome.kind == "finished":
            assert outcome.result is not None
            self._ingest(BatchResult.from_payload(outcome.result), batch)
        elif outcome.kind == "lost":
            batch.losses += 1
            log.warning(
                "run %s: job %s lost (%s); sending again", run_id, outcome.job_id, outcome.error
            )
            if batch.losses > MAX_LOSSES:
                raise EvaluationFailed(f"job {outcome.job_id} lost {batch.losses} times")
            self._submit(batch)
        elif len(batch.requests) > 1:
            # A batch failed on every attempt: split it, so only the culprit fails.
            for r, k in zip(batch.requests, batch.keys, strict=True):
                self._submit(Batch([r], [k], attempt=batch.attempt + 1))
        else:
            request = batch.requests[0]
            error = outcome.error or "job failed"
            self.store.fail_evaluation(run_id=run_id, request_id=request.id, error=error)
            last = error.strip().splitlines()[-1] if error.strip() else error
            raise EvaluationFailed(f"evaluation {request.id} failed: {last}")

    def _ingest(self, result: BatchResult, batch: Batch) -> None:
        by_id = result.by_id()
        seconds = result.seconds
        if seconds is None:
            seconds = sum(item.seconds or 0.0 for item in result.results)
        self.pace.add(seconds, len(result.results))
        rows: list[EvaluationRecord] = []
        cache_rows: dict[str, CachedResult] = {}
        for request, key in zip(batch.requests, batch.keys, strict=True):
            item = by_id[request.id]
            cache_rows.setdefault(key, CachedResult(item.fitness, item.cached_result()))
            summary = item.summary()
            self.tally.eval_seconds += item.seconds or 0.0
            for twin in self.todo.get(key, [request]):
                self.fitness[twin.id] = item.fitness
                rows.append(
                    EvaluationRecord(
                        twin.id,
                        item.fitness,
                        result=summary,
                        worker=result.worker,
                        seconds=item.seconds,
                        cached=twin is not request,
                    )
                )
        self.store.cache_put(results=cache_rows)
        self.store.record_results(run_id=self.ctx.run_id, results=rows)
