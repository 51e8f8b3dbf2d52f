"""Driving the reproduction's runs through the coordinator, and its checkpoint."""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from body.exceptions import GaitlabError
from core.config import ExperimentConfig
from gaitlab.app.reproduction.text import minutes

if TYPE_CHECKING:
    from sqlalchemy.orm import Session, sessionmaker

    from core.settings import Settings
    from dispatch.backends import Dispatcher
    from gaitlab.app.reader import RunReader
    from scheduler.coordinator import ProgressEvent

__all__ = ["CHECKPOINT", "KEPT", "CheckpointError", "GenerationLog"]

CHECKPOINT = "checkpoint.json"


class CheckpointError(GaitlabError, ValueError):
    """A checkpoint that this reproduction must not overwrite or cannot continue."""


class GenerationLog:
    """The coordinator's progress callback for a step's run: one line per generation with
    where the run is, its best fitness and the time left at the pace of this drive so far
    (a reproduction runs for hours, often with its output in a log file)."""

    def __init__(
        self,
        step: str,
        log: Callable[[str], None],
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.step, self.log, self.clock = step, log, clock
        self.started = clock()
        self.base: int | None = None  # generations done before this drive (a resume)

    def __call__(self, event: ProgressEvent) -> None:
        if event.report is None:  # a batch's results, not a generation's end
            return
        if self.base is None:
            self.base = event.generation - 1
        done = event.generation - self.base
        pace = (self.clock() - self.started) / max(done, 1)
        evaluations = event.report.evaluations_total
        generations_left = max(event.generations - event.generation, 0)
        if event.budget is None:
            where = f"generation {event.generation}/{event.generations}, {evaluations} evaluations"
        else:
            # A run with an evaluation budget ends at the first generation end at or past
            # it, usually long before its generations run out: count down the budget, at
            # the run's evaluations per generation so far.
            where = f"generation {event.generation}, {evaluations}/{event.budget} evaluations"
            per_generation = evaluations / max(event.generation, 1)
            by_budget = math.ceil(max(event.budget - evaluations, 0) / max(per_generation, 1))
            generations_left = min(generations_left, by_budget)
        left = generations_left * pace
        best = "none yet" if event.best is None else f"{event.best:.4g}"
        hits = f" ({event.cache_hits} from the cache)" if event.cache_hits else ""
        self.log(f"[reproduce] {self.step}: {where}{hits}, best {best}, about {minutes(left)} left")


def _drive(
    sessions: sessionmaker[Session],
    settings: Settings,
    dispatcher: Dispatcher,
    preset: str,
    config: ExperimentConfig,
    *,
    on_created: Callable[[int], None] = lambda run_id: None,
    on_progress: Callable[[ProgressEvent], None] | None = None,
) -> tuple[int, str, float]:
    """Create a run and drive it to its end: (run id, status, wall seconds)."""
    from gaitlab.wiring.driving import create_run, drive_run, owner_id

    run_id = create_run(sessions, config, preset)
    # Before driving: a checkpoint written now names the run a crash would interrupt.
    on_created(run_id)
    started = time.monotonic()
    status = drive_run(
        sessions,
        settings,
        dispatcher,
        run_id,
        owner=owner_id("reproduce"),
        on_progress=on_progress,
    )
    return run_id, status, time.monotonic() - started


def _save(path: Path, data: Mapping[str, Any]) -> None:
    """Write JSON atomically: a reproduction killed mid-write leaves the old file whole."""
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(data, indent=2, default=str))
    tmp.replace(path)


def _load_checkpoint(path: Path, key: Mapping[str, Any], resume: bool) -> dict[str, Any]:
    """The saved state of an interrupted reproduction with this `key`, or a fresh one.

    The state holds the records of the steps done since the last part finished (by step
    id), the run being driven (`pending`) and the wall time so far."""
    fresh: dict[str, Any] = {
        "format": 2,
        "key": dict(key),
        "steps": {},
        "pending": None,
        "wall_seconds": 0.0,
    }
    if not path.exists():
        return fresh
    if not resume:
        raise CheckpointError(
            f"{path} holds an interrupted reproduction: add --resume to continue it, or "
            "delete the file to start over"
        )
    saved: dict[str, Any] = json.loads(path.read_text())
    if saved.get("format") != 2:
        raise CheckpointError(
            f"{path} was written by an earlier version of `gaitlab reproduce` (before parts): "
            "finish it with that version, or delete the file to start over"
        )
    if saved.get("key") != dict(key):
        raise CheckpointError(
            f"{path} belongs to a reproduction with {saved.get('key')}, not {dict(key)}: "
            "rerun with the same --scale, --seed and --seeds, or without --resume"
        )
    return saved


# The key of a step record that carries everything measured of its run (the run's config,
# its measures and figure source, or its sync record), so that the step needs no database
# once it is done: a reproduction resumed in another session, on another database (a
# fresh clone), keeps it.
KEPT = "kept"


def _check_kept(
    client: RunReader,
    record: Mapping[str, Any],
    config: ExperimentConfig,
    step: str,
    path: Path,
) -> None:
    """A step kept from the checkpoint must have been run with today's config: the one it
    carries, or else its run's in this database."""
    if KEPT in record:
        stored = ExperimentConfig.model_validate(record[KEPT]["config"])
    else:
        stored = ExperimentConfig.model_validate(client.run(record["run_id"])["config"])
    if stored != config:
        raise CheckpointError(
            f"{path}: step {step} (run {record['run_id']}) was run with another config "
            "than this version of the scale builds; rerun without --resume"
        )


def _drive_or_resume(
    sessions: sessionmaker[Session],
    settings: Settings,
    dispatcher: Dispatcher,
    preset: str,
    config: ExperimentConfig,
    state: dict[str, Any],
    step: str,
    save: Callable[[], None],
    log: Callable[[str], None],
) -> tuple[int, str, float]:
    """Drive a new run, or resume the run `step` was driving when the last process died
    (its engine state is in the database, so the resumed run is the same run, bit for bit)."""
    from gaitlab.wiring.driving import drive_run, owner_id

    pending = state.get("pending")
    if pending and pending.get("step") == step and not _same_run(sessions, pending, config):
        log(
            f"[reproduce] {step}: run {pending['run_id']}, interrupted, is not in this "
            "database (another session's?): running the step again"
        )
        pending = None
    if pending and pending.get("step") == step:
        run_id = int(pending["run_id"])
        log(f"[reproduce] {step}: resuming run {run_id}")
        started = time.monotonic()
        status = drive_run(
            sessions,
            settings,
            dispatcher,
            run_id,
            owner=owner_id("reproduce"),
            on_progress=GenerationLog(step, log),
            wait_for_lease=settings.lease_seconds + 5,  # the dead process's lease runs out
        )
        return run_id, status, time.monotonic() - started  # the time before the crash is lost

    def created(run_id: int) -> None:
        state["pending"] = {"step": step, "run_id": run_id}
        save()

    return _drive(
        sessions,
        settings,
        dispatcher,
        preset,
        config,
        on_created=created,
        on_progress=GenerationLog(step, log),
    )


def _same_run(
    sessions: sessionmaker[Session], pending: Mapping[str, Any], config: ExperimentConfig
) -> bool:
    """Whether this database's run `pending["run_id"]` is the step's: run ids restart at 1
    in every database, so the config (seed included) must be the step's too."""
    from db import queries

    with sessions.begin() as session:
        run = queries.get_run(session=session, run_id=int(pending["run_id"]))
        return run is not None and ExperimentConfig.model_validate(run.config) == config
