"""bench/fleet.py's accounting of one worker's time (its pure helpers)."""

from __future__ import annotations

import datetime

import pytest

from bench.fleet import breakdown, one_worker_parts

T0 = datetime.datetime(2026, 12, 17, 20, 0, tzinfo=datetime.UTC)


def at(seconds: float) -> datetime.datetime:
    return T0 + datetime.timedelta(seconds=seconds)


def job(started: float, ended: float, items: list[float], function: float) -> dict:
    return {
        "worker": "w",
        "enqueued": T0,
        "started": at(started),
        "ended": at(ended),
        "function": function,
        "items": sum(items),
        "evaluations": len(items),
    }


def test_one_workers_time_is_split_into_physics_fleet_and_idle() -> None:
    # A 10-s drive: two jobs of two evaluations of 2 s, 0.1 s of job function and 0.1 s
    # of work horse around each, 0.2 s between them, the rest idle.
    jobs = [job(0.5, 4.7, [2.0, 2.0], 4.1), job(4.9, 9.1, [2.0, 2.0], 4.1)]
    parts = breakdown(jobs, 10.0, 1)
    assert parts["evaluations"] == pytest.approx(0.8)
    assert parts["job function"] == pytest.approx(0.02)
    assert parts["work horse"] == pytest.approx(0.02)
    assert parts["between jobs"] == pytest.approx(0.02)
    assert parts["idle"] == pytest.approx(0.14)
    assert parts["per evaluation"] == pytest.approx(2.0)


def test_the_ratio_to_the_bare_loop_is_the_physics_share_times_its_speed() -> None:
    # The bare loop does 0.625 evaluations/s (1.6 s each); the worker's physics 2 s each.
    jobs = [job(0.5, 4.7, [2.0, 2.0], 4.1), job(4.9, 9.1, [2.0, 2.0], 4.1)]
    parts = breakdown(jobs, 10.0, 1)
    share, speed = one_worker_parts(0.625, parts)
    assert share == pytest.approx(0.8) and speed == pytest.approx(0.8)
    ratio = (4 / 10.0) / 0.625  # the fleet's evaluations per second against the bare loop's
    assert share * speed == pytest.approx(ratio)


def test_a_gap_of_a_second_or_more_between_jobs_is_idle() -> None:
    jobs = [job(0.0, 2.0, [2.0], 2.0), job(3.5, 5.5, [2.0], 2.0)]
    parts = breakdown(jobs, 6.0, 1)
    assert parts["between jobs"] == 0.0
    assert parts["idle"] == pytest.approx(2.0 / 6.0)
