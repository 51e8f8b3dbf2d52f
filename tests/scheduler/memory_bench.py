"""The fast coordinator tests' bench on the in-memory run store: Bench's face (new_run,
drive, run, evaluations, summary, counters...) over scheduler.memory.MemoryRunStore, so a
scripted test runs on either store and is held to the SQL store's reference run."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from datetime import datetime, timedelta
from typing import Any

from core.config import ExperimentConfig
from core.runs import EvaluationRecord, PendingEvaluation, RunStatus, ServedAsk
from core.settings import Settings
from scheduler.coordinator import Coordinator, ProgressEvent
from scheduler.memory import MemoryRun, MemoryRunStore

from .bench import OWNER
from .scripted import ScriptedDispatcher

__all__ = ["MemoryBench", "RecordingMemoryStore", "Row"]


class RecordingMemoryStore(MemoryRunStore):
    """The in-memory store, noting each ask it is given (as bench.RecordingStore does)."""

    def __init__(self) -> None:
        super().__init__()
        self.asks: list[list[PendingEvaluation]] = []

    def serve_ask(
        self, *, run_id: int, generation: int, evaluations: Sequence[PendingEvaluation]
    ) -> ServedAsk:
        self.asks.append(list(evaluations))
        return super().serve_ask(run_id=run_id, generation=generation, evaluations=evaluations)


@dataclass(frozen=True)
class Row:
    """An evaluation record read as the tests read an evaluation row."""

    record: EvaluationRecord

    def __getattr__(self, name: str) -> Any:
        return getattr(self.record, name)

    @property
    def status(self) -> str:
        return "done" if self.record.error is None else "failed"

    @property
    def enqueued_at(self) -> datetime | None:
        return None  # the memory store keeps no times of a row


@dataclass
class MemoryBench:
    """Bench's face on a MemoryRunStore."""

    settings: Settings
    kind: str = "memory"
    store: RecordingMemoryStore = field(default_factory=RecordingMemoryStore)

    def new_run(self, config: ExperimentConfig) -> int:
        return self.store.add_run(config)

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

    def run(self, run_id: int) -> MemoryRun:
        return self.store.runs[run_id]

    def pause(self, run_id: int) -> None:
        self.act(run_id, "pause")

    def act(self, run_id: int, action: str) -> None:
        """What the API does to a run: pause, resume (queued again) or cancel it."""
        status = {"pause": RunStatus.PAUSED, "resume": RunStatus.QUEUED}.get(
            action, RunStatus.CANCELLED
        )
        self.store.set_status(run_id=run_id, status=status)

    def expire_lease(self, run_id: int) -> None:
        run = self.store.runs[run_id]
        assert run.lease_expires_at is not None
        run.lease_expires_at -= timedelta(days=1)

    def evaluations(self, run_id: int) -> dict[str, Row]:
        return {i: Row(r) for i, r in self.store.runs[run_id].evaluations.items()}

    def committed(self, run_id: int) -> int:
        return len(self.store.runs[run_id].generations)

    def summary(self, run_id: int) -> dict[str, Any]:
        run = self.store.runs[run_id]
        champion = run.champion
        rows = self.evaluations(run_id)
        return {
            "status": str(run.status),
            "reason": run.reason,
            "generation": run.generation,
            "stats": [run.generations[g]["stats"] for g in sorted(run.generations)],
            "champion": None
            if champion is None
            else (list(champion.programs), champion.sync, champion.fitness, champion.generation),
            "fitness": {i: r.fitness for i, r in rows.items()},
            "not_done": sorted(i for i, r in rows.items() if r.status != "done"),
        }

    def counters(self, run_id: int) -> tuple[int, int, float]:
        run = self.store.runs[run_id]
        return run.evaluations_done, run.cache_hits, run.eval_seconds

    def generation_counts(self, run_id: int) -> list[tuple[int, int, int]]:
        run = self.store.runs[run_id]
        return [(g, r["evaluations"], r["cache_hits"]) for g, r in sorted(run.generations.items())]
