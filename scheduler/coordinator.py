"""The coordinator: claims a run, drives ask → dispatch → wait → tell → persist, resumes."""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from core.keys import cache_key, run_token
from core.outages import Backoff
from core.records import EvaluationSetup
from core.runs import RunStatus
from core.settings import Settings
from db.exceptions import LeaseLost
from dispatch.backends import Dispatcher, Outcome
from evolution.engine import Champion, Coevolution, PairRequest
from scheduler.champion import whole_result
from scheduler.collector import fewer_collections
from scheduler.exceptions import DatabaseUnreachable, EvaluationFailed, RunStopped
from scheduler.flight import MAX_LOSSES, Flight, GenerationTally, RunContext
from scheduler.patience import PatientStore
from scheduler.store import ChampionRecord, PendingEvaluation, RunStore
from scheduler.stragglers import Pace

__all__ = ["DEEP_POLLS", "MAX_LOSSES", "Coordinator", "ProgressEvent"]

log = logging.getLogger("gaitlab.scheduler")

# While more jobs are out than twice the fleet, the round cannot end before the queue
# drains: the fleet is polled this many times less often (each poll, and the write of what
# it brought, costs the same for one result as for many); the last waves are polled at
# the settings' pace, so the round's end is seen as soon as before.
DEEP_POLLS = 5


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
    # The run's evaluation budget (evolution.max_evaluations), when it ends on one before
    # its generations run out: what a display should count down instead.
    budget: int | None = None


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
        self._stop: Callable[[], bool] = lambda: False  # the stop() of serve or drive
        # Every call of the store waits out a database outage (scheduler.patience).
        self.store: RunStore = PatientStore(
            store,
            backoff=Backoff(min(0.5, settings.db_retry_seconds), settings.db_retry_seconds),
            stopping=lambda: self._stop(),
        )
        self.settings = settings
        self.dispatcher = dispatcher
        self.owner = owner
        self.on_progress = on_progress or (lambda progress: None)
        self._last_renewal = 0.0
        self._pace = Pace()
        self._crowned: Champion | None = None  # the champion the store holds

    # -- the long-running service ------------------------------------------------------
    def serve(self, *, stop: Callable[[], bool], once: bool = False) -> None:
        """Claim and drive runs until `stop()`; with `once`, return when no run is queued."""
        self._stop = stop
        try:
            self._serve(stop, once)
        except DatabaseUnreachable as error:
            # Told to stop while the database is away: nothing can be released, so the
            # run's lease is left to run out, and another coordinator takes it over then.
            log.warning("stopping with the database unreachable (%s)", error)

    def _serve(self, stop: Callable[[], bool], once: bool) -> None:
        while not stop():
            run_id = self.claim()
            if run_id is None:
                if once:
                    return
                time.sleep(self.settings.poll_seconds * 5)
                continue
            try:
                self.drive(run_id, stop=stop)
            except DatabaseUnreachable:
                raise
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
        self._stop = stop
        with fewer_collections():  # a big, long-lived heap: see scheduler.collector
            return self._drive(run_id, stop)

    def _drive(self, run_id: int, stop: Callable[[], bool]) -> str:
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
        ctx = RunContext(
            run_id,
            config,
            setup,
            setup.to_payload(),
            setup_hash,
            run_token(run_id, run.created_at.isoformat(), setup_hash),
        )
        self._last_renewal = time.monotonic()
        self._pace = Pace()
        self._crowned = engine.champion()  # committed with the state it was restored from
        tally = GenerationTally()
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
                    tally = GenerationTally()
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
        # Paused, cancelled, lease lost or shutting down: the run's jobs are withdrawn from
        # the fleet, and what was in flight is gone with them (the store never held it);
        # the next coordinator to drive it replays from the last committed generation,
        # the evaluations recorded since kept. (Released as queued; a no-op if the lease
        # is no longer ours.)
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
        ctx: RunContext,
        engine: Coevolution,
        requests: Sequence[PairRequest],
        tally: GenerationTally,
    ) -> dict[str, float]:
        run_id, config = ctx.run_id, ctx.config
        payloads = {r.id: r.to_payload() for r in requests}
        keys = {r.id: cache_key(ctx.setup_hash, payloads[r.id]) for r in requests}
        generation = engine.generation
        # One transaction serves what the cache holds (and what the run recorded of this
        # ask before it was interrupted); the row keeps the pair without the request id,
        # which is the row's own. Nothing is written for the rest until its result is in.
        served = self.store.serve_ask(
            run_id=run_id,
            generation=generation,
            evaluations=[
                PendingEvaluation(r.id, keys[r.id], r.pair.to_payload()) for r in requests
            ],
        )
        fitness: dict[str, float] = {}
        for r in requests:
            kept = served.kept.get(r.id)
            if kept is not None and kept.fitness is not None:
                # Recorded before the run was interrupted: it counts as it did then (a
                # result, or a cache hit), so the generation's numbers are the
                # uninterrupted run's.
                fitness[r.id] = kept.fitness
                if kept.cached:
                    tally.cache_hits += 1
                else:
                    tally.eval_seconds += kept.seconds or 0.0
            elif keys[r.id] in served.hits:
                fitness[r.id] = served.hits[keys[r.id]]
                tally.cache_hits += 1
        tally.evaluations += len(requests)
        progress = ProgressEvent(
            run_id,
            generation,
            config.evolution.generations,
            done=len(fitness),
            total=len(requests),
            cache_hits=tally.cache_hits,
            budget=config.evolution.max_evaluations,
        )
        self.on_progress(progress)

        # The same pair twice in one ask is evaluated once.
        todo: dict[str, list[PairRequest]] = {}
        for r in requests:
            if r.id not in fitness:
                todo.setdefault(keys[r.id], []).append(r)
        flight = Flight(
            ctx=ctx,
            generation=generation,
            store=self.store,
            dispatcher=self.dispatcher,
            pace=self._pace,
            tally=tally,
            todo=todo,
            fitness=fitness,
            payloads=payloads,
            crown=math.inf if self._crowned is None else self._crowned.fitness,
        )
        workers = self.dispatcher.workers()
        flight.launch(config.dispatch.batch_size, workers)
        while flight.open:
            self._renew(run_id)
            settled = False
            wait = self.settings.poll_seconds
            if flight.jobs_out > 2 * workers:
                wait *= DEEP_POLLS
            for outcome in self.dispatcher.collect(wait):
                settled = flight.take(outcome) or settled
            flight.flush()
            if settled:
                progress.done = len(fitness)
                progress.cache_hits = tally.cache_hits
                self.on_progress(progress)
            flight.back_up()
        return fitness

    def _collect(self, run_id: int) -> list[Outcome]:
        self._renew(run_id)
        return self.dispatcher.collect(self.settings.poll_seconds)

    # -- persistence of a generation ---------------------------------------------------------
    def _commit(
        self,
        ctx: RunContext,
        engine: Coevolution,
        report: Any,
        tally: GenerationTally,
    ) -> None:
        run_id = ctx.run_id
        champion_row = None
        champion = engine.champion()
        if champion is not None:
            result, replaces = None, None
            if champion != self._crowned:  # a new one: the store keeps its whole result
                whole = whole_result(
                    ctx,
                    champion,
                    store=self.store,
                    dispatcher=self.dispatcher,
                    wait=lambda: self._collect(run_id),
                )
                result, replaces = whole.result, whole.replaces
                tally.eval_seconds += whole.seconds
            champion_row = ChampionRecord(
                generation=champion.generation,
                fitness=champion.fitness,
                programs=champion.programs,
                function_set=champion.function_set,
                sync=champion.sync_dict(),
                result=result,
                cache_key=replaces,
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
        self._crowned = champion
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
                budget=engine.config.max_evaluations,
            )
        )
