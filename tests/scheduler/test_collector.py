"""The collector's pace while a coordinator drives: raised while inside, put back after,
and the garbage still collected."""

from __future__ import annotations

import gc
import threading
import weakref
from collections.abc import Iterator

import pytest

from scheduler.collector import YOUNG_THRESHOLD, fewer_collections
from scheduler.coordinator import ProgressEvent

from .bench import SEED, Bench
from .fleet import tiny_config
from .scripted import ScriptedDispatcher


@pytest.fixture
def cpython_thresholds() -> Iterator[tuple[int, int, int]]:
    saved = gc.get_threshold()
    gc.set_threshold(700, 10, 10)
    try:
        yield gc.get_threshold()
    finally:
        gc.set_threshold(*saved)


def test_the_young_threshold_is_raised_inside_and_put_back_after(
    cpython_thresholds: tuple[int, int, int],
) -> None:
    with fewer_collections():
        assert gc.get_threshold() == (YOUNG_THRESHOLD, 10, 10)
    assert gc.get_threshold() == cpython_thresholds


def test_a_higher_threshold_of_the_process_is_kept(
    cpython_thresholds: tuple[int, int, int],
) -> None:
    gc.set_threshold(YOUNG_THRESHOLD * 2, 5, 5)
    with fewer_collections():
        assert gc.get_threshold() == (YOUNG_THRESHOLD * 2, 5, 5)
    assert gc.get_threshold() == (YOUNG_THRESHOLD * 2, 5, 5)


def test_the_last_of_overlapping_drives_puts_the_thresholds_back(
    cpython_thresholds: tuple[int, int, int],
) -> None:
    # Two coordinators in threads of one process: the first to leave must not lower the
    # threshold under the one still driving.
    inside, leave = threading.Event(), threading.Event()
    seen: list[tuple[int, int, int]] = []

    def other() -> None:
        with fewer_collections():
            inside.set()
            leave.wait(timeout=30)
        seen.append(gc.get_threshold())

    thread = threading.Thread(target=other)
    thread.start()
    assert inside.wait(timeout=30)
    with fewer_collections():
        leave.set()
        thread.join(timeout=30)
        assert seen == [(YOUNG_THRESHOLD, 10, 10)]  # the other left; this one still drives
        assert gc.get_threshold() == (YOUNG_THRESHOLD, 10, 10)
    assert gc.get_threshold() == cpython_thresholds


def test_the_thresholds_are_put_back_when_the_drive_raises(
    cpython_thresholds: tuple[int, int, int],
) -> None:
    with pytest.raises(RuntimeError), fewer_collections():
        raise RuntimeError("the run failed")
    assert gc.get_threshold() == cpython_thresholds


class _Cycle:
    def __init__(self) -> None:
        self.me = self


def test_cycles_are_still_collected_inside(cpython_thresholds: tuple[int, int, int]) -> None:
    assert gc.isenabled()
    with fewer_collections():
        dead = weakref.ref(_Cycle())  # unreachable at once, freed only by a collection
        assert dead() is not None
        # More new container objects than the young threshold, kept alive meanwhile: the
        # allocations, not a gc.collect() here, start the collection that frees the cycle.
        kept = [[] for _ in range(YOUNG_THRESHOLD * 2)]
        assert dead() is None
        del kept


def test_a_run_is_driven_with_the_young_threshold_raised(
    bench: Bench, cpython_thresholds: tuple[int, int, int]
) -> None:
    seen: set[tuple[int, int, int]] = set()

    def progress(event: ProgressEvent) -> None:
        seen.add(gc.get_threshold())

    run_id = bench.new_run(tiny_config(SEED))
    assert bench.drive(run_id, ScriptedDispatcher(), on_progress=progress) == "finished"
    assert seen == {(YOUNG_THRESHOLD, 10, 10)}
    assert gc.get_threshold() == cpython_thresholds
