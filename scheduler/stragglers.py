"""Stragglers: how long a run's evaluations take, and which running jobs are far past it.

A job running far past its expected time is sent again under a new id, a backup task
(Dean & Ghemawat 2004, "MapReduce: simplified data processing on large clusters",
section 3.6); the first result to arrive wins and the other copy is withdrawn. A result
is a pure function of its payload, so a backup changes nothing but the wait. The
expected time is robust to the stragglers themselves: the median seconds per evaluation
of the run's recent finished jobs, times the job's evaluations.
"""

from __future__ import annotations

import statistics
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass

from core.config import DispatchConfig

__all__ = ["MIN_JOBS", "WINDOW", "Pace", "Straggler"]

# Finished jobs needed before any job is judged: one slow first job is not a pace.
MIN_JOBS = 3
# The pace follows the run's recent jobs (a later generation's programs may be larger).
WINDOW = 256


@dataclass(frozen=True)
class Straggler:
    """A running job past its limit: how long it has run, and what was expected."""

    job_id: str
    seconds: float
    limit: float


class Pace:
    """Seconds per evaluation of a run's finished jobs, and the limit a job may run."""

    def __init__(self, window: int = WINDOW) -> None:
        self._per_evaluation: deque[float] = deque(maxlen=window)

    def add(self, seconds: float | None, evaluations: int) -> None:
        """A finished job's own measure of its seconds, for `evaluations` pairs."""
        if seconds is not None and seconds >= 0 and evaluations > 0:
            self._per_evaluation.append(seconds / evaluations)

    def per_evaluation(self) -> float | None:
        """The median seconds per evaluation; None until MIN_JOBS jobs have finished."""
        if len(self._per_evaluation) < MIN_JOBS:
            return None
        return statistics.median(self._per_evaluation)

    def limit(self, dispatch: DispatchConfig, evaluations: int) -> float | None:
        """Seconds a job of `evaluations` pairs may run before it gets a backup; None while
        the pace is unknown or when backups are off."""
        per = self.per_evaluation()
        if dispatch.backup_tasks == 0 or per is None:
            return None
        return max(dispatch.backup_floor, dispatch.backup_factor * per * evaluations)

    def stragglers(
        self,
        dispatch: DispatchConfig,
        running: Mapping[str, float],
        sizes: Mapping[str, int],
    ) -> list[Straggler]:
        """The running jobs (seconds by job id) past their limit, longest-running first;
        `sizes` gives the evaluations of each job that may still get a backup."""
        found = []
        for job_id, seconds in running.items():
            evaluations = sizes.get(job_id)
            if evaluations is None:
                continue
            limit = self.limit(dispatch, evaluations)
            if limit is not None and seconds > limit:
                found.append(Straggler(job_id, seconds, limit))
        return sorted(found, key=lambda s: (-s.seconds, s.job_id))
