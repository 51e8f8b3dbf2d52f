"""The one place that opens a Redis connection and an RQ queue with the JSON serializer."""

from __future__ import annotations

import socket
from base64 import b64decode
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import datetime
from typing import Any

from redis import Redis
from rq import Queue
from rq.job import Job
from rq.results import Result
from rq.serializers import JSONSerializer
from rq.utils import str_to_date

__all__ = [
    "JOB_SERIALIZER",
    "REDIS_TIMEOUTS",
    "JobFields",
    "JobResult",
    "RedisTimeouts",
    "drain_ended",
    "fetch_jobs",
    "held_on_queue",
    "job_fields",
    "job_queue",
    "latest_results",
    "redis_connection",
]

# Payloads and results are plain JSON, never pickles: a worker of another version (or
# language) can read them, and nothing in Redis can run code when it is loaded.
JOB_SERIALIZER = JSONSerializer


@dataclass(frozen=True)
class RedisTimeouts:
    """Seconds a Redis client of one role waits on the network.

    Across machines a peer behind a broken link answers nothing (no "connection refused"),
    so every wait is bounded: `connect` a new connection, `read` a reply (None: the client
    sets its own, as an RQ worker does: its blocking dequeue's timeout + 10 s), TCP
    keepalive an idle connection (a probe after `keepalive_idle` s of silence, then every
    `keepalive_interval` s; `keepalive_count` unanswered ones drop it) and data sent but
    never acknowledged (TCP_USER_TIMEOUT, the same span); `health_check` pings a connection
    idle that long before it is used again.
    """

    connect: float
    read: float | None
    health_check: float = 15.0
    keepalive_idle: int = 10
    keepalive_interval: int = 5
    keepalive_count: int = 3

    @property
    def dead_after(self) -> float:
        """Seconds of silence after which a connection is given up as dead."""
        return float(self.keepalive_idle + self.keepalive_interval * self.keepalive_count)

    def options(self) -> dict[str, Any]:
        """redis-py's connection options for these timeouts."""
        keepalive: dict[int, int] = {
            socket.TCP_KEEPIDLE: self.keepalive_idle,
            socket.TCP_KEEPINTVL: self.keepalive_interval,
            socket.TCP_KEEPCNT: self.keepalive_count,
        }
        if hasattr(socket, "TCP_USER_TIMEOUT"):  # Linux
            keepalive[socket.TCP_USER_TIMEOUT] = int(self.dead_after * 1000)
        options: dict[str, Any] = {
            "socket_connect_timeout": self.connect,
            "socket_keepalive": True,
            "socket_keepalive_options": keepalive,
            "health_check_interval": self.health_check,
        }
        if self.read is not None:
            options["socket_timeout"] = self.read
        return options


# The one place the fleet's Redis timeouts are set (docs/deployment.md explains them).
REDIS_TIMEOUTS: dict[str, RedisTimeouts] = {
    "coordinator": RedisTimeouts(connect=5, read=10),  # the dispatcher's sends and polls
    "wake": RedisTimeouts(connect=2, read=10),  # the coordinator's listener for round ends
    "api": RedisTimeouts(connect=3, read=5),  # /fleet, /metrics: a page must not hang
    "worker": RedisTimeouts(connect=5, read=None),
    "cli": RedisTimeouts(connect=5, read=10),
}


def redis_connection(
    url: str,
    *,
    role: str = "cli",
    timeout: float | None = None,
    connect_timeout: float | None = None,
) -> Redis:
    """A client for `url` with the timeouts of `role` (REDIS_TIMEOUTS); `timeout` and
    `connect_timeout`, in seconds, replace the role's read and connect timeouts."""
    options = REDIS_TIMEOUTS[role].options()
    if timeout is not None:
        options["socket_timeout"] = timeout
    if connect_timeout is not None:
        options["socket_connect_timeout"] = connect_timeout
    return Redis.from_url(url, **options)


def job_queue(connection: Redis, name: str) -> Queue:
    """The RQ queue `name` on `connection`, JSON-serialised like every gaitlab job."""
    return Queue(name, connection=connection, serializer=JOB_SERIALIZER)


