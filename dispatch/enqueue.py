"""A coordinator's batches written to Redis as RQ's own enqueue writes them, minus its cost.

RQ's Queue.enqueue_many builds a Job object per job, serialises it field by field, and
sends two HSETs and an RPUSH for it: about 0.3 ms of the coordinator's CPU per job, most
of all the work the coordinator did for an evaluation (most of that, redis-py packing
each field of each hash). The job hashes of one run's batches differ only in id,
payload, description and timestamps; so the fields RQ would write are built once per
job shape (timeout, TTLs, retries) by RQ itself, from a template job, and a script in
Redis writes each job's hash from them and its own four, then pushes the ids: the
client sends three values per job. The payload is JSON (dispatch.connection's
JOB_SERIALIZER) with the run's setup, which every batch carries, serialised once.

What a worker reads back is what it would have read from RQ's own write:
tests/dispatch/test_enqueue.py holds the two writes field by field against each other
and runs the jobs on a real RQ worker.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from rq.utils import now, utcformat

from dispatch.connection import _script
from dispatch.wake import WAKE_META

if TYPE_CHECKING:
    from redis import Redis
    from redis.typing import EncodableT
    from rq import Queue

__all__ = ["PER_JOB_FIELDS", "JobShape", "JobWriter"]

# The fields of RQ's hash that differ from job to job of one shape.
PER_JOB_FIELDS = frozenset({b"data", b"description", b"created_at", b"enqueued_at"})


# ARGV: the count of shared fields, those fields and values, the time stamp, the job key
# prefix, then (job id, data, description) per job. The job hashes are keys the script
# computes, not KEYS: fine on one Redis, not on a Redis Cluster (nor is RQ).
_ENQUEUE = """
local shared = tonumber(ARGV[1])
local base = {}
for i = 2, 1 + 2 * shared do base[#base + 1] = ARGV[i] end
local stamp = ARGV[2 + 2 * shared]
local prefix = ARGV[3 + 2 * shared]
redis.call('SADD', KEYS[2], KEYS[1])
local ids = {}
for i = 4 + 2 * shared, #ARGV, 3 do
  local id = ARGV[i]
  redis.call('HSET', prefix .. id, 'data', ARGV[i + 1], 'description', ARGV[i + 2],
             'created_at', stamp, 'enqueued_at', stamp, unpack(base))
  ids[#ids + 1] = id
end
redis.call('RPUSH', KEYS[1], unpack(ids))
return #ids
"""
# Jobs per script call: Lua's unpack takes a few thousand values at most.
_CHUNK = 1000


@dataclass(frozen=True)
class JobShape:
    """What one run's batches share in RQ: function, timeout, TTLs, retries, wake channel."""

    function: str
    timeout: int
    result_ttl: int
    failure_ttl: int
    retries: int  # attempts after the first (RQ's Retry(max=...)), 0 for none
    wake: str | None = None  # the channel a job's end is announced on (dispatch.wake)


class JobWriter:
    """Writes jobs of a shape onto `queue` as RQ's enqueue would, in the caller's pipeline."""

    def __init__(self, queue: Queue) -> None:
        self.queue = queue
        self._templates: dict[JobShape, dict[EncodableT, EncodableT]] = {}
        self._setup: tuple[Any, str] | None = None  # (the setup dict, its JSON text)

    def template(self, shape: JobShape) -> dict[EncodableT, EncodableT]:
        """RQ's own hash for a queued job of this shape, but for its per-job fields."""
        found = self._templates.get(shape)
        if found is None:
            from rq import Retry
            from rq.job import JobStatus

            job = self.queue.create_job(
                shape.function,
                args=({},),
                job_id="gaitlab-template",
                timeout=shape.timeout,
                result_ttl=shape.result_ttl,
                failure_ttl=shape.failure_ttl,
                retry=Retry(max=shape.retries) if shape.retries > 0 else None,
                meta={WAKE_META: shape.wake} if shape.wake else None,
            )
            # What Queue._prepare_for_queue sets before it saves a job.
            job.origin = self.queue.name
            job.enqueued_at = now()
            job._status = JobStatus.QUEUED  # noqa: SLF001 - set_status writes it with the hash
            # Empty fields read back as absent ones do (Job.restore), and cost a field each.
            found = {
                str(k).encode(): v.encode() if isinstance(v, str) else v
                for k, v in job.to_dict().items()
                if v != "" and str(k).encode() not in PER_JOB_FIELDS
            }
            self._templates[shape] = found
        return found

    def data(self, function: str, payload: Mapping[str, Any]) -> bytes:
        """RQ's job data for `function(payload)`: the JSON of (function, None, [payload],
        {}), the payload's setup serialised once for all the jobs that share it."""
        text = self._payload_text(payload)
        # Not zlib-compressed as RQ's own is: Job.restore takes data that does not
        # decompress as it is (JSON never starts like a zlib stream), and compressing cost
        # as much as building it for a payload of 3 kB that Redis holds for seconds.
        return f"[{json.dumps(function)},null,[{text}],{{}}]".encode()

    def _payload_text(self, payload: Mapping[str, Any]) -> str:
        setup = payload.get("setup")
        if setup is None:
            return json.dumps(payload)
        if self._setup is None or self._setup[0] is not setup:
            self._setup = (setup, json.dumps(setup))
        rest = {k: v for k, v in payload.items() if k != "setup"}
        body = json.dumps(rest)[1:]  # "...}" or "}" when the setup is all there is
        return '{"setup":' + self._setup[1] + ("," + body if len(body) > 1 else body)

    def write(
        self,
        connection: Redis,
        shape: JobShape,
        jobs: Sequence[tuple[str, Mapping[str, Any], str]],
    ) -> None:
        """Queue (job id, payload, description) jobs: their hashes, then their ids on the
        queue in one RPUSH, by one script call per thousand jobs (atomic: no worker pops an
        id without its hash, as with RQ's own enqueue, which pushes each after its hash)."""
        from rq.job import Job

        if not jobs:
            return
        shared: list[EncodableT] = []
        for field, value in self.template(shape).items():
            shared.extend((field, value))
        stamp = utcformat(now())
        head: list[EncodableT] = [len(shared) // 2, *shared, stamp, Job.redis_job_namespace_prefix]
        script = _script(connection, "_gaitlab_enqueue_script", _ENQUEUE)
        for start in range(0, len(jobs), _CHUNK):
            args = list(head)
            for job_id, payload, description in jobs[start : start + _CHUNK]:
                args.extend((job_id, self.data(shape.function, payload), description))
            script(keys=[self.queue.key, self.queue.redis_queues_keys], args=args)
