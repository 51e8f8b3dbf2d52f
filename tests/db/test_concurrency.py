"""Several processes on one database: no "database is locked", nothing lost, no double claim."""

from __future__ import annotations

import multiprocessing
import time

import pytest

from db.models import (
    CacheEntry,
    EngineState,
    Evaluation,
    EvaluationStatus,
    Generation,
    Individual,
    RunStatus,
)
from tests.db import workload
from tests.db.helpers import Db, count, get_run, new_run

pytestmark = pytest.mark.slow  # several real processes racing on one database

SECONDS = 3.0


def test_a_coordinator_and_an_api_side_by_side(db: Db) -> None:
    run_id = new_run(db, name="evolving", generations_total=10_000)
    with multiprocessing.get_context("spawn").Pool(2) as pool:
        coordinating = pool.apply_async(workload.coordinator, (db.url, run_id, SECONDS))
        serving = pool.apply_async(workload.api_client, (db.url, run_id, SECONDS))
        coordinator = coordinating.get(timeout=120)
        api = serving.get(timeout=120)
    assert coordinator["error"] is None, coordinator["error"]
    assert api["error"] is None, api["error"]
    generations = coordinator["generations"]
    assert generations >= 2 and api["reads"] >= 2 and len(api["created"]) >= 2

    # Every write of both processes is there.
    run = get_run(db, run_id)
    assert (run.status, run.generation) == (RunStatus.RUNNING, generations)
    per_generation = workload.EVALUATIONS_PER_GENERATION
    assert run.evaluations_done == generations * per_generation
    assert count(db, Generation, run_id=run_id) == generations
    assert count(db, EngineState, run_id=run_id) == generations
    assert count(db, Individual, run_id=run_id) == generations * 340
    assert count(db, Evaluation, run_id=run_id, status=EvaluationStatus.DONE) == (
        generations * per_generation
    )
    assert count(db, CacheEntry) == generations * per_generation
    for created in api["created"]:
        assert get_run(db, created).status == RunStatus.CANCELLED


def test_claimers_in_separate_processes_never_share_a_run(db: Db) -> None:
    ids = {new_run(db, name=f"r{i}") for i in range(30)}
    start_at = time.time() + 2.0  # after the children have imported everything
    with multiprocessing.get_context("spawn").Pool(3) as pool:
        claimed = pool.starmap(workload.claimer, [(db.url, f"c{i}", start_at) for i in range(3)])
    every = [run_id for part in claimed for run_id in part]
    assert sorted(every) == sorted(ids)
