"""The reproduction's line per generation: where a step's run is and the time it has left."""

from __future__ import annotations

from evolution.records import GenerationReport
from gaitlab.app.reproduction.drive import GenerationLog
from scheduler.coordinator import ProgressEvent


class Clock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def _generation(done: int, total: int, evaluations: int, best: float | None) -> ProgressEvent:
    report = GenerationReport(generation=done - 1, evaluations_total=evaluations)
    return ProgressEvent(1, done, total, cache_hits=3, best=best, report=report)


def test_a_line_per_generation_with_the_time_left_at_the_pace_so_far() -> None:
    lines: list[str] = []
    clock = Clock()
    log = GenerationLog("crab-walk:s2", lines.append, clock)
    clock.now += 5.0
    log(ProgressEvent(1, 0, 20, done=4, total=40))  # a batch's results: no line
    clock.now += 25.0
    log(_generation(1, 20, 40, None))
    clock.now += 30.0
    log(_generation(2, 20, 80, 1.23456))
    assert lines == [
        "[reproduce] crab-walk:s2: generation 1/20, 40 evaluations (3 from the cache), "
        "best none yet, about 9.5 min left",  # 19 generations at 30 s
        "[reproduce] crab-walk:s2: generation 2/20, 80 evaluations (3 from the cache), "
        "best 1.235, about 9.0 min left",  # 18 at 30 s
    ]


def test_a_resumed_run_is_paced_from_the_generations_of_this_drive() -> None:
    lines: list[str] = []
    clock = Clock()
    log = GenerationLog("lizard-walk:s1", lines.append, clock)
    clock.now += 60.0  # the resumed generation 9 (8 were done before the crash)
    log(_generation(9, 10, 900, 2.0))
    clock.now += 40.0
    log(_generation(10, 10, 1000, 1.5))
    assert lines[0].endswith("about 1.0 min left")  # 1 more at 60 s, not at 60 / 9 s
    assert lines[1].endswith("best 1.5, about 0.0 s left")


def test_a_run_with_an_evaluation_budget_counts_it_down() -> None:
    lines: list[str] = []
    clock = Clock()
    log = GenerationLog("sync-2400:steady:s1", lines.append, clock)
    clock.now += 8.0
    report = GenerationReport(generation=0, evaluations_total=40)
    log(ProgressEvent(1, 1, 100_000, best=2.25, report=report, budget=2400))
    clock.now += 8.0
    report = GenerationReport(generation=1, evaluations_total=80)
    log(ProgressEvent(1, 2, 100_000, cache_hits=4, best=2.5, report=report, budget=2400))
    assert lines == [
        # 2360 evaluations left at 40 per generation: 59 generations at 8 s
        "[reproduce] sync-2400:steady:s1: generation 1, 40/2400 evaluations, best 2.25, "
        "about 7.9 min left",
        "[reproduce] sync-2400:steady:s1: generation 2, 80/2400 evaluations "
        "(4 from the cache), best 2.5, about 7.7 min left",  # 58 at 8 s
    ]
