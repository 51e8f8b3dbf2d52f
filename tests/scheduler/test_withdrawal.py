"""A run the coordinator stops driving frees the fleet: its jobs are withdrawn, and what
was in flight leaves no row (an evaluation is written once, finished). Fast: a scripted
dispatcher, real SQLite.

Paused, cancelled or failed, nothing of it is left out and nothing unfinished is
recorded (and a paused run, resumed, asks them again: the run is the uninterrupted one
bit for bit, its numbers included); lost to another coordinator, they are that
coordinator's to evaluate.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from db.models import EvaluationStatus, RunStatus

from .bench import SEED, Bench, Reference, make_bench, same_run
from .fleet import tiny_config
from .memory_bench import MemoryBench
from .runs import make_settings
from .scripted import Fate, Job, ScriptedDispatcher


@pytest.fixture(params=["sql", "memory"])
def quick(request: pytest.FixtureRequest, template: Path, tmp_path: Path) -> Iterator[Any]:
    """A bench whose coordinator renews its lease (and so notices a pause) every 0.15 s, on
    the SQL store (SQLite) and on the in-memory one."""
    heartbeat = {"GAITLAB_HEARTBEAT_SECONDS": 0.15}
    if request.param == "sql":
        with make_bench(template, tmp_path, **heartbeat) as bench:
            yield bench
    else:
        yield MemoryBench(make_settings(tmp_path, **heartbeat))


def _act(bench: Bench, run_id: int, action: str) -> None:
    bench.act(run_id, action)


def _statuses(bench: Bench, run_id: int) -> Counter[str]:
    return Counter(str(row.status) for row in bench.evaluations(run_id).values())


def _mid_ask(bench: Bench, action: Callable[[], None]) -> Callable[[Job], Fate]:
    """The first ask finishes; in a later one, its first job finishes and the rest stay
    out (held), `action` striking as the first of them is sent; from then on every job is
    held, so the coordinator notices at its next heartbeat with jobs still out."""
    first_of: dict[int, int] = {}
    struck: list[bool] = []

    def script(job: Job) -> Fate:
        ask = len(bench.store.asks)
        first = first_of.setdefault(ask, job.index)
        if not struck and (ask < 2 or job.index == first):
            return "finished"
        if not struck:
            struck.append(True)
            action()
        return "held"

    return script


def test_a_paused_run_withdraws_its_jobs_records_nothing_unfinished_and_resumes_bit_for_bit(
    quick: Bench, reference: Reference
) -> None:
    run_id = quick.new_run(tiny_config(SEED))
    first = ScriptedDispatcher(_mid_ask(quick, lambda: _act(quick, run_id, "pause")))
    assert quick.drive(run_id, first) == "stopped"
    held = [j.job_id for j in first.jobs if first.fates[j.job_id] == "held"]
    assert held and first.cancelled == held  # every job still out was withdrawn, once
    assert first.pending() == 0  # nothing of the run is left out
    assert quick.run(run_id).status == RunStatus.PAUSED
    rows = quick.evaluations(run_id)
    withdrawn = {i for j in first.jobs if j.job_id in held for i in j.request_ids}
    assert withdrawn.isdisjoint(rows)  # what was in flight has no row
    assert set(_statuses(quick, run_id)) == {"done"}

    # Resumed: the interrupted ask is asked again; what was done before the pause counts
    # as it did, so the run and its numbers are the uninterrupted run's.
    _act(quick, run_id, "resume")
    second = ScriptedDispatcher()
    assert quick.drive(run_id, second, owner="coordinator-b") == "finished"
    same_run(quick, run_id, reference)
    rows = quick.evaluations(run_id)
    assert all(rows[i].status == EvaluationStatus.DONE for i in withdrawn)
    assert all(rows[i].attempts == 1 and rows[i].error is None for i in withdrawn)


def test_a_cancelled_run_leaves_nothing_out_and_nothing_unfinished(quick: Bench) -> None:
    run_id = quick.new_run(tiny_config(SEED))
    dispatcher = ScriptedDispatcher(_mid_ask(quick, lambda: _act(quick, run_id, "cancel")))
    assert quick.drive(run_id, dispatcher) == "stopped"
    run = quick.run(run_id)
    assert run.status == RunStatus.CANCELLED and run.lease_owner is None
    held = [j.job_id for j in dispatcher.jobs if dispatcher.fates[j.job_id] == "held"]
    assert dispatcher.cancelled == held and dispatcher.pending() == 0
    rows = quick.evaluations(run_id)
    assert rows and set(_statuses(quick, run_id)) == {"done"}
    assert {i for j in dispatcher.jobs if j.job_id in held for i in j.request_ids}.isdisjoint(rows)


def test_a_run_taken_over_leaves_its_flight_to_the_new_owner(quick: Bench) -> None:
    run_id = quick.new_run(tiny_config(SEED))

    def take_over() -> None:
        quick.expire_lease(run_id)  # the lease ran out and another took it
        assert quick.store.claim(owner="coordinator-b", lease_seconds=60, run_id=run_id)

    dispatcher = ScriptedDispatcher(_mid_ask(quick, take_over))
    assert quick.drive(run_id, dispatcher) == "stopped"
    held = [j.job_id for j in dispatcher.jobs if dispatcher.fates[j.job_id] == "held"]
    assert dispatcher.cancelled == held  # our copies are withdrawn...
    run = quick.run(run_id)
    assert run.status == RunStatus.RUNNING and run.lease_owner == "coordinator-b"
    rows = quick.evaluations(run_id)
    held_ids = [i for j in dispatcher.jobs if j.job_id in held for i in j.request_ids]
    assert not set(held_ids) & set(rows)  # ...and no row says anything of them


def test_a_failed_run_records_its_failure_and_nothing_of_what_was_out(quick: Bench) -> None:
    # The first ask's first job stays out; its second job holds the culprit, which fails
    # on every attempt (and again alone, once its batch is split).
    run_id = quick.new_run(tiny_config(SEED))
    culprit: list[str] = []

    def script(job: Job) -> Fate:
        if job.index == 0:
            return "held"
        if job.index == 1:
            culprit.append(job.request_ids[-1])
        return "failed" if culprit[0] in job.request_ids else "finished"

    dispatcher = ScriptedDispatcher(script)
    assert quick.drive(run_id, dispatcher) == "failed"
    out = dispatcher.jobs[0]
    assert dispatcher.cancelled == [out.job_id] and dispatcher.pending() == 0
    rows = quick.evaluations(run_id)
    assert rows[culprit[0]].status == EvaluationStatus.FAILED
    assert set(out.request_ids).isdisjoint(rows)
    assert _statuses(quick, run_id)["failed"] == 1
