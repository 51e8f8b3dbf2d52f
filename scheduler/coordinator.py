"""The coordinator: claims a run, drives ask → dispatch → wait → tell → persist, resumes."""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from core.config import ExperimentConfig
from core.keys import cache_key, job_id, run_token
from core.records import BatchResult, EvaluationSetup
from core.settings import Settings
from db.exceptions import LeaseLost
from db.models import RunStatus
from dispatch.backends import Dispatcher, Outcome
from evolution.engine import Coevolution, PairRequest
from scheduler.exceptions import EvaluationFailed, RunStopped
from scheduler.store import (
    CachedResult,
    ChampionRecord,
    EvaluationRecord,
    PendingEvaluation,
    RunStore,
)

__all__ = ["Coordinator", "ProgressEvent"]

log = logging.getLogger("gaitlab.scheduler")

# Losses (a vanished job, a dead worker) are not the payload's fault; they don't count as
# failed attempts, but a bound keeps a broken fleet from looping forever.
MAX_LOSSES = 20


@dataclass
class ProgressEvent:
    """What a progress display needs after every ingested batch and every generation."""

    run_id: int
    generation: int
    generations: int
    done: int = 0
    total: int = 0
    cache_hits: int = 0
    best: float | None = None
    report: Any = None


@dataclass
class _Batch:
    requests: list[PairRequest]
    keys: list[str]
    attempt: int = 1
    losses: int = 0


@dataclass(frozen=True)
class _RunContext:
    """What every step of driving one run needs to know about it."""

    run_id: int
    config: ExperimentConfig
    setup: EvaluationSetup
    setup_payload: dict[str, Any]
    setup_hash: str
    token: str


@dataclass
class _GenerationTally:
    started: float = field(default_factory=time.monotonic)
    evaluations: int = 0
    cache_hits: int = 0
    eval_seconds: float = 0.0