def fetch_jobs(connection: Redis, ids: Sequence[str]) -> list[Job | None]:
    """The jobs with these ids, in order; None for each one Redis no longer holds.

    A job hash without its data (a heartbeat or a meta write that landed after Redis lost
    the job) counts as missing too: rq's fetch_many would raise NoSuchJobError for it.
    """
    from rq.exceptions import NoSuchJobError

    try:
        jobs: list[Job | None] = Job.fetch_many(
            list(ids), connection=connection, serializer=JOB_SERIALIZER
        )
    except NoSuchJobError:
        jobs = []
        for job_id in ids:
            try:
                jobs.extend(
                    Job.fetch_many([job_id], connection=connection, serializer=JOB_SERIALIZER)
                )
            except NoSuchJobError:
                jobs.append(None)
    return jobs


@dataclass(frozen=True)
class JobFields:
    """What a coordinator's poll needs of a job: its status and when it last showed life
    (RQ's timestamps, parsed only when asked: only a started job's are)."""

    status: str
    started: bytes | None = None
    heartbeat: bytes | None = None

    @property
    def started_at(self) -> datetime | None:
        return str_to_date(self.started) if self.started else None

    @property
    def last_heartbeat(self) -> datetime | None:
        return str_to_date(self.heartbeat) if self.heartbeat else None


# Each key's status, started_at and last_heartbeat, flattened (false for a missing one).
_FIELDS_SCRIPT = """
local out = {}
for _, key in ipairs(KEYS) do
  local v = redis.call('HMGET', key, 'status', 'started_at', 'last_heartbeat')
  out[#out + 1] = v[1] or false
  out[#out + 1] = v[2] or false
  out[#out + 1] = v[3] or false
end
return out
"""
# The type and return value of a result stream's latest entry (false, false for a stream
# that is gone): the Lua both result-reading scripts start with.
_LATEST_RESULT = """
local function latest(key)
  local last = redis.call('XREVRANGE', key, '+', '-', 'COUNT', 1)[1]
  local kind, value = false, false
  if last then
    local fields = last[2]
    for i = 1, #fields, 2 do
      if fields[i] == 'type' then kind = fields[i + 1] end
      if fields[i] == 'return_value' then value = fields[i + 1] end
    end
  end
  return kind, value
end
"""
# Each result stream's latest entry, flattened.
_RESULTS_SCRIPT = (
    _LATEST_RESULT
    + """
local out = {}
for _, key in ipairs(KEYS) do
  local kind, value = latest(key)
  out[#out + 1] = kind
  out[#out + 1] = value
end
return out
"""
)
# Keys per script call: a bounded reply, and Redis is not held long by one call.
_CHUNK = 1000


def job_fields(connection: Redis, ids: Sequence[str]) -> list[JobFields | None]:
    """Status, start and last heartbeat of each job, in one round trip per thousand jobs
    (one server-side script reading the three fields of each hash: the payload is never
    read, and the client packs one command, not one per job); None for a job Redis no
    longer holds, or holds without its status (a heartbeat that landed after Redis lost
    the job). redis-py loads the script again after a Redis restart emptied its cache."""
    if not ids:
        return []
    script = _script(connection, "_gaitlab_fields_script", _FIELDS_SCRIPT)
    prefix = Job.redis_job_namespace_prefix
    found: list[JobFields | None] = []
    for start in range(0, len(ids), _CHUNK):
        keys = [prefix + job_id for job_id in ids[start : start + _CHUNK]]
        flat = script(keys=keys)
        for i in range(0, len(flat), 3):
            status, started, beat = flat[i], flat[i + 1], flat[i + 2]
            found.append(
                None
                if status is None
                else JobFields(status.decode(), started or None, beat or None)
            )
    return found


def _script(connection: Redis, name: str, text: str) -> Any:
    """The connection's handle on a script (EVALSHA, loaded again when Redis lost it)."""
    script = getattr(connection, name, None)
    if script is None:
        script = connection.register_script(text)
        setattr(connection, name, script)
    return script


@dataclass(frozen=True)
class JobResult:
    """A job's latest result as RQ's result stream holds it: its type and return value."""

    type: Result.Type
    return_value: Any = None

    @property
    def successful(self) -> bool:
        return self.type == Result.Type.SUCCESSFUL


