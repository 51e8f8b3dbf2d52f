"""A job function that notes when each job starts and ends, for the fleet-stopping tests.

It appends `start JOB PID` and `end JOB` lines to the file named by $GAITLAB_TEST_JOB_LOG
(one write each, in append mode, so lines of several processes never interleave and
the file's order is the order they were written in). While the file named by
$GAITLAB_TEST_HOLD exists, a started job notes `held JOB PID` and waits before it
evaluates, so that a test can strike while jobs are known to be running. Otherwise it
is worker.jobs.evaluate_batch.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

from worker.jobs import evaluate_batch as _evaluate_batch

__all__ = ["HOLD_ENV", "LOGGED_JOB", "LOG_ENV", "evaluate_batch", "note", "read_log"]

LOGGED_JOB = "tests.scheduler.logged_jobs.evaluate_batch"
LOG_ENV = "GAITLAB_TEST_JOB_LOG"
HOLD_ENV = "GAITLAB_TEST_HOLD"


def note(line: str, path: Path | str | None = None) -> None:
    """Append one line to the job log ($GAITLAB_TEST_JOB_LOG unless `path` is given)."""
    with open(path or os.environ[LOG_ENV], "a") as log:
        log.write(line + "\n")


def evaluate_batch(payload: dict[str, Any]) -> dict[str, Any]:
    from rq import get_current_job

    job = get_current_job()
    job_id = job.id if job is not None else "?"
    note(f"start {job_id} {os.getpid()}")
    hold = os.environ.get(HOLD_ENV)
    if hold and Path(hold).exists():
        note(f"held {job_id} {os.getpid()}")
        deadline = time.monotonic() + 120
        while Path(hold).exists() and time.monotonic() < deadline:
            time.sleep(0.02)
    result = _evaluate_batch(payload)
    note(f"end {job_id}")
    return result


def read_log(path: Path) -> list[list[str]]:
    """The log's lines, each split into words, in the order they were written."""
    if not path.exists():
        return []
    return [line.split() for line in path.read_text().splitlines() if line.strip()]
