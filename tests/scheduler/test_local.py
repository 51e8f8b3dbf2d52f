"""The coordinator on the embedded default: SQLite and a local process pool."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from db import queries
from db.store import SqlRunStore
from dispatch.backends import LocalDispatcher
from gaitlab.wiring.database import open_database
from scheduler.coordinator import Coordinator, ProgressEvent

from .fleet import tiny_config
from .runs import create_run, drive, make_settings, outcome


def test_a_second_identical_run_is_served_from_the_cache(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 'runs.db'}"
    config = tiny_config()
    first = create_run(url, config)
    assert drive(url, first, LocalDispatcher(2), make_settings(tmp_path)) == "finished"
    second = create_run(url, config)
    # No worker at all: every pair must come from the cache shared across runs.
    dispatcher = LocalDispatcher(1, job_function="builtins.no_such_function")
    assert drive(url, second, dispatcher, make_settings(tmp_path)) == "finished"
    a, b = outcome(url, first), outcome(url, second)
    assert a["stats"] == b["stats"] and a["champion"] == b["champion"]
    with open_database(url).begin() as session:
        run = queries.get_run(session=session, run_id=second)
        assert run is not None and run.cache_hits == run.evaluations_done > 0
        first_run = queries.get_run(session=session, run_id=first)
        assert first_run is not None and first_run.cache_hits < first_run.evaluations_done


def test_stop_after_a_generation_and_resume_gives_the_uninterrupted_run(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 'runs.db'}"
    config = tiny_config(seed=11)
    reference_db = f"sqlite:///{tmp_path / 'reference.db'}"
    ref_id = create_run(reference_db, config)
    assert drive(reference_db, ref_id, LocalDispatcher(2), make_settings(tmp_path)) == "finished"

    run_id = create_run(url, config)
    committed: list[int] = []

    def note(progress: ProgressEvent) -> None:
        if progress.report is not None:
            committed.append(progress.generation)

    sessions = open_database(url)
    dispatcher = LocalDispatcher(2)
    coordinator = Coordinator(
        store=SqlRunStore(sessions),
        settings=make_settings(tmp_path),
        dispatcher=dispatcher,
        owner="first",
        on_progress=note,
    )
    assert coordinator.claim(run_id) == run_id
    assert coordinator.drive(run_id, stop=lambda: bool(committed)) == "stopped"
    dispatcher.close()
    stopped = outcome(url, run_id)
    assert stopped["generation"] == 1
    assert stopped["status"] in ("queued", "running")

    assert drive(url, run_id, LocalDispatcher(2), make_settings(tmp_path)) == "finished"
    resumed, reference = outcome(url, run_id), outcome(reference_db, ref_id)
    assert resumed["stats"] == reference["stats"]
    assert resumed["champion"] == reference["champion"]
    assert resumed["counts"] == reference["counts"]


def test_progress_reports_every_generation(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 'runs.db'}"
    config = tiny_config(seed=5)
    run_id = create_run(url, config)
    events: list[Any] = []
    sessions = open_database(url)
    dispatcher = LocalDispatcher(2)
    coordinator = Coordinator(
        store=SqlRunStore(sessions),
        settings=make_settings(tmp_path),
        dispatcher=dispatcher,
        owner="p",
        on_progress=events.append,
    )
    coordinator.claim(run_id)
    assert coordinator.drive(run_id) == "finished"
    dispatcher.close()
    reports = [e for e in events if e.report is not None]
    assert [e.generation for e in reports] == [1, 2, 3]
    assert all(e.best is not None for e in reports)
    assert any(e.report is None and e.done == e.total > 0 for e in events)


def test_a_run_that_breaks_the_coordinator_fails_with_the_reason(tmp_path: Path) -> None:
    from sqlalchemy import update

    from db.models import Run

    url = f"sqlite:///{tmp_path / 'runs.db'}"
    broken = create_run(url, tiny_config())
    healthy = create_run(url, tiny_config(seed=8))
    sessions = open_database(url)
    with sessions.begin() as session:  # a stored config that no longer validates
        session.execute(update(Run).where(Run.id == broken).values(config={"seed": -1}))
    dispatcher = LocalDispatcher(2)
    coordinator = Coordinator(
        store=SqlRunStore(sessions),
        settings=make_settings(tmp_path),
        dispatcher=dispatcher,
        owner="c",
    )
    coordinator.serve(stop=lambda: False, once=True)
    dispatcher.close()
    bad, good = outcome(url, broken), outcome(url, healthy)
    assert bad["status"] == "failed" and "coordinator error" in bad["reason"]
    assert "seed" in bad["reason"]
    assert good["status"] == "finished"