def latest_results(connection: Redis, ids: Sequence[str]) -> list[JobResult | None]:
    """Each job's latest result (RQ's result stream), in one round trip per thousand jobs
    (a server-side script, as job_fields); None where the stream is gone (the result
    expired, or Redis lost it).

    Decoded as rq.results.Result.restore decodes an entry (its type; its return value,
    base64 of the serializer's bytes), without building the Result: that resolves the
    serializer against a runtime Protocol twice per result, most of a poll's CPU for a
    finished job. tests/dispatch checks the two readings agree on RQ's own entries.
    """
    if not ids:
        return []
    script = _script(connection, "_gaitlab_results_script", _RESULTS_SCRIPT)
    found: list[JobResult | None] = []
    for start in range(0, len(ids), _CHUNK):
        keys = [Result.get_key(job_id) for job_id in ids[start : start + _CHUNK]]
        flat = script(keys=keys)
        found.extend(_job_result(flat[i], flat[i + 1]) for i in range(0, len(flat), 2))
    return found


def _job_result(kind: bytes | None, value: bytes | None) -> JobResult | None:
    """A result stream entry's type and return value as JobResult (None: no entry)."""
    if kind is None:
        return None
    return JobResult(
        Result.Type(int(kind)),
        None if value is None else JOB_SERIALIZER.loads(b64decode(value)),
    )


# The ids a dispatcher's workers pushed as their jobs ended (dispatch.wake), taken off the
# list, each with its job's status and, for a finished one, its latest result's type and
# return value, flattened (false where missing). The job and result keys are the ids with
# RQ's prefixes (ARGV): one standalone Redis, as every gaitlab deployment is.
_DRAIN_SCRIPT = (
    _LATEST_RESULT
    + """
local ids = redis.call('LRANGE', KEYS[1], 0, -1)
if #ids == 0 then return {} end
redis.call('LTRIM', KEYS[1], #ids, -1)
local out = {}
for _, id in ipairs(ids) do
  local status = redis.call('HGET', ARGV[1] .. id, 'status')
  local kind, value = false, false
  if status == 'finished' then kind, value = latest(ARGV[2] .. id) end
  out[#out + 1] = id
  out[#out + 1] = status or false
  out[#out + 1] = kind
  out[#out + 1] = value
end
return out
"""
)


def drain_ended(
    connection: Redis, key: str
) -> list[tuple[str, JobFields | None, JobResult | None]]:
    """What the list `key` holds of ended jobs, taken off it in one script call: each id
    with its status (None: Redis no longer holds the job) and, if it finished, its latest
    result (None: the result stream is gone), decoded as latest_results decodes it. An id
    pushed twice (a job RQ ran again) comes twice."""
    script = _script(connection, "_gaitlab_drain_script", _DRAIN_SCRIPT)
    flat = script(keys=[key], args=[Job.redis_job_namespace_prefix, Result.get_key("")])
    found: list[tuple[str, JobFields | None, JobResult | None]] = []
    for i in range(0, len(flat), 4):
        job_id, status, kind, value = flat[i : i + 4]
        fields = None if status is None else JobFields(status.decode())
        found.append((job_id.decode(), fields, _job_result(kind, value)))
    return found


# The ids on a queue list whose job hashes Redis holds (a job lost while its id stayed on
# the list is left out).
_HELD_SCRIPT = """
local held = {}
for _, id in ipairs(redis.call('LRANGE', KEYS[1], 0, -1)) do
  if redis.call('EXISTS', ARGV[1] .. id) == 1 then held[#held + 1] = id end
end
return held
"""


def held_on_queue(connection: Redis, queue_key: str) -> set[str]:
    """The ids on the queue list `queue_key` (every run's) whose job hashes Redis still
    holds: jobs waiting, as they should. One script call, checked in Redis: no id is
    sent for it."""
    script = _script(connection, "_gaitlab_held_script", _HELD_SCRIPT)
    return {
        member.decode()
        for member in script(keys=[queue_key], args=[Job.redis_job_namespace_prefix])
    }
