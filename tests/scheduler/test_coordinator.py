"""Every branch of the coordinator, fast: a scripted dispatcher, real SQLite, no physics.

Each scenario is compared with the uninterrupted run of the same config on a clean
dispatcher (`reference`): losses, duplicates, late and reordered outcomes must leave
the run bit for bit as it was, failures must fail it with the culprit's error.
"""

from __future__ import annotations

import random
from collections import Counter
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
from sqlalchemy import update

from core.records import EvaluationSetup
from db.models import Run
from dispatch.backends import Outcome
from evolution.engine import Coevolution
from scheduler.coordinator import MAX_LOSSES, ProgressEvent

from .bench import SEED, Bench, Reference, make_bench, same_run
from .fleet import tiny_config
from .memory_bench import MemoryBench
from .runs import make_settings
from .scripted import WORKER, Fate, Job, ScriptedDispatcher, failure_text, pair_fitness


@pytest.fixture(params=["sql", "memory"])
def bench(request: pytest.FixtureRequest, template: Path, tmp_path: Path) -> Iterator[Any]:
    """Every scripted scenario on the SQL store (SQLite) and on the in-memory one, each
    held to the SQL store's reference run."""
    if request.param == "sql":
        with make_bench(template, tmp_path) as sql:
            yield sql
    else:
        yield MemoryBench(make_settings(tmp_path))


def _first_attempt(job: Job) -> bool:
    return job.job_id.endswith("-a1")


def _split_job(reference: Reference) -> Job:
    """A job of two pairs, after generation 0: where a failure is found by splitting.

    Job ids name the run's creation time, so scripts know this job by its request ids.
    """
    return next(
        j for j in reference.jobs if len(j.request_ids) == 2 and j.request_ids[0] >= "g0001"
    )


def _is(job: Job, reference_job: Job) -> bool:
    return _first_attempt(job) and job.request_ids == reference_job.request_ids


# -- the run as it should go ---------------------------------------------------------------
def test_a_clean_run_goes_to_the_end(bench: Bench, reference: Reference) -> None:
    config = tiny_config(SEED)
    run_id = bench.new_run(config)
    dispatcher = ScriptedDispatcher()
    events: list[ProgressEvent] = []
    assert bench.drive(run_id, dispatcher, on_progress=events.append) == "finished"

    summary = bench.summary(run_id)
    generations = config.evolution.generations
    assert summary["status"] == "finished" and summary["reason"] is None
    assert summary["generation"] == generations == len(summary["stats"])
    assert summary["champion"] is not None and summary["not_done"] == []
    assert summary == reference.summary
    run = bench.run(run_id)
    assert run.lease_owner is None and run.finished_at is not None
    assert run.evaluations_done == len(summary["fitness"]) == sum(map(len, bench.store.asks))
    # Every job is one batch of the run's setup, no larger than the run's batch size.
    setup = EvaluationSetup.from_config(config).to_payload()
    assert all(j.payload["setup"] == setup for j in dispatcher.jobs)
    assert all(1 <= len(j.request_ids) <= config.dispatch.batch_size for j in dispatcher.jobs)
    assert dispatcher.configured == [config.dispatch] and dispatcher.forgotten == 1
    # Each evaluation sent once, and told the fitness its pair scores.
    rows = bench.evaluations(run_id)
    assert all(r.fitness == pair_fitness(r.payload) for r in rows.values())
    assert all(r.attempts <= 1 for r in rows.values())
    assert run.eval_seconds == 0.25 * len(dispatcher.submitted_requests())
    # The run is the engine's, seeded from the config, told those fitnesses.
    engine = Coevolution(config.evolution, config.seed)
    stats = []
    while not engine.finished:
        report = engine.tell({r.id: pair_fitness(r.to_payload()) for r in engine.ask()})
        if report is not None:
            stats.append(dict(report.stats))
    assert summary["stats"] == stats
    champion = engine.champion()
    assert champion is not None and summary["champion"][2] == champion.fitness
    reports = [e for e in events if e.report is not None]
    assert [e.generation for e in reports] == list(range(1, generations + 1))
    assert all(e.best is not None for e in reports)
    assert any(e.report is None and e.done == e.total > 0 for e in events)


