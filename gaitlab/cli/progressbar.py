"""A rich progress display of a run: generations, evaluations of the current step, best."""

from __future__ import annotations

from types import TracebackType
from typing import Any

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

__all__ = ["RunProgressBar"]


class RunProgressBar:
    """Two bars: the run's generations (or, when it ends on an evaluation budget, its
    evaluations against that budget), and the evaluations of the ask being waited for."""

    def __init__(self, config: Any, console: Console | None = None) -> None:
        self.budget: int | None = config.evolution.max_evaluations
        self.total = int(config.evolution.generations if self.budget is None else self.budget)
        self.progress = Progress(
            TextColumn("[bold]{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("{task.fields[info]}"),
            TimeElapsedColumn(),
            TimeRemainingColumn(),
            console=console,
            transient=False,
        )
        label = "generations" if self.budget is None else "evaluations of the budget"
        self._generations = self.progress.add_task(label, total=self.total, info="")
        self._evaluations = self.progress.add_task("evaluations", total=1, info="")

    def __enter__(self) -> RunProgressBar:
        self.progress.start()
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        value: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.progress.stop()

    def update(self, event: Any) -> None:
        """Coordinator callback (scheduler.coordinator.ProgressEvent)."""
        if event.report is not None:
            best = "" if event.best is None else f"best fitness {event.best:.4f}"
            self.progress.update(self._generations, completed=self._run_done(event), info=best)
            return
        hits = f"cache hits {event.cache_hits}" if event.cache_hits else ""
        self.progress.update(
            self._evaluations,
            completed=event.done,
            total=max(event.total, 1),
            info=hits,
            description=f"evaluations (gen {event.generation})",
        )
        if self.budget is None:
            self.progress.update(self._generations, completed=event.generation)

    def _run_done(self, event: Any) -> int:
        if self.budget is None:
            return int(event.generation)
        return min(int(event.report.evaluations_total), self.budget)
