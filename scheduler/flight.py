"""One ask's jobs in flight: its batches, their copies, and what each outcome does to them."""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Mapping, Sequence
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

__all__ = ["MAX_LOSSES", "Batch", "Flight", "GenerationTally", "RunContext", "guided_sizes"]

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
    best: float = math.inf  # the lowest fitness a worker returned in this generation


def guided_sizes(count: int, batch_size: int, workers: int) -> list[int]:
    """The sizes of the jobs `count` evaluations are cut into for `workers`, in queue order.

    Guided self-scheduling (Polychronopoulos & Kuck 1987, "Guided self-scheduling: a
    practical scheduling scheme for parallel supercomputers"): each job takes
    ceil(remaining / workers) evaluations, at most `batch_size`. Full batches while the
    queue is deep, smaller ones as it drains, single evaluations last: the generation's
    tail is one evaluation long, not one batch, and no worker idles while another finishes
    a full batch. With one worker it is plain chunking.
    """
    sizes: list[int] = []
    remaining, workers = count, max(1, workers)
    while remaining > 0:
        size = max(1, min(batch_size, -(-remaining // workers)))
        sizes.append(size)
        remaining -= size
    return sizes


@dataclass
class Batch:
    """Pairs sent as one job; a backup sends the same pairs again as a second copy."""

    requests: list[PairRequest]
    keys: list[str]
    attempt: int = 1
    losses: int = 0
    backups: int = 0
    sends: int = 0  # times its pairs went out: attempts, resends after losses, backups
    copies: list[str] = field(default_factory=list)  # its job ids out now


class Flight:
    """The batches of one ask, on the fleet until each of its evaluations has a fitness.

    `todo` holds the ask's requests to evaluate, grouped by cache key (the same pair twice
    in one ask is evaluated once); each result found lands in `fitness`, and its rows wait
    in the flight until `flush` writes every result of a poll in one transaction. What is
    in flight is nowhere else but on the queue: the store records an evaluation once,
    finished. The first
    result of a batch wins: its other copy is withdrawn, and any later outcome of that copy
    (or of an earlier attempt) is ignored.

    Workers send a trajectory back only with their batch's best result. The cache keeps a
    summary of each result, except for one that may become the run's champion (below
    `crown`, the champion's fitness when the generation began, and the generation's best so
    far): that one is cached whole, so the champion's trajectory is at hand at the commit,
    even for a run resumed after a crash.
    """

    def __init__(
        self,
        *,
        ctx: RunContext,
        generation: int,
        store: RunStore,
        dispatcher: Dispatcher,
        pace: Pace,
        tally: GenerationTally,
        todo: Mapping[str, list[PairRequest]],
        fitness: dict[str, float],
        payloads: Mapping[str, dict[str, Any]],
        crown: float = math.inf,
    ) -> None:
        self.ctx = ctx
        self.generation = generation
        self.store = store
        self.dispatcher = dispatcher
        self.pace = pace
        self.tally = tally
        self.todo = todo
        self.fitness = fitness
        self.payloads = payloads  # request id -> its job item
        self.crown = crown
        self.batches: dict[str, Batch] = {}  # job id -> batch, for every copy out
        self._rows: list[EvaluationRecord] = []  # ingested, not yet written
        self._cache: dict[str, CachedResult] = {}

    @property
    def open(self) -> bool:
        return bool(self.batches)

    @property
    def jobs_out(self) -> int:
        """Jobs (copies) sent and not reported yet."""
        return len(self.batches)

    def launch(self, batch_size: int, workers: int = 1) -> None:
        """Send the ask's evaluations, cut by `guided_sizes`, in one submit."""
        unique = [(group[0], key) for key, group in self.todo.items()]
        batches, start = [], 0
        for size in guided_sizes(len(unique), batch_size, workers):
            chunk = unique[start : start + size]
            batches.append(Batch([r for r, _ in chunk], [k for _, k in chunk]))
            start += size
        self._submit(batches)

    def flush(self) -> None:
        """Write the results ingested since the last flush: their rows (one multi-row
        insert: an evaluation is written once, finished) and the cache, one transaction."""
        if self._rows or self._cache:
            self.store.record_results(run_id=self.ctx.run_id, results=self._rows, cache=self._cache)
            self._rows, self._cache = [], {}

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
        """Send a backup of each job far past its expected time (scheduler.stragglers),
        once none of the ask's jobs waits for a worker.

        MapReduce sends backups "when a MapReduce operation is close to completion": a
        backup sent while jobs still wait joins the end of the queue, and the straggler
        has most often ended by the time a worker takes it (on a loaded machine every job
        looks slow, and each would get one). Once every job out has started, a backup
        goes to a worker that would otherwise idle.
        """
        dispatch = self.ctx.config.dispatch
        if dispatch.backup_tasks == 0:
            return
        running = self.dispatcher.running()
        if not running or any(jid not in running for jid in self.batches):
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
            self._submit([batch], backup=True)

    def _submit(self, batches: Sequence[Batch], *, backup: bool = False) -> None:
        ctx = self.ctx
        jobs = []
        for batch in batches:
            ids = [r.id for r in batch.requests]
            jid = job_id(ctx.token, ids, batch.attempt + batch.losses * 100)
            if backup:
                jid = f"{jid}-b{batch.backups}"
            items = [self.payloads[r.id] for r in batch.requests]
            jobs.append((jid, {"setup": ctx.setup_payload, "items": items, "trajectories": "best"}))
            batch.copies.append(jid)
            batch.sends += 1
            self.batches[jid] = batch
        self.dispatcher.submit_many(jobs)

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
                error = f"job {outcome.job_id} lost {batch.losses} times"
                self._fail(batch, error)
                raise EvaluationFailed(error)
            self._submit([batch])
        elif len(batch.requests) > 1:
            # A batch failed on every attempt: split it, so only the culprit fails.
            self._submit(
                [
                    Batch([r], [k], attempt=batch.attempt + 1, sends=batch.sends)
                    for r, k in zip(batch.requests, batch.keys, strict=True)
                ]
            )
        else:
            request = batch.requests[0]
            error = outcome.error or "job failed"
            self._fail(batch, error)
            last = error.strip().splitlines()[-1] if error.strip() else error
            raise EvaluationFailed(f"evaluation {request.id} failed: {last}")

    def _fail(self, batch: Batch, error: str) -> None:
        # The batch's pairs are written failed, with what came in before (which counts,
        # and is cached); the run fails.
        for request, key in zip(batch.requests, batch.keys, strict=True):
            self._rows.append(
                EvaluationRecord(
                    request.id,
                    self.generation,
                    key,
                    request.pair.to_payload(),
                    None,
                    attempts=batch.sends,
                    error=error,
                )
            )
        self.flush()

    def _ingest(self, result: BatchResult, batch: Batch) -> None:
        by_id = result.by_id()
        seconds = result.seconds
        if seconds is None:
            seconds = sum(item.seconds or 0.0 for item in result.results)
        self.pace.add(seconds, len(result.results))
        for request, key in zip(batch.requests, batch.keys, strict=True):
            item = by_id[request.id]
            contender = item.fitness <= self.tally.best
            self.tally.best = min(self.tally.best, item.fitness)
            whole = contender and item.fitness < self.crown and item.has_trajectory
            summary = item.summary()
            cached = item.cached_result() if whole else summary
            self._cache.setdefault(key, CachedResult(item.fitness, cached))
            self.tally.eval_seconds += item.seconds or 0.0
            for twin in self.todo.get(key, [request]):
                self.fitness[twin.id] = item.fitness
                if twin is not request:
                    # Not simulated for it: a cache hit, as its row says (cached), so a
                    # generation's hits are its cached rows, however it was driven.
                    self.tally.cache_hits += 1
                self._rows.append(
                    EvaluationRecord(
                        twin.id,
                        self.generation,
                        key,
                        twin.pair.to_payload(),
                        item.fitness,
                        result=summary,
                        worker=result.worker,
                        seconds=item.seconds,
                        cached=twin is not request,
                        attempts=batch.sends if twin is request else 0,
                    )
                )