def test_twins_within_one_ask_are_evaluated_once(bench: Bench) -> None:
    run_id = bench.new_run(tiny_config(SEED))
    dispatcher = ScriptedDispatcher()
    assert bench.drive(run_id, dispatcher) == "finished"

    rows = bench.evaluations(run_id)
    keys = {e.request_id: e.cache_key for ask in bench.store.asks for e in ask}
    twins_sent = 0
    for ask in bench.store.asks:
        sent = {
            keys[request_id]
            for job in dispatcher.jobs
            for request_id in job.request_ids
            if request_id in {e.request_id for e in ask}
        }
        for key, count in Counter(e.cache_key for e in ask).items():
            if count > 1 and key in sent:
                twins_sent += 1
                group = [rows[e.request_id] for e in ask if e.cache_key == key]
                assert [r.attempts for r in group].count(1) == 1  # one of them went out
                assert {r.fitness for r in group} == {group[0].fitness}
                assert sorted(r.cached for r in group) == [False] + [True] * (count - 1)
                assert all(r.worker == WORKER for r in group)
    assert twins_sent > 0, "the seed must ask for twins that are not cached yet"
    keys_sent = [keys[i] for i in dispatcher.submitted_requests()]
    assert len(keys_sent) == len(set(keys_sent))


def test_cache_hits_are_not_dispatched(bench: Bench, reference: Reference) -> None:
    first = bench.new_run(tiny_config(SEED))
    dispatcher = ScriptedDispatcher()
    assert bench.drive(first, dispatcher) == "finished"
    rows = bench.evaluations(first)
    # Within the run: a pair evaluated in an earlier ask comes from the cache.
    served = [r for r in rows.values() if r.cached and r.worker is None]
    assert served, "the seed must ask again for pairs evaluated before"
    assert all(r.attempts == 0 and r.enqueued_at is None for r in served)
    # A run's cache hits are its rows not simulated for it: served from the cache, or a
    # twin of a pair evaluated in the same ask.
    assert bench.run(first).cache_hits == sum(r.cached for r in rows.values()) > len(served)

    # A second run of the same config finds every pair in the cache: nothing is sent.
    second = bench.new_run(tiny_config(SEED))
    idle = ScriptedDispatcher(lambda job: "failed")
    assert bench.drive(second, idle) == "finished"
    assert idle.jobs == []
    a, b = bench.summary(first), bench.summary(second)
    assert (a["stats"], a["champion"]) == (b["stats"], b["champion"])
    done, hits, seconds = bench.counters(second)
    assert hits == done == reference.counters[0] and seconds == 0.0


# -- failures --------------------------------------------------------------------------------
def test_a_failing_batch_is_split_into_single_pairs(bench: Bench, reference: Reference) -> None:
    split = _split_job(reference)

    def script(job: Job) -> Fate:
        return "failed" if _is(job, split) else "finished"

    run_id = bench.new_run(tiny_config(SEED))
    dispatcher = ScriptedDispatcher(script)
    assert bench.drive(run_id, dispatcher) == "finished"
    failed = next(j for j in dispatcher.jobs if _is(j, split))
    again = [
        j for j in dispatcher.jobs[failed.index + 1 :] if j.request_ids[0] in split.request_ids
    ]
    assert [j.request_ids for j in again] == [[i] for i in split.request_ids]
    assert all(j.job_id.endswith("-a2") for j in again)
    assert bench.summary(run_id) == reference.summary
    assert bench.counters(run_id) == reference.counters


