"""Job ends the workers announce, so that a coordinator waiting on its last jobs wakes when
they end rather than at its next poll.

RQDispatcher.collect polls Redis at most once per poll interval. A round whose last job
ends just after a poll waits for the next one: 0.1 s on average at the default 0.2 s, dead
time for the whole fleet, in every round. EA-s's steady-state rounds run one after the
other, so on a big fleet that wait is a large part of their chain.

So a dispatcher names a channel of its own in its jobs' meta (`WAKE_META`, written with
the job hash: dispatch.enqueue's JobShape.wake); a gaitlab worker publishes the job's id
there when the job has ended, its outcome stored (dispatch.worker); and between its polls
the dispatcher reads the channel, and polls at once when every job it has out has
announced its end. While some job is still running, the wait lasts as long as before, so
the wake adds no polls, only the reading of one short message per job.

Best effort on both sides: a message lost (Redis restarted, the subscription dropped, a
job adopted from another coordinator, a horse killed before it announced) only leaves
that wait to end at the next poll, as it did before.
"""

from __future__ import annotations

import logging
import time
import uuid
from collections.abc import Collection
from contextlib import suppress
from typing import TYPE_CHECKING, Any

from redis.exceptions import RedisError

if TYPE_CHECKING:
    from redis.client import PubSub

__all__ = ["RESUBSCRIBE_SECONDS", "WAKE_META", "Wake", "wake_channel"]

log = logging.getLogger("gaitlab.dispatch")

# The job.meta key naming the channel a job's end is announced on.
WAKE_META = "gaitlab_wake"

# After the subscription failed, how long the waits are plain sleeps before it is tried
# again (a Redis that is down is not asked on every wait).
RESUBSCRIBE_SECONDS = 5.0


def wake_channel() -> str:
    """A new channel name: one per dispatcher, so it hears its own jobs only."""
    return f"gaitlab:wake:{uuid.uuid4().hex}"


class Wake:
    """The ends announced on one channel, and waits that end once every job out has.

    It has a client of its own that never retries: should Redis go away, a wait falls
    back to sleeping at once (redis-py's retries, with their backoff, could hold it past
    the poll, and the coordinator's lease renewals with it)."""

    def __init__(self, redis_url: str, channel: str) -> None:
        from redis.backoff import NoBackoff
        from redis.retry import Retry

        from dispatch.connection import redis_connection

        self.connection = redis_connection(redis_url, timeout=10, connect_timeout=2)
        self.connection.set_retry(Retry(NoBackoff(), 0))
        self.channel = channel
        self.ended: set[str] = set()  # jobs out that announced their end, not polled yet
        self.wakes = 0  # waits cut short (what the tests and benches read)
        self._pubsub: PubSub | None = None
        self._retry_at = 0.0

    def wait(self, seconds: float, out: Collection[str]) -> None:
        """Sleep `seconds`, or less: until every job in `out` has announced its end."""
        deadline = time.monotonic() + seconds
        pubsub = self._subscribed()
        if pubsub is None:
            time.sleep(seconds)
            return
        self.ended = {job_id for job_id in self.ended if job_id in out}
        try:
            while not (len(out) and len(self.ended) >= len(out)):
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    return
                message = pubsub.get_message(ignore_subscribe_messages=True, timeout=remaining)
                job_id = _job_id(message)
                if job_id is not None and job_id in out:
                    self.ended.add(job_id)
        except RedisError as error:
            log.info("wake channel lost (%s); waiting out the poll interval", error)
            self.close()
            self._retry_at = time.monotonic() + RESUBSCRIBE_SECONDS
            time.sleep(max(0.0, deadline - time.monotonic()))
            return
        # Consumed: a job the next poll does not report (RQ sent a failed one again, under
        # its id) wakes a wait again only when it announces its next end.
        self.ended.clear()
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
            log.info("wake channel unavailable (%s); polls keep their pace", error)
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
        """Drop the subscription and the client's connections."""
        self.close()
        self.connection.close()


def _job_id(message: dict[str, Any] | None) -> str | None:
    if message is None or message.get("type") != "message":
        return None
    data = message.get("data")
    return data.decode() if isinstance(data, bytes) else str(data)