class Coordinator:
    """Drives claimed runs to the end; the run store is the system of record."""

    def __init__(
        self,
        *,
        store: RunStore,
        settings: Settings,
        dispatcher: Dispatcher,
        owner: str,
        on_progress: Callable[[ProgressEvent], None] | None = None,
    ) -> None:
        self.store = store
        self.settings = settings
        self.dispatcher = dispatcher
        self.owner = owner
        self.on_progress = on_progress or (lambda progress: None)
        self._last_renewal = 0.0

    # -- the long-running service ------------------------------------------------------
    def serve(self, *, stop: Callable[[], bool], once: bool = False) -> None:
        """Claim and drive runs until `stop()`; with `once`, return when no run is queued."""
        while not stop():
            run_id = self.claim()
            if run_id is None:
                if once:
                    return
                time.sleep(self.settings.poll_seconds * 5)
                continue
            try:
                self.drive(run_id, stop=stop)
            except Exception as error:  # noqa: BLE001 - one bad run must not stop the service
                log.exception("run %s: coordinator error", run_id)
                self._release(run_id, RunStatus.FAILED, f"coordinator error: {error!r}"[:2000])

    def claim(self, run_id: int | None = None) -> int | None:
        return self.store.claim(
            owner=self.owner, lease_seconds=self.settings.lease_seconds, run_id=run_id
        )

    # -- one run -----------------------------------------------------------------------
    def drive(self, run_id: int, *, stop: Callable[[], bool] = lambda: False) -> str:
        """Drive a run this coordinator holds the lease of; returns the run's final status."""
        run = self.store.load(run_id=run_id)
        if run is None:
            return "missing"
        config, saved = run.config, run.engine_state
        if saved is None:
            engine = Coevolution(config.evolution, config.seed)
        else:
            engine = Coevolution.restore(saved.state)
            log.info("run %s: resuming after generation %s", run_id, saved.generation)
        self.dispatcher.configure(config.dispatch)
        setup = EvaluationSetup.from_config(config)
        setup_hash = setup.digest()
        ctx = _RunContext(
            run_id,
            config,
            setup,
            setup.to_payload(),
            setup_hash,
            run_token(run_id, run.created_at.isoformat(), setup_hash),
        )
        self._last_renewal = time.monotonic()
        tally = _GenerationTally()
        try:
            while not engine.finished:
                if stop():
                    raise RunStopped("coordinator stopping")
                self._renew(run_id, force=True)
                requests = engine.ask()
                fitness = self._evaluate(ctx, engine, requests, tally)
                report = engine.tell(fitness)
                if report is not None:
                    self._commit(ctx, engine, report, tally)
                    tally = _GenerationTally()
        except (RunStopped, LeaseLost) as stopped:
            log.info("run %s: stopped driving (%s)", run_id, stopped)
            self._abandon(run_id)
            return "stopped"
        except EvaluationFailed as failed:
            log.error("run %s failed: %s", run_id, failed)
            self._release(run_id, RunStatus.FAILED, str(failed))
            return RunStatus.FAILED.value
        self._release(run_id, RunStatus.FINISHED, None)
        return RunStatus.FINISHED.value

    def _release(self, run_id: int, status: RunStatus, reason: str | None) -> None:
        self.dispatcher_reset()
        self.store.release(run_id=run_id, owner=self.owner, status=status, reason=reason)

    def _abandon(self, run_id: int) -> None:
        # Paused, cancelled, lease lost or shutting down: outstanding work is dropped; the
        # next coordinator to drive the run replays from the last committed generation.
        self.dispatcher_reset()
        self.store.release(run_id=run_id, owner=self.owner, status=RunStatus.QUEUED)

    def dispatcher_reset(self) -> None:
        self.dispatcher.forget_all()

    def _renew(self, run_id: int, *, force: bool = False) -> None:
        now = time.monotonic()
        if not force and now - self._last_renewal < self.settings.heartbeat_seconds:
            return
        ok = self.store.renew(
            run_id=run_id, owner=self.owner, lease_seconds=self.settings.lease_seconds
        )
        if not ok:
            raise LeaseLost(run_id, self.owner)
        self._last_renewal = now

    # -- evaluation of one ask -----------------------------------------------------------
    def _evaluate(
        self,
        ctx: _RunContext,
        engine: Coevolution,
        requests: Sequence[PairRequest],
        tally: _GenerationTally,
    ) -> dict[str, float]:
        run_id, config = ctx.run_id, ctx.config
        payloads = [r.to_payload() for r in requests]
        keys = [cache_key(ctx.setup_hash, p) for p in payloads]
        fitness: dict[str, float] = {}
        generation = engine.generation
        self.store.add_evaluations(
            run_id=run_id,
            generation=generation,
            evaluations=[
                PendingEvaluation(r.id, k, p)
                for r, k, p in zip(requests, keys, payloads, strict=True)
            ],
        )
        hits = self.store.cached(keys=sorted(set(keys)))
        cached_rows = []
        for r, k in zip(requests, keys, strict=True):
            if k in hits:
                fitness[r.id] = float(hits[k].fitness)
                cached_rows.append(EvaluationRecord(r.id, fitness[r.id], cached=True))
        if cached_rows:
            self.store.record_results(run_id=run_id, results=cached_rows)
        tally.cache_hits += len(cached_rows)
        tally.evaluations += len(requests)
        progress = ProgressEvent(
            run_id,
            generation,
            config.evolution.generations,
            done=len(fitness),
            total=len(requests),
            cache_hits=tally.cache_hits,
        )
        self.on_progress(progress)

        # The same pair twice in one ask is evaluated once.
        todo: dict[str, list[PairRequest]] = {}
        for r, k in zip(requests, keys, strict=True):
            if r.id not in fitness:
                todo.setdefault(k, []).append(r)
        unique = [(group[0], k) for k, group in todo.items()]
        size = config.dispatch.batch_size
        batches: dict[str, _Batch] = {}
        for start in range(0, len(unique), size):
            chunk = unique[start : start + size]
            batch = _Batch([r for r, _ in chunk], [k for _, k in chunk])
            self._submit(ctx, batch, batches)

        while batches:
            self._renew(run_id)
            for outcome in self.dispatcher.collect(self.settings.poll_seconds):
                sent = batches.pop(outcome.job_id, None)
                if sent is None:
                    continue  # a job of an earlier attempt: its evaluations are settled
                self._settle(ctx, outcome, sent, batches, todo, fitness, tally)
                progress.done = len(fitness)
                progress.cache_hits = tally.cache_hits
                self.on_progress(progress)
        return fitness

    def _submit(self, ctx: _RunContext, batch: _Batch, batches: dict[str, _Batch]) -> None:
        ids = [r.id for r in batch.requests]
        jid = job_id(ctx.token, ids, batch.attempt + batch.losses * 100)
        payload = {"setup": ctx.setup_payload, "items": [r.to_payload() for r in batch.requests]}
        self.store.mark_enqueued(run_id=ctx.run_id, request_ids=ids)
        self.dispatcher.submit(jid, payload)
        batches[jid] = batch

    def _settle(
        self,
        ctx: _RunContext,
        outcome: Outcome,
        batch: _Batch,
        batches: dict[str, _Batch],
        todo: dict[str, list[PairRequest]],
        fitness: dict[str, float],
        tally: _GenerationTally,
    ) -> None:
        run_id = ctx.run_id
        if outcome.kind == "finished":
            assert outcome.result is not None
            self._ingest(
                run_id, BatchResult.from_payload(outcome.result), batch, todo, fitness, tally
            )
        elif outcome.kind == "lost":
            batch.losses += 1
            log.warning(
                "run %s: job %s lost (%s); sending again", run_id, outcome.job_id, outcome.error
            )
            if batch.losses > MAX_LOSSES:
                raise EvaluationFailed(f"job {outcome.job_id} lost {batch.losses} times")
            self._submit(ctx, batch, batches)
        elif len(batch.requests) > 1:
            # A batch failed on every attempt: split it, so only the culprit fails.
            for r, k in zip(batch.requests, batch.keys, strict=True):
                self._submit(ctx, _Batch([r], [k], attempt=batch.attempt + 1), batches)
        else:
            request = batch.requests[0]
            error = outcome.error or "job failed"
            self.store.fail_evaluation(run_id=run_id, request_id=request.id, error=error)
            last = error.strip().splitlines()[-1] if error.strip() else error
            raise EvaluationFailed(f"evaluation {request.id} failed: {last}")

    def _ingest(
        self,
        run_id: int,
        result: BatchResult,
        batch: _Batch,
        todo: dict[str, list[PairRequest]],
        fitness: dict[str, float],
        tally: _GenerationTally,
    ) -> None:
        by_id = result.by_id()
        rows: list[EvaluationRecord] = []
        cache_rows: dict[str, CachedResult] = {}
        for request, key in zip(batch.requests, batch.keys, strict=True):
            item = by_id[request.id]
            cache_rows.setdefault(key, CachedResult(item.fitness, item.cached_result()))
            summary = item.summary()
            tally.eval_seconds += item.seconds or 0.0
            for twin in todo.get(key, [request]):
                fitness[twin.id] = item.fitness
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
        self.store.record_results(run_id=run_id, results=rows)

    # -- persistence of a generation ---------------------------------------------------------
    def _commit(
        self,
        ctx: _RunContext,
        engine: Coevolution,
        report: Any,
        tally: _GenerationTally,
    ) -> None:
        run_id = ctx.run_id
        champion_row = None
        champion = engine.champion()
        if champion is not None:
            key = cache_key(ctx.setup_hash, champion.pair.to_payload())
            hit = self.store.cached(keys=[key]).get(key)
            champion_row = ChampionRecord(
                generation=champion.generation,
                fitness=champion.fitness,
                programs=champion.programs,
                function_set=champion.function_set,
                sync=champion.sync_dict(),
                result=None if hit is None else hit.result,
            )
        self.store.commit_generation(
            run_id=run_id,
            owner=self.owner,
            generation=report.generation,
            stats=dict(report.stats),
            individuals=engine.population_snapshot(),
            champion=champion_row,
            engine_state=engine.state(),
            evaluations=tally.evaluations,
            cache_hits=tally.cache_hits,
            eval_seconds=tally.eval_seconds,
            seconds=time.monotonic() - tally.started,
        )
        self.on_progress(
            ProgressEvent(
                run_id,
                report.generation + 1,
                engine.config.generations,
                done=tally.evaluations,
                total=tally.evaluations,
                cache_hits=tally.cache_hits,
                best=None if champion is None else champion.fitness,
                report=report,
            )
        )