def test_the_culprit_of_a_failing_batch_fails_the_run_with_its_error(
    bench: Bench, reference: Reference
) -> None:
    split = _split_job(reference)
    sibling, culprit = split.request_ids

    def script(job: Job) -> Fate:
        return "failed" if culprit in job.request_ids else "finished"

    run_id = bench.new_run(tiny_config(SEED))
    dispatcher = ScriptedDispatcher(script)
    assert bench.drive(run_id, dispatcher) == "failed"

    run = bench.run(run_id)
    assert run.status == "failed" and run.lease_owner is None
    assert run.reason == f"evaluation {culprit} failed: RuntimeError: scripted failure of {culprit}"
    rows = bench.evaluations(run_id)
    assert rows[culprit].status == "failed"
    assert rows[culprit].error == failure_text([culprit])
    assert rows[sibling].status == "done" and rows[sibling].attempts == 2
    assert [j.request_ids for j in dispatcher.jobs_with(culprit)] == [split.request_ids, [culprit]]
    assert bench.committed(run_id) == 1  # generation 0 stays; generation 1 never closed
    assert dispatcher.forgotten == 1


def test_a_lost_job_is_sent_again_under_a_new_id_and_counted_once(
    bench: Bench, reference: Reference
) -> None:
    lost = _split_job(reference)

    def script(job: Job) -> Fate:
        return "lost" if _is(job, lost) else "finished"

    run_id = bench.new_run(tiny_config(SEED))
    dispatcher = ScriptedDispatcher(script)
    assert bench.drive(run_id, dispatcher) == "finished"
    first = next(j for j in dispatcher.jobs if _is(j, lost))
    resent = next(
        j for j in dispatcher.jobs[first.index + 1 :] if j.request_ids == lost.request_ids
    )
    assert resent.job_id == first.job_id.removesuffix("-a1") + "-a101"
    rows = bench.evaluations(run_id)
    assert [rows[i].attempts for i in lost.request_ids] == [2, 2]
    same_run(bench, run_id, reference)


def test_every_job_lost_once_still_gives_thesame_run(bench: Bench, reference: Reference) -> None:
    run_id = bench.new_run(tiny_config(SEED))
    dispatcher = ScriptedDispatcher(lambda job: "lost" if _first_attempt(job) else "finished")
    assert bench.drive(run_id, dispatcher) == "finished"
    assert len(dispatcher.jobs) == 2 * len(reference.jobs)
    same_run(bench, run_id, reference)


def test_max_losses_fail_the_run(bench: Bench, reference: Reference) -> None:
    doomed = _split_job(reference).request_ids[0]

    def script(job: Job) -> Fate:
        return "lost" if doomed in job.request_ids else "finished"

    run_id = bench.new_run(tiny_config(SEED))
    dispatcher = ScriptedDispatcher(script)
    assert bench.drive(run_id, dispatcher) == "failed"
    sent = dispatcher.jobs_with(doomed)
    assert len(sent) == MAX_LOSSES + 1 == len({j.job_id for j in sent})
    run = bench.run(run_id)
    assert run.status == "failed"
    assert run.reason == f"job {sent[-1].job_id} lost {MAX_LOSSES + 1} times"
    assert bench.evaluations(run_id)[doomed].attempts == MAX_LOSSES + 1


# -- outcomes that must not count ----------------------------------------------------------
def test_a_duplicated_outcome_counts_once(bench: Bench, reference: Reference) -> None:
    run_id = bench.new_run(tiny_config(SEED))
    dispatcher = ScriptedDispatcher(lambda job: "duplicated")
    assert bench.drive(run_id, dispatcher) == "finished"
    delivered = Counter(o.job_id for o in dispatcher.delivered)
    assert set(delivered.values()) == {2}  # every job was reported twice...
    same_run(bench, run_id, reference)  # ...and counted once
    assert all(r.attempts == 1 for r in bench.evaluations(run_id).values() if not r.cached)


