"""Runs created, driven in this process and read back from SQL, for the benches (and the
tests, which import them from here)."""

from __future__ import annotations

from typing import Any

from sqlalchemy import func, select

from core.config import ExperimentConfig
from core.settings import Settings
from db import queries
from db.models import Evaluation, Generation, Run
from dispatch.backends import Dispatcher
from gaitlab.wiring.database import open_database
from gaitlab.wiring.driving import create_run as wiring_create_run
from gaitlab.wiring.driving import drive_run

__all__ = ["create_run", "drive", "outcome"]


def create_run(url: str, config: ExperimentConfig) -> int:
    return wiring_create_run(open_database(url), config, "demo")


def drive(url: str, run_id: int, dispatcher: Dispatcher, settings: Settings) -> str:
    try:
        return drive_run(open_database(url), settings, dispatcher, run_id, owner="test-coordinator")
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
            # What the run counted: its evaluations and cache hits, and each generation's.
            "counts": (
                run.evaluations_done,
                run.cache_hits,
                [(g.evaluations, g.cache_hits) for g in generations],
            ),
        }
