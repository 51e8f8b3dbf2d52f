"""The CLI's progress display: what its run bar counts."""

from __future__ import annotations

import io

from rich.console import Console

from core.config import ExperimentConfig
from evolution.records import GenerationReport
from gaitlab.cli.progressbar import RunProgressBar
from scheduler.coordinator import ProgressEvent


def _bar(**evolution: object) -> RunProgressBar:
    config = ExperimentConfig.model_validate({"evolution": {"generations": 50, **evolution}})
    return RunProgressBar(config, Console(file=io.StringIO(), width=120))


def _end(bar: RunProgressBar, generation: int, evaluations: int) -> None:
    report = GenerationReport(generation=generation - 1, evaluations_total=evaluations)
    bar.update(ProgressEvent(1, generation, 50, best=1.0, report=report))


def test_the_run_bar_counts_generations() -> None:
    bar = _bar()
    _end(bar, 3, 120)
    task = bar.progress.tasks[0]
    assert (task.description, task.completed, task.total) == ("generations", 3, 50)


def test_a_run_with_an_evaluation_budget_counts_evaluations_against_it() -> None:
    bar = _bar(max_evaluations=200)
    _end(bar, 3, 120)
    bar.update(ProgressEvent(1, 3, 50, done=10, total=40))  # an ask's batch: run bar stays
    task = bar.progress.tasks[0]
    assert (task.description, task.completed, task.total) == ("evaluations of the budget", 120, 200)
    _end(bar, 6, 240)  # the generation end past the budget
    assert bar.progress.tasks[0].completed == 200
