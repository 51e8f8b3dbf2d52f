"""The coordinator on the in-memory run store: the same run, bit for bit, and the same
numbers as on the SQL store, driven through, stopped and resumed, or paused and resumed."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from core.runs import RunStatus
from scheduler.coordinator import Coordinator
from scheduler.memory import MemoryRunStore
from scheduler.store import RunStore

from .bench import OWNER, SEED, Reference
from .fleet import tiny_config
from .runs import make_settings
from .scripted import Fate, Job, ScriptedDispatcher


def _drive(
    store: MemoryRunStore,
    run_id: int,
    dispatcher: ScriptedDispatcher,
    tmp_path: Path,
    *,
    owner: str = OWNER,
    stop: Callable[[], bool] = lambda: False,
    **settings: Any,
) -> str:
    coordinator = Coordinator(
        store=store,
        settings=make_settings(tmp_path, **settings),
        dispatcher=dispatcher,
        owner=owner,
    )
    assert coordinator.claim(run_id) == run_id
    return coordinator.drive(run_id, stop=stop)


def _summary(store: MemoryRunStore, run_id: int) -> dict[str, Any]:
    """What Bench.summary reads from the SQL store, read from the memory one."""
    run = store.runs[run_id]
    champion = run.champion
    return {
        "status": str(run.status),
        "reason": run.reason,
        "generation": run.generation,
        "stats": [run.generations[g]["stats"] for g in sorted(run.generations)],
        "champion": None
        if champion is None
        else (list(champion.programs), champion.sync, champion.fitness, champion.generation),
        "fitness": {i: e.fitness for i, e in run.evaluations.items()},
        "not_done": sorted(i for i, e in run.evaluations.items() if e.error is not None),
    }


def _same_run(store: MemoryRunStore, run_id: int, reference: Reference) -> None:
    run = store.runs[run_id]
    assert _summary(store, run_id) == reference.summary
    assert (run.evaluations_done, run.cache_hits, run.eval_seconds) == reference.counters
    counts = [
        (g, row["evaluations"], row["cache_hits"]) for g, row in sorted(run.generations.items())
    ]
    assert counts == reference.generation_counts


def test_it_is_a_run_store() -> None:
    store: RunStore = MemoryRunStore()  # mypy holds it to the protocol
    assert store.claim(owner="x", lease_seconds=1) is None


def test_a_clean_run_is_the_sql_stores_run(tmp_path: Path, reference: Reference) -> None:
    store = MemoryRunStore()
    run_id = store.add_run(tiny_config(SEED))
    dispatcher = ScriptedDispatcher()
    assert _drive(store, run_id, dispatcher, tmp_path) == "finished"
    # The same jobs (their ids hold the run token, which the creation time makes).
    assert [j.request_ids for j in dispatcher.jobs] == [j.request_ids for j in reference.jobs]
    _same_run(store, run_id, reference)
    assert store.runs[run_id].lease_owner is None


@pytest.mark.parametrize("asks", [1, 3, 6], ids=["between", "mid-1", "mid-2"])
def test_stopped_and_resumed_it_counts_what_the_uninterrupted_run_counts(
    tmp_path: Path, reference: Reference, asks: int
) -> None:
    store = MemoryRunStore()
    run_id = store.add_run(tiny_config(SEED))
    calls = {"n": 0}

    def stop() -> bool:
        calls["n"] += 1
        return calls["n"] > asks

    assert _drive(store, run_id, ScriptedDispatcher(), tmp_path, stop=stop) == "stopped"
    assert store.runs[run_id].status == RunStatus.QUEUED
    second = ScriptedDispatcher()
    assert _drive(store, run_id, second, tmp_path, owner="coordinator-b") == "finished"
    _same_run(store, run_id, reference)


def test_paused_mid_ask_and_resumed_it_is_the_uninterrupted_run(
    tmp_path: Path, reference: Reference
) -> None:
    store = MemoryRunStore()
    run_id = store.add_run(tiny_config(SEED))
    struck: list[bool] = []

    def script(job: Job) -> Fate:
        if job.index < 4:
            return "finished"
        if not struck:
            struck.append(True)
            store.set_status(run_id=run_id, status=RunStatus.PAUSED)
        return "held"

    first = ScriptedDispatcher(script)
    settings = {"GAITLAB_HEARTBEAT_SECONDS": 0.15}
    assert _drive(store, run_id, first, tmp_path, **settings) == "stopped"
    assert struck and first.pending() == 0  # nothing of the run is left out
    run = store.runs[run_id]
    assert run.status == RunStatus.PAUSED and run.lease_owner is None
    assert all(e.error is None and e.fitness is not None for e in run.evaluations.values())

    store.set_status(run_id=run_id, status=RunStatus.QUEUED)  # resumed
    assert _drive(store, run_id, ScriptedDispatcher(), tmp_path, owner="coordinator-b") == (
        "finished"
    )
    _same_run(store, run_id, reference)