@pytest.mark.parametrize("per_collect", [None, 1], ids=["same-collect", "one-by-one"])
def test_a_late_outcome_of_an_earlier_attempt_is_ignored(
    bench: Bench, reference: Reference, per_collect: int | None
) -> None:
    # Every first attempt is reported lost, and its (wrong) result turns up after all,
    # after its replacement's: in the same collect, or one by one, so that the last one
    # of an ask arrives while the coordinator waits for the next ask.
    run_id = bench.new_run(tiny_config(SEED))
    dispatcher = ScriptedDispatcher(
        lambda job: "late" if _first_attempt(job) else "finished", per_collect=per_collect
    )
    assert bench.drive(run_id, dispatcher) == "finished"
    stale = [o for o in dispatcher.delivered if o.kind == "finished" and o.job_id.endswith("-a1")]
    assert len(stale) >= len(reference.jobs) - 1  # the last one may still be on its way
    arrival = [(o.job_id, o.kind) for o in dispatcher.delivered]
    for outcome in stale:
        replacement = outcome.job_id.removesuffix("-a1") + "-a101"
        assert arrival.index((replacement, "finished")) < arrival.index(
            (outcome.job_id, "finished")
        )
    same_run(bench, run_id, reference)


def _shuffled(seed: int) -> Callable[[list[Outcome]], list[Outcome]]:
    rng = random.Random(seed)
    return lambda outcomes: rng.sample(outcomes, len(outcomes))


@pytest.mark.parametrize(
    ("order", "per_collect"),
    [
        (lambda outcomes: outcomes[::-1], None),
        (lambda outcomes: outcomes[::-1], 1),
        (_shuffled(1), 1),
        (_shuffled(2), 2),
    ],
    ids=["reversed", "reversed-one-by-one", "shuffled-one-by-one", "shuffled-two-by-two"],
)
def test_the_order_of_outcomes_does_not_change_the_run(
    bench: Bench,
    reference: Reference,
    order: Callable[[list[Outcome]], list[Outcome]],
    per_collect: int | None,
) -> None:
    run_id = bench.new_run(tiny_config(SEED))
    dispatcher = ScriptedDispatcher(order=order, per_collect=per_collect)
    assert bench.drive(run_id, dispatcher) == "finished"
    arrival = [o.job_id for o in dispatcher.delivered]
    assert arrival != [j.job_id for j in dispatcher.jobs]  # the order did change
    same_run(bench, run_id, reference)


# -- stopping and resuming ---------------------------------------------------------------------
def _stop_after(asks: int) -> Callable[[], bool]:
    calls = {"n": 0}

    def stop() -> bool:
        calls["n"] += 1
        return calls["n"] > asks

    return stop


@pytest.mark.parametrize(
    ("asks", "committed"), [(1, 1), (3, 1), (6, 2)], ids=["between", "mid-1", "mid-2"]
)
def test_stop_releases_the_run_and_the_resumed_run_is_the_uninterrupted_one(
    bench: Bench, reference: Reference, asks: int, committed: int
) -> None:
    run_id = bench.new_run(tiny_config(SEED))
    first = ScriptedDispatcher()
    assert bench.drive(run_id, first, stop=_stop_after(asks)) == "stopped"
    run = bench.run(run_id)
    assert run.status == "queued" and run.lease_owner is None and run.lease_expires_at is None
    assert bench.committed(run_id) == run.generation == committed
    assert len(bench.store.asks) == asks and first.forgotten == 1

    second = ScriptedDispatcher()
    assert bench.drive(run_id, second, owner="coordinator-b") == "finished"
    # The same run, and the same numbers: what was recorded before the stop counts as it
    # did (a result, not a cache hit).
    same_run(bench, run_id, reference)
    # The asks of the interrupted generation are replayed from the cache, not sent again.
    keys = {e.request_id: e.cache_key for ask in bench.store.asks for e in ask}
    sent_first = {keys[i] for i in first.submitted_requests()}
    assert sent_first.isdisjoint(keys[i] for i in second.submitted_requests())


def test_serve_drives_every_queued_run_and_fails_a_broken_one(sql_bench: Bench) -> None:
    bench = sql_bench  # a stored config gone bad: the SQL store's to validate
    broken = bench.new_run(tiny_config(SEED))
    good = bench.new_run(tiny_config(SEED + 1))
    with bench.sessions.begin() as session:  # a stored config that no longer validates
        session.execute(update(Run).where(Run.id == broken).values(config={"seed": -1}))
    dispatcher = ScriptedDispatcher()
    bench.coordinator(dispatcher).serve(stop=lambda: False, once=True)
    bad = bench.run(broken)
    assert bad.status == "failed" and bad.reason is not None
    assert bad.reason.startswith("coordinator error") and "seed" in bad.reason
    assert bench.run(good).status == "finished"


