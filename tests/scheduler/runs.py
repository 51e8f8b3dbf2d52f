"""Test helpers: create and drive runs in-process, and read back what a run left in SQL."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from sqlalchemy import func, select

from db import queries
from db.models import Evaluation, Generation, Run
from gaitlab.cli_fleet import open_database
from gaitlab.config import ExperimentConfig
from gaitlab.dispatch import Dispatcher
from gaitlab.settings import Settings, load_settings
from scheduler.coordinator import Coordinator


def make_settings(home: Path, **extra: Any) -> Settings:
    values: dict[str, Any] = {
        "GAITLAB_HOME": home,
        "GAITLAB_LEASE_SECONDS": 5,
        "GAITLAB_HEARTBEAT_SECONDS": 0.5,
        "GAITLAB_POLL_SECONDS": 0.05,
    }
    values.update(extra)
    return load_settings(**values)


def create_run(url: str, config: ExperimentConfig) -> int:
    sessions = open_database(url)
    with sessions.begin() as session:
        run = queries.create_run(session=session, **config.run_fields("demo"))
        return int(run.id)


def drive(url: str, run_id: int, dispatcher: Dispatcher, settings: Settings) -> str:
    sessions = open_database(url)
    coordinator = Coordinator(
        sessions=sessions, settings=settings, dispatcher=dispatcher, owner="test-coordinator"
    )
    assert coordinator.claim(run_id) == run_id
    try:
        return coordinator.drive(run_id)
    finally:
        dispatcher.close()


def outcome(url: str, run_id: int) -> dict[str, Any]:
    """What must be identical between two runs of the same config and seed."""
    sessions = open_database(url)
    with sessions.begin() as session:
        run = session.get(Run, run_id)
        assert run is not None
        generations = session.scalars(
            select(Generation).where(Generation.run_id == run_id).order_by(Generation.generation)
        ).all()
        champion = queries.get_champion(session=session, run_id=run_id)
        evaluations = session.scalar(
            select(func.count()).select_from(Evaluation).where(Evaluation.run_id == run_id)
        )
        not_done = session.scalar(
            select(func.count())
            .select_from(Evaluation)
            .where(Evaluation.run_id == run_id, Evaluation.status != "done")
        )
        return {
            "status": str(run.status),
            "reason": run.reason,
            "generation": run.generation,
            "stats": [g.stats for g in generations],
            "champion": None
            if champion is None
            else (champion.programs, champion.sync, champion.fitness, champion.generation),
            "evaluations": evaluations,
            "not_done": not_done,
        }
