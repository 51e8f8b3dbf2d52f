"""The fast coordinator tests' bench: a copy of a migrated SQLite database, the real store
noting each ask, and the uninterrupted reference run every scenario is compared with
(the fixtures are in conftest.py)."""

from __future__ import annotations

import shutil
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from datetime import timedelta
from pathlib import Path
from typing import Any

from sqlalchemy import select, update
from sqlalchemy.orm import Session, sessionmaker

from core.config import ExperimentConfig
from core.settings import Settings
from db import queries
from db.engine import make_engine, make_sessionmaker
from db.models import Evaluation, Generation, Run, utcnow
from db.store import PendingEvaluation, ServedAsk, SqlRunStore
from gaitlab.wiring.driving import create_run
from scheduler.coordinator import Coordinator, ProgressEvent

from .fleet import tiny_config
from .runs import make_settings
from .scripted import Job, ScriptedDispatcher

__all__ = [
    "OWNER",
    "SEED",
    "Bench",
    "RecordingStore",
    "Reference",
    "make_bench",
    "run_reference",
    "same_run",
]


SEED = 9  # its asks hold twins that are not yet cached, and cache hits within the run
OWNER = "coordinator-a"


class RecordingStore(SqlRunStore):
    """The real store, noting each ask it is given (what a test reads back as "asks")."""

    def __init__(self, sessions: sessionmaker[Session]) -> None:
        super().__init__(sessions)
        self.asks: list[list[PendingEvaluation]] = []

    def serve_ask(
        self, *, run_id: int, generation: int, evaluations: Sequence[PendingEvaluation]
    ) -> ServedAsk:
        self.asks.append(list(evaluations))
        return super().serve_ask(run_id=run_id, generation=generation, evaluations=evaluations)


@dataclass
class Bench:
    """A fresh, migrated SQLite database in tmp_path with a store on it."""

    sessions: sessionmaker[Session]
    settings: Settings
    store: RecordingStore = field(init=False)
    kind: str = "sql"

    def __post_init__(self) -> None:
        self.store = RecordingStore(self.sessions)

    def new_run(self, config: ExperimentConfig) -> int:
        return create_run(self.sessions, config, "demo")

    def coordinator(
        self,
        dispatcher: ScriptedDispatcher,
        *,
        owner: str = OWNER,
        on_progress: Callable[[ProgressEvent], None] | None = None,
    ) -> Coordinator:
        return Coordinator(
            store=self.store,
            settings=self.settings,
            dispatcher=dispatcher,
            owner=owner,
            on_progress=on_progress,
        )

    def drive(
        self,
        run_id: int,
        dispatcher: ScriptedDispatcher,
        *,
        stop: Callable[[], bool] = lambda: False,
        **kwargs: Any,
    ) -> str:
        coordinator = self.coordinator(dispatcher, **kwargs)
        assert coordinator.claim(run_id) == run_id
        return coordinator.drive(run_id, stop=stop)

    def pause(self, run_id: int) -> None:
        self.act(run_id, "pause")

    def act(self, run_id: int, action: str) -> None:
        """What the API does to a run: pause, resume or cancel it."""
        with self.sessions.begin() as session:
            queries.request_status_change(session=session, run_id=run_id, action=action)  # type: ignore[arg-type]

    def expire_lease(self, run_id: int) -> None:
        with self.sessions.begin() as session:  # the lease ran out
            session.execute(
                update(Run)
                .where(Run.id == run_id)
                .values(lease_expires_at=utcnow() - timedelta(seconds=1))
            )

    def run(self, run_id: int) -> Run:
        with self.sessions.begin() as session:
            run = queries.get_run(session=session, run_id=run_id)
            assert run is not None
            return run

    def evaluations(self, run_id: int) -> dict[str, Evaluation]:
        with self.sessions.begin() as session:
            rows = session.scalars(select(Evaluation).where(Evaluation.run_id == run_id))
            return {row.request_id: row for row in rows}

    def committed(self, run_id: int) -> int:
        with self.sessions.begin() as session:
            rows = session.scalars(select(Generation.generation).where(Generation.run_id == run_id))
            return len(list(rows))

    def summary(self, run_id: int) -> dict[str, Any]:
        """Everything two drives of the same run must agree on, bit for bit."""
        run = self.run(run_id)
        with self.sessions.begin() as session:
            generations = session.scalars(
                select(Generation)
                .where(Generation.run_id == run_id)
                .order_by(Generation.generation)
            ).all()
            champion = queries.get_champion(session=session, run_id=run_id)
            stats = [g.stats for g in generations]
            best = (
                None
                if champion is None
                else (champion.programs, champion.sync, champion.fitness, champion.generation)
            )
        evaluations = self.evaluations(run_id)
        return {
            "status": str(run.status),
            "reason": run.reason,
            "generation": run.generation,
            "stats": stats,
            "champion": best,
            "fitness": {i: e.fitness for i, e in evaluations.items()},
            "not_done": sorted(i for i, e in evaluations.items() if e.status != "done"),
        }

    def counters(self, run_id: int) -> tuple[int, int, float]:
        run = self.run(run_id)
        return run.evaluations_done, run.cache_hits, run.eval_seconds

    def generation_counts(self, run_id: int) -> list[tuple[int, int, int]]:
        """(generation, evaluations, cache hits) of each committed generation."""
        with self.sessions.begin() as session:
            rows = session.execute(
                select(Generation.generation, Generation.evaluations, Generation.cache_hits)
                .where(Generation.run_id == run_id)
                .order_by(Generation.generation)
            )
            return [(int(g), int(e), int(h)) for g, e, h in rows]


@contextmanager
def make_bench(template: Path, folder: Path, **settings: Any) -> Iterator[Bench]:
    path = folder / "runs.db"
    shutil.copyfile(template, path)
    engine = make_engine(f"sqlite:///{path}")
    yield Bench(make_sessionmaker(engine), make_settings(folder, **settings))
    engine.dispose()


@dataclass(frozen=True)
class Reference:
    summary: dict[str, Any]
    counters: tuple[int, int, float]
    generation_counts: list[tuple[int, int, int]]
    jobs: list[Job]
    asks: list[list[PendingEvaluation]]
    events: list[ProgressEvent]


def same_run(bench: Bench, run_id: int, reference: Reference) -> None:
    """The same run, bit for bit, and the same numbers: the run's and each generation's."""
    assert bench.summary(run_id) == reference.summary
    assert bench.counters(run_id) == reference.counters
    assert bench.generation_counts(run_id) == reference.generation_counts


@contextmanager
def run_reference(template: Path, folder: Path) -> Iterator[Reference]:
    """The uninterrupted run on a clean dispatcher that every scenario must reproduce."""
    with make_bench(template, folder) as bench:
        run_id = bench.new_run(tiny_config(SEED))
        dispatcher = ScriptedDispatcher()
        events: list[ProgressEvent] = []
        assert bench.drive(run_id, dispatcher, on_progress=events.append) == "finished"
        yield Reference(
            bench.summary(run_id),
            bench.counters(run_id),
            bench.generation_counts(run_id),
            dispatcher.jobs,
            bench.store.asks,
            events,
        )
