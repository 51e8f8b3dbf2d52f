"""The evaluations in flight on a queue: what the jobs on it and on its workers hold.

An evaluation waiting for its result is nowhere but here and in its coordinator's memory
(the database records it once it is finished), so what waits is read from Redis: the
batch jobs queued and started, by the count of evaluations each one's description names
(written by the coordinator's dispatcher, `batch_description`).
"""

from __future__ import annotations

import re
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from redis import Redis
    from rq import Queue

__all__ = ["batch_description", "batch_evaluations", "evaluations_in_flight"]

_BATCH = re.compile(r"^gaitlab batch \S+ \((\d+) evaluations\)$")


def batch_description(job_id: str, evaluations: int) -> str:
    """The RQ description of a batch job of `evaluations` pairs."""
    return f"gaitlab batch {job_id} ({evaluations} evaluations)"


def batch_evaluations(description: str | bytes | None) -> int:
    """The evaluations a batch job's description names; 0 for any other job."""
    if isinstance(description, bytes):
        description = description.decode("utf-8", "replace")
    found = _BATCH.match(description or "")
    return int(found.group(1)) if found else 0


def evaluations_in_flight(connection: Redis, queue: Queue) -> int:
    """Evaluations of the batch jobs queued on `queue` or started by its workers (a job
    that ended waits for its coordinator's next poll, and is counted no longer)."""
    from rq.job import Job
    from rq.registry import StartedJobRegistry

    ids = list(
        dict.fromkeys([*queue.get_job_ids(), *StartedJobRegistry(queue=queue).get_job_ids()])
    )
    if not ids:
        return 0
    pipe = connection.pipeline(transaction=False)
    for job_id in ids:
        pipe.hget(Job.key_for(job_id), "description")
    return sum(batch_evaluations(d) for d in pipe.execute())
