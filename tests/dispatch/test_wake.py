"""dispatch.wake against a real Redis: a round's wait ends with its last job's end, and
with nothing else (an earlier job's end, a late message of an earlier round)."""

from __future__ import annotations

import time
from collections.abc import Iterator

import pytest
from redis import Redis

from dispatch.connection import redis_connection
from dispatch.wake import WAKE_TTL, Wake, announce_end, ended_key, wake_channel

pytestmark = pytest.mark.redis


@pytest.fixture
def wake(redis_url: str) -> Iterator[Wake]:
    wake = Wake(redis_url, wake_channel())
    wake.listen()
    yield wake
    wake.shut()


@pytest.fixture
def worker(redis_url: str) -> Iterator[Redis]:
    """A worker's connection, as the horse announces on it."""
    connection = redis_connection(redis_url)
    yield connection
    connection.close()


def _waited(wake: Wake, seconds: float, out: set[str]) -> float:
    began = time.monotonic()
    wake.wait(seconds, out)
    return time.monotonic() - began


def test_only_the_round_s_last_job_wakes_the_wait(wake: Wake, worker: Redis) -> None:
    wake.expect(["a", "b"], new_round=True)
    assert announce_end(worker, wake.channel, "a") is False  # "b" is still out
    assert _waited(wake, 0.3, {"a", "b"}) >= 0.3 and wake.wakes == 0
    assert announce_end(worker, wake.channel, "b") is True
    wake.wait(60, {"a", "b"})  # without the wake: a minute
    assert wake.wakes == 1
    assert announce_end(worker, wake.channel, "b") is False  # an end told twice counts once


def test_one_message_per_round_whatever_its_jobs(wake: Wake, worker: Redis, redis_url: str) -> None:
    listener = redis_connection(redis_url).pubsub(ignore_subscribe_messages=True)
    listener.subscribe(wake.channel)
    while listener.get_message(timeout=1.0) is None and not listener.subscribed:
        pass  # the subscription confirmed: nothing published can pass it by
    try:
        jobs = [f"job-{n}" for n in range(20)]
        wake.expect(jobs, new_round=True)
        assert [announce_end(worker, wake.channel, j) for j in jobs] == [False] * 19 + [True]
        messages = []
        until = time.monotonic() + 1.0  # what came in over a second: the one message
        while (left := until - time.monotonic()) > 0:
            message = listener.get_message(timeout=left)
            if message is not None:
                messages.append(message["data"].decode())
        assert wake.round is not None and messages == [wake.round]
    finally:
        listener.close()


def test_a_late_message_of_an_earlier_round_does_not_wake_this_one(
    wake: Wake, worker: Redis
) -> None:
    wake.expect(["old"], new_round=True)
    earlier = wake.round
    wake.expect(["new"], new_round=True)
    assert wake.round != earlier
    worker.publish(wake.channel, str(earlier))
    assert _waited(wake, 0.3, {"new"}) >= 0.3 and wake.wakes == 0
    assert announce_end(worker, wake.channel, "new") is True
    wake.wait(60, {"new"})
    assert wake.wakes == 1


def test_a_job_that_never_announced_holds_no_later_round(wake: Wake, worker: Redis) -> None:
    wake.expect(["lost"], new_round=True)  # its horse killed: no announcement ever
    wake.expect(["next"], new_round=True)  # the next round, none out before it
    assert announce_end(worker, wake.channel, "next") is True
    wake.wait(60, {"next"})
    assert wake.wakes == 1


def test_withdrawing_the_last_unannounced_job_ends_the_next_wait(wake: Wake, worker: Redis) -> None:
    wake.expect(["done", "backup"], new_round=True)
    assert announce_end(worker, wake.channel, "done") is False
    wake.forget(["backup"])  # withdrawn: no worker will announce it
    wake.wait(60, {"done"})  # "done" ended unpolled: poll now
    assert wake.wakes == 1
    # Jobs written later in the same round (a resubmission) are waited for again.
    wake.expect(["again"], new_round=False)
    assert _waited(wake, 0.3, {"again"}) >= 0.3 and wake.wakes == 1


def test_every_end_goes_on_the_list_of_ends_until_a_new_round(wake: Wake, worker: Redis) -> None:
    key = ended_key(wake.channel)
    wake.expect(["a", "b"], new_round=True)
    announce_end(worker, wake.channel, "b")
    announce_end(worker, wake.channel, "a")
    announce_end(worker, wake.channel, "a")  # run again by RQ (a retry): pushed again
    assert [e.decode() for e in worker.lrange(key, 0, -1)] == ["b", "a", "a"]
    assert 0 < int(worker.ttl(key)) <= WAKE_TTL
    wake.expect(["c"], new_round=True)  # none out: whatever is left there is stale
    assert worker.exists(key) == 0
    announce_end(worker, wake.channel, "c")
    wake.shut()
    assert worker.exists(key) == 0


def test_the_wait_sleeps_out_its_time_without_redis() -> None:
    wake = Wake("redis://127.0.0.1:9/0", "gaitlab:wake:test")  # nothing listens there
    try:
        wake.expect(["job"], new_round=True)  # no error: polls keep their pace
        assert _waited(wake, 0.3, {"job"}) >= 0.3 and wake.wakes == 0
    finally:
        wake.shut()