def test_serve_polls_until_a_run_is_queued(bench: Bench, reference: Reference) -> None:
    calls: list[int] = []
    queued: list[int] = []

    def stop() -> bool:
        calls.append(len(calls))
        if len(calls) == 2:  # submitted while the coordinator waits for work
            queued.append(bench.new_run(tiny_config(SEED)))
        return bool(queued) and bench.run(queued[0]).status == "finished"

    dispatcher = ScriptedDispatcher()
    bench.coordinator(dispatcher).serve(stop=stop)
    assert bench.summary(queued[0]) == reference.summary


def test_serve_claims_nothing_once_asked_to_stop(bench: Bench) -> None:
    run_id = bench.new_run(tiny_config(SEED))
    dispatcher = ScriptedDispatcher()
    bench.coordinator(dispatcher).serve(stop=lambda: True)
    assert bench.run(run_id).status == "queued" and dispatcher.jobs == []


def test_a_missing_run_is_reported_missing(bench: Bench) -> None:
    dispatcher = ScriptedDispatcher()
    assert bench.coordinator(dispatcher).drive(12345) == "missing"
    assert dispatcher.jobs == [] and dispatcher.configured == []


# -- the lease ---------------------------------------------------------------------------------
def _pause(bench: Bench, run_id: int) -> None:
    bench.pause(run_id)


def test_a_run_paused_while_its_jobs_run_is_not_committed(bench: Bench) -> None:
    # The lease is cleared while an ask is out: the generation's commit finds it gone.
    run_id = bench.new_run(tiny_config(SEED))

    def script(job: Job) -> Fate:
        if job.index == 0:
            _pause(bench, run_id)
        return "finished"

    dispatcher = ScriptedDispatcher(script)
    assert bench.drive(run_id, dispatcher) == "stopped"
    run = bench.run(run_id)
    assert run.status == "paused" and run.lease_owner is None  # the pause stands
    assert bench.committed(run_id) == 0 and len(bench.store.asks) == 1
    assert dispatcher.forgotten == 1


def test_a_run_taken_over_by_another_coordinator_stops_at_the_next_ask(bench: Bench) -> None:
    run_id = bench.new_run(tiny_config(SEED))

    def take_over(event: ProgressEvent) -> None:
        if event.report is None:
            return
        bench.expire_lease(run_id)  # the lease ran out and another took it
        other = bench.store.claim(owner="coordinator-b", lease_seconds=60, run_id=run_id)
        assert other == run_id

    dispatcher = ScriptedDispatcher()
    assert bench.drive(run_id, dispatcher, on_progress=take_over) == "stopped"
    run = bench.run(run_id)
    assert run.status == "running" and run.lease_owner == "coordinator-b"
    assert bench.committed(run_id) == 1 and len(bench.store.asks) == 1


def test_a_lease_lost_while_waiting_stops_at_the_next_heartbeat(
    template: Path, tmp_path: Path
) -> None:
    with make_bench(template, tmp_path, GAITLAB_HEARTBEAT_SECONDS=0.15) as bench:
        run_id = bench.new_run(tiny_config(SEED))

        def script(job: Job) -> Fate:
            if job.index == 0:
                _pause(bench, run_id)
                return "held"  # the job never reports: only the heartbeat notices
            return "finished"

        dispatcher = ScriptedDispatcher(script)
        assert bench.drive(run_id, dispatcher) == "stopped"
        # It stopped while it waited for the held job (after at least one poll; how many
        # polls fit in a heartbeat depends on the machine's load), and withdrew it.
        assert dispatcher.collects >= 1 and dispatcher.pending() == 0
        assert bench.run(run_id).status == "paused" and bench.committed(run_id) == 0
