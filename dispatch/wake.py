"""The end of a round's last job, announced as it happens, so that a coordinator waiting
on it wakes then rather than at its next poll.

A dispatcher keeps in Redis the set of its jobs out (`expect`) and names it in their meta
(`WAKE_META`); a gaitlab worker, once a job's outcome is stored, removes the job from that
set and pushes its id on the dispatcher's list of ends (`announce_end`, one script call),
and the worker that empties the set publishes the round's number on the dispatcher's
channel: one message per round, not one per job (docs/measurements.md, the
`bench/scale.py --batch-size 1` row). Best effort: a lost message only leaves the wait to
end at the next poll. docs/architecture.md, "Waking on a round's end", says the rest.
"""

from __future__ import annotations

import logging
import time
import uuid
from collections.abc import Collection, Sequence
from contextlib import suppress
from typing import TYPE_CHECKING

from redis.exceptions import RedisError

if TYPE_CHECKING:
    from redis import Redis
    from redis.client import PubSub

__all__ = [
    "RESUBSCRIBE_SECONDS",
    "WAKE_META",
    "WAKE_TTL",
    "Wake",
    "announce_end",
    "ended_key",
    "wake_channel",
]

log = logging.getLogger("gaitlab.dispatch")

# The job.meta key naming the channel a job's end is announced on.
WAKE_META = "gaitlab_wake"

# Seconds a dispatcher's set of jobs out and its round number outlive its last `expect`
# (a coordinator that died leaves them to expire).
WAKE_TTL = 86_400

# A worker's end of a job: its id pushed on the list of ends (what the dispatcher's next
# poll reads, dispatch.connection.drain_ended), and out of the set; the one that empties
# the set announces the round.
_ANNOUNCE = """
redis.call('RPUSH', KEYS[3], ARGV[1])
redis.call('EXPIRE', KEYS[3], ARGV[3])
if redis.call('SREM', KEYS[1], ARGV[1]) == 1 and redis.call('SCARD', KEYS[1]) == 0 then
  redis.call('PUBLISH', ARGV[2], redis.call('GET', KEYS[2]) or '0')
  return 1
end
return 0
"""

# After the subscription failed, how long the waits are plain sleeps before it is tried
# again (a Redis that is down is not asked on every wait).
RESUBSCRIBE_SECONDS = 5.0


def wake_channel() -> str:
    """A new channel name: one per dispatcher, so it hears its own jobs only."""
    return f"gaitlab:wake:{uuid.uuid4().hex}"


def _keys(channel: str) -> tuple[str, str, str]:
    """The set of the jobs out, the round number and the list of ends, named after the
    channel."""
    return f"{channel}:out", f"{channel}:round", ended_key(channel)


def ended_key(channel: str) -> str:
    """The list the workers push their ended jobs' ids on (dispatch.polling drains it)."""
    return f"{channel}:ended"


def announce_end(connection: Redis, channel: str, job_id: str) -> bool:
    """A worker's part: `job_id` has ended, its outcome stored. Its id goes on the list of
    ends; True if it was the round's last job out (the round's number is then published on
    `channel`)."""
    script = connection.register_script(_ANNOUNCE)
    return bool(script(keys=list(_keys(channel)), args=[job_id, channel, WAKE_TTL]))


