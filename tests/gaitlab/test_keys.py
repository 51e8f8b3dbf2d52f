"""Evaluation-cache keys and job ids."""

from __future__ import annotations

from gaitlab.keys import cache_key, job_id, setup_digest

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
    assert job_id(4, ids, 1) == job_id(4, ids, 1)
    assert job_id(4, ids, 1) != job_id(4, ids, 2)
    assert job_id(4, ids, 1) != job_id(5, ids, 1)
    assert job_id(4, ids, 1) != job_id(4, ids[:1], 1)
