"""Dispatch backends behind one interface: a local process pool, or an RQ queue on Redis.

Each backend serves both faces (dispatch.interfaces): the coordinator's `Dispatcher`
(batches) and the API's `Jobs` (single jobs). Importers take the names from here.
"""

from __future__ import annotations

from dispatch.functions import EVALUATE_BATCH
from dispatch.interfaces import Dispatcher, Jobs, JobState, Outcome
from dispatch.pool import LocalDispatcher
from dispatch.queue import RQDispatcher

__all__ = [
    "JOB_FUNCTION",
    "Dispatcher",
    "JobState",
    "Jobs",
    "LocalDispatcher",
    "Outcome",
    "RQDispatcher",
]

JOB_FUNCTION = EVALUATE_BATCH  # the default job: a batch of pair evaluations
