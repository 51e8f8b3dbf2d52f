"""Backup tasks for stragglers: the pace, the rule, and the coordinator's side of it, fast.

Time is the scripted dispatcher's virtual clock (one second per collect); the rule's
defaults (a limit of max(10 s, 4 × median seconds per evaluation × evaluations)) apply.
"""

from __future__ import annotations

from typing import Any

import pytest

from core.config import DispatchConfig
from scheduler.stragglers import MIN_JOBS, Pace, Straggler

from .bench import SEED, Bench, Reference, same_run
from .fleet import tiny_config
from .scripted import WORKER, Fate, Job, ScriptedDispatcher

DEFAULT = DispatchConfig()


# -- the pace and the rule ---------------------------------------------------------------------
def test_the_pace_is_the_median_once_enough_jobs_finished() -> None:
    pace = Pace()
    for seconds, evaluations in [(1.0, 4), (100.0, 2)]:  # one straggler among them
        pace.add(seconds, evaluations)
    assert MIN_JOBS == 3 and pace.per_evaluation() is None
    assert pace.limit(DEFAULT, 4) is None  # no pace yet: nothing is judged
    pace.add(None, 4)  # a result without timing says nothing
    pace.add(2.0, 0)
    assert pace.per_evaluation() is None
    pace.add(1.5, 4)
    assert pace.per_evaluation() == 0.375  # the median of 0.25, 0.375 and 50
    assert pace.limit(DEFAULT, 4) == 10.0  # the floor
    assert pace.limit(DEFAULT, 40) == 4.0 * 0.375 * 40
    assert pace.limit(DispatchConfig(backup_factor=2.0, backup_floor=1.0), 4) == 3.0
    assert pace.limit(DispatchConfig(backup_tasks=0), 40) is None


def test_the_pace_follows_a_window_of_recent_jobs() -> None:
    pace = Pace(window=3)
    for seconds in [9.0, 9.0, 9.0, 1.0, 1.0]:
        pace.add(seconds, 1)
    assert pace.per_evaluation() == 1.0


def test_stragglers_are_the_running_jobs_past_their_limit_longest_first() -> None:
    pace = Pace()
    for _ in range(MIN_JOBS):
        pace.add(1.0, 1)
    rule = DispatchConfig(backup_factor=2.0, backup_floor=1.0)
    running = {"a": 3.0, "b": 7.0, "c": 1.5, "d": 50.0, "e": 9.0}
    sizes = {"a": 1, "b": 2, "c": 1, "e": 4}  # d may get no (further) backup
    assert pace.stragglers(rule, running, sizes) == [
        Straggler("e", 9.0, 8.0),
        Straggler("b", 7.0, 4.0),
        Straggler("a", 3.0, 2.0),
    ]


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("backup_tasks", -1),
        ("backup_tasks", 6),
        ("backup_factor", 1.0),
        ("backup_floor", 0.5),
    ],
)
def test_the_rule_is_bounded(field: str, value: Any) -> None:
    from pydantic import ValidationError

    with pytest.raises(ValidationError):
        DispatchConfig(**{field: value})


# -- the coordinator ---------------------------------------------------------------------------
def _straggling(reference: Reference) -> Job:
    """A two-pair job after generation 0 (enough jobs have finished by then for a pace)."""
    return next(
        j for j in reference.jobs if len(j.request_ids) == 2 and j.request_ids[0] >= "g0001"
    )


def _script(target: Job, original: Fate, **copies: Fate) -> Any:
    """`original` for the first attempt of `target`'s pairs; its backups by their suffix
    (b1=..., b2=...); every other job finishes."""

    def script(job: Job) -> Fate:
        if job.request_ids != target.request_ids:
            return "finished"
        suffix = job.job_id.rpartition("-")[2]
        if suffix == "a1":
            return original
        return copies.get(suffix, "finished")

    return script


def test_a_hung_job_gets_a_backup_and_the_run_is_the_uninterrupted_one(
    bench: Bench, reference: Reference
) -> None:
    target = _straggling(reference)
    run_id = bench.new_run(tiny_config(SEED))
    dispatcher = ScriptedDispatcher(_script(target, "hung"))
    assert bench.drive(run_id, dispatcher) == "finished"
    hung = next(j for j in dispatcher.jobs if j.request_ids == target.request_ids)
    backup = dispatcher.jobs[dispatcher.jobs.index(hung) + 1 :]
    backup = [j for j in backup if j.request_ids == target.request_ids]
    assert [j.job_id for j in backup] == [f"{hung.job_id}-b1"]
    assert dispatcher.stragglers == [(hung.job_id, DEFAULT.backup_floor)]
    assert hung.job_id in dispatcher.cancelled  # the first result won: the hung copy goes
    rows = bench.evaluations(run_id)
    assert all(rows[i].attempts == 2 and rows[i].worker == WORKER for i in target.request_ids)
    same_run(bench, run_id, reference)  # counters included: the result counted once


