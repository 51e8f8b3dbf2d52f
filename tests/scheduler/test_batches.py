"""How an ask is cut into jobs: guided self-scheduling, and a run the same whatever the fleet."""

from __future__ import annotations

import pytest

from scheduler.flight import guided_sizes

from .bench import SEED, Bench, Reference, same_run
from .fleet import tiny_config
from .scripted import ScriptedDispatcher


@pytest.mark.parametrize(
    ("count", "batch_size", "workers"),
    [(0, 4, 2), (1, 4, 2), (24, 4, 1), (23, 4, 1), (1000, 4, 16), (5, 4, 64), (97, 8, 3)],
)
def test_guided_sizes_cover_the_ask_and_never_exceed_the_batch_size(
    count: int, batch_size: int, workers: int
) -> None:
    sizes = guided_sizes(count, batch_size, workers)
    assert sum(sizes) == count
    assert all(1 <= size <= batch_size for size in sizes)
    assert sizes == sorted(sizes, reverse=True)  # full batches first, the tail smallest


def test_one_worker_gets_plain_chunks() -> None:
    assert guided_sizes(23, 4, 1) == [4, 4, 4, 4, 4, 3]


def test_the_tail_shrinks_to_single_evaluations_once_fewer_remain_than_the_fleet_holds() -> None:
    sizes = guided_sizes(1000, 4, 16)
    assert sizes[:234] == [4] * 234  # while more than 16 x 4 remain: full batches
    assert sizes[-16:] == [1] * 16  # the last round of the fleet: one evaluation each
    assert guided_sizes(5, 4, 64) == [1] * 5  # a small ask on a big fleet: all in parallel


def test_the_run_is_the_same_whatever_the_fleet_size(bench: Bench, reference: Reference) -> None:
    run_id = bench.new_run(tiny_config(SEED))
    dispatcher = ScriptedDispatcher(workers=5)
    assert bench.drive(run_id, dispatcher) == "finished"
    same_run(bench, run_id, reference)
    reference_sizes = sorted(len(j.request_ids) for j in reference.jobs)
    sizes = sorted(len(j.request_ids) for j in dispatcher.jobs)
    assert sizes != reference_sizes and sizes.count(1) > reference_sizes.count(1)
    assert sum(sizes) == sum(reference_sizes)  # the same evaluations, cut otherwise
