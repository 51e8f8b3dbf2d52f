"""Evaluation-cache keys and job ids."""

from __future__ import annotations

from core.keys import cache_key, job_id, run_token, setup_digest

PAIR = {
    "id": "g0000.f.0001",
    "programs": ["(sin x)", "x", "0.5"],
    "function_set": "gaitlab-1",
    "reversed": [False, True, False, True],
    "phases": [0.0, 0.5, 0.25, 0.75],
}


def test_the_request_id_is_not_part_of_the_key() -> None:
    setup = setup_digest({"sim": {"duration": 10}})
    assert cache_key(setup, PAIR) == cache_key(setup, {**PAIR, "id": "g0009.s.0003"})


def test_every_part_of_the_pair_and_the_setup_changes_the_key() -> None:
    setup = setup_digest({"sim": {"duration": 10}})
    base = cache_key(setup, PAIR)
    assert cache_key(setup_digest({"sim": {"duration": 5}}), PAIR) != base
    assert cache_key(setup, {**PAIR, "programs": ["(cos x)", "x", "0.5"]}) != base
    assert cache_key(setup, {**PAIR, "function_set": "gaitlab-2"}) != base
    assert cache_key(setup, {**PAIR, "reversed": [True, True, False, True]}) != base
    assert cache_key(setup, {**PAIR, "phases": [0.0, 0.5, 0.25, 0.7]}) != base


def test_job_ids_are_deterministic_and_distinct_per_attempt() -> None:
    ids = ["g0000.f.0001", "g0000.f.0002"]
    a, b = run_token(4, "2026-01-01T00:00:00", "s"), run_token(5, "2026-01-01T00:00:00", "s")
    assert job_id(a, ids, 1) == job_id(a, ids, 1)
    assert job_id(a, ids, 1) != job_id(a, ids, 2)
    assert job_id(a, ids, 1) != job_id(b, ids, 1)
    assert job_id(a, ids, 1) != job_id(a, ids[:1], 1)


def test_run_tokens_differ_between_databases_and_setups() -> None:
    token = run_token(1, "2026-01-01T00:00:00", "setup")
    assert token == run_token(1, "2026-01-01T00:00:00", "setup")
    assert token != run_token(1, "2026-01-01T00:00:01", "setup")
    assert token != run_token(1, "2026-01-01T00:00:00", "other")


def test_job_ids_are_valid_rq_ids() -> None:
    from rq.job import JOB_ID_PATTERN

    assert JOB_ID_PATTERN.fullmatch(
        job_id(run_token(12, "t", "s"), ["g0003.s.0012.p3", "g0003.s.0013"], 4)
    )