class Wake:
    """A dispatcher's rounds: the jobs it has out, and waits that end with the round.

    It has a client of its own that never retries: should Redis go away, a wait falls
    back to sleeping at once (redis-py's retries, with their backoff, could hold it past
    the poll, and the coordinator's lease renewals with it)."""

    def __init__(self, redis_url: str, channel: str) -> None:
        from redis.backoff import NoBackoff
        from redis.retry import Retry

        from dispatch.connection import redis_connection

        self.connection = redis_connection(redis_url, role="wake")
        self.connection.set_retry(Retry(NoBackoff(), 0))
        self.channel = channel
        self.round: str | None = None  # this round's number as announced; None: unknown
        self.emptied = False  # the round's jobs all withdrawn or ended, no message to come
        self.wakes = 0  # waits cut short (what the tests and benches read)
        self._pubsub: PubSub | None = None
        self._retry_at = 0.0

    def expect(self, job_ids: Sequence[str], *, new_round: bool) -> None:
        """Note jobs about to be written (before any worker can take them). With
        `new_round` (no job is out) the set starts afresh: a job dropped last round without
        an announcement (lost, adopted) must not hold this round's wake."""
        if not job_ids:
            return
        out, round_key, ended = _keys(self.channel)
        try:
            with self.connection.pipeline(transaction=True) as pipe:
                if new_round:
                    pipe.delete(out, ended)  # no job out: what the list holds is stale
                    pipe.incr(round_key)
                    pipe.expire(round_key, WAKE_TTL)
                pipe.sadd(out, *job_ids)
                pipe.expire(out, WAKE_TTL)
                replies = pipe.execute()
        except RedisError as error:
            log.info("wake set unavailable (%s); polls keep their pace", error)
            self.round = None
            return
        if new_round:
            self.round = str(replies[1])
        self.emptied = False

    def forget(self, job_ids: Sequence[str]) -> None:
        """Jobs withdrawn: they will not announce. Should that leave none of the round's
        jobs unannounced, the next wait ends at once (no worker will publish it)."""
        if not job_ids:
            return
        out = _keys(self.channel)[0]
        try:
            with self.connection.pipeline(transaction=True) as pipe:
                pipe.srem(out, *job_ids)
                pipe.scard(out)
                removed, left = pipe.execute()
        except RedisError:
            return
        if removed and not left:
            self.emptied = True

    def wait(self, seconds: float, out: Collection[str]) -> None:
        """Sleep `seconds`, or less: until the round's last job out has announced its end."""
        deadline = time.monotonic() + seconds
        if self.emptied and len(out):
            self._woken()
            return
        pubsub = self._subscribed()
        if pubsub is None or self.round is None or not len(out):
            time.sleep(max(0.0, seconds))
            return
        try:
            while True:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    return
                message = pubsub.get_message(ignore_subscribe_messages=True, timeout=remaining)
                if message is not None and _text(message.get("data")) == self.round:
                    self._woken()
                    return
        except RedisError as error:
            log.info("wake channel lost (%s); waiting out the poll interval", error)
            self.close()
            self._retry_at = time.monotonic() + RESUBSCRIBE_SECONDS
            time.sleep(max(0.0, deadline - time.monotonic()))

    def _woken(self) -> None:
        # Consumed: the jobs a poll does not report (RQ sent a failed one again, under its
        # id) wake no other wait of this round; the next poll's pace holds for them.
        self.emptied = False
        self.wakes += 1

    def listen(self) -> None:
        """Subscribe now, if not yet: before jobs are sent, so no end is announced unheard
        (what comes in waits on the socket for the next wait)."""
        self._subscribed()

    def _subscribed(self) -> PubSub | None:
        if self._pubsub is not None:
            return self._pubsub
        if time.monotonic() < self._retry_at:
            return None
        pubsub = self.connection.pubsub()
        try:
            pubsub.subscribe(self.channel)
        except RedisError as error:
            # Tried every RESUBSCRIBE_SECONDS while Redis is away: the dispatcher's outage
            # line tells the outage once; this is the detail.
            log.debug("wake channel unavailable (%s); polls keep their pace", error)
            pubsub.close()
            self._retry_at = time.monotonic() + RESUBSCRIBE_SECONDS
            return None
        self._pubsub = pubsub
        return pubsub

    def close(self) -> None:
        """Drop the subscription (the next wait subscribes again); the client stays."""
        pubsub, self._pubsub = self._pubsub, None
        if pubsub is not None:
            with suppress(RedisError):
                pubsub.close()

    def shut(self) -> None:
        """Drop the subscription, the set, the round and the list of ends, and the
        client's connections."""
        self.close()
        with suppress(RedisError):
            self.connection.delete(*_keys(self.channel))
        self.connection.close()


def _text(data: object) -> str:
    return data.decode() if isinstance(data, bytes) else str(data)