def test_a_copy_reporting_after_the_winner_is_ignored(bench: Bench, reference: Reference) -> None:
    # The original is slow: its result (wrong, so counting it would show) arrives after
    # its backup's, although it was withdrawn: a result already on its way.
    target = _straggling(reference)
    run_id = bench.new_run(tiny_config(SEED))
    dispatcher = ScriptedDispatcher(_script(target, "slow"), slow_seconds=12.0)
    assert bench.drive(run_id, dispatcher) == "finished"
    slow = next(j for j in dispatcher.jobs if j.request_ids == target.request_ids)
    arrival = [(o.job_id, o.kind) for o in dispatcher.delivered]
    assert arrival.index((f"{slow.job_id}-b1", "finished")) < arrival.index(
        (slow.job_id, "finished")
    )
    same_run(bench, run_id, reference)


def test_an_original_finishing_first_withdraws_its_backup(
    bench: Bench, reference: Reference
) -> None:
    target = _straggling(reference)
    run_id = bench.new_run(tiny_config(SEED))
    # The backup is never served (held on the queue); the slow original's result is right.
    dispatcher = ScriptedDispatcher(
        _script(target, "slow", b1="held"), slow_seconds=14.0, slow_offset=0.0
    )
    assert bench.drive(run_id, dispatcher) == "finished"
    slow = next(j for j in dispatcher.jobs if j.request_ids == target.request_ids)
    assert f"{slow.job_id}-b1" in dispatcher.cancelled
    same_run(bench, run_id, reference)


def test_a_lost_backup_leaves_the_original_running_and_a_second_one_goes(
    bench: Bench, reference: Reference
) -> None:
    target = _straggling(reference)
    run_id = bench.new_run(tiny_config(SEED, **{"dispatch.backup_tasks": 2}))
    dispatcher = ScriptedDispatcher(_script(target, "hung", b1="lost", b2="finished"))
    assert bench.drive(run_id, dispatcher) == "finished"
    sent = [j.job_id for j in dispatcher.jobs if j.request_ids == target.request_ids]
    assert [s.rpartition("-")[2] for s in sent] == ["a1", "b1", "b2"]
    assert dispatcher.cancelled == [sent[0]]
    same_run(bench, run_id, reference)


def test_without_backups_a_straggler_is_waited_for(bench: Bench, reference: Reference) -> None:
    target = _straggling(reference)
    run_id = bench.new_run(tiny_config(SEED, **{"dispatch.backup_tasks": 0}))
    dispatcher = ScriptedDispatcher(_script(target, "slow"), slow_seconds=20.0, slow_offset=0.0)
    assert bench.drive(run_id, dispatcher) == "finished"
    assert dispatcher.stragglers == [] and dispatcher.cancelled == []
    assert len([j for j in dispatcher.jobs if j.request_ids == target.request_ids]) == 1
    same_run(bench, run_id, reference)


class _Watched(ScriptedDispatcher):
    """Notes, at each backup sent, the run's jobs still waiting (sent, not started)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.waiting_at_backup: list[int] = []

    def submit_many(self, jobs: Any) -> None:
        if any(job_id.rpartition("-")[2].startswith("b") for job_id, _ in jobs):
            running = self.running()
            self.waiting_at_backup.append(len([j for j in self._open if j not in running]))
        super().submit_many(jobs)


def test_a_backup_waits_until_no_job_of_the_ask_waits(bench: Bench, reference: Reference) -> None:
    # A job per pair and one result per collect (a virtual second): the ask's other jobs
    # drain slowly, and the straggler (the ask's first job) passes its limit (1 s here)
    # while most still wait for a worker.
    config = tiny_config(SEED, **{"dispatch.batch_size": 1, "dispatch.backup_floor": 1.0})
    run_id = bench.new_run(config)

    def script(job: Job) -> Fate:
        hung = job.request_ids == ["g0001.f.0000"] and job.job_id.endswith("-a1")
        return "hung" if hung else "finished"

    dispatcher = _Watched(script, per_collect=1)
    assert bench.drive(run_id, dispatcher) == "finished"
    assert len(dispatcher.stragglers) == 1
    assert dispatcher.waiting_at_backup == [0]
    hung = next(j for j in dispatcher.jobs if j.request_ids == ["g0001.f.0000"])
    assert dispatcher.stragglers[0][0] == hung.job_id
    same_run(bench, run_id, reference)  # the batch size changes nothing but the jobs
