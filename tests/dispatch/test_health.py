"""The shared Redis and worker probes against a real Redis, and one that does not answer."""

from __future__ import annotations

import socket

import pytest

from dispatch.health import Check, check_redis, check_worker

DEAD_REDIS = "redis://127.0.0.1:9/0"


def test_a_failure_is_one_line_naming_the_error() -> None:
    check = Check.failed(ConnectionError("refused\n  at 127.0.0.1:9\n"))
    assert check == Check(False, "ConnectionError: refused at 127.0.0.1:9")
    assert len(Check.failed(ValueError("x" * 1000)).detail) == len("ValueError: ") + 300


def test_redis_that_does_not_answer_fails_with_the_reason() -> None:
    check = check_redis(DEAD_REDIS, timeout=1)
    assert not check.ok and check.detail.startswith("ConnectionError: ")
    assert not check_worker(DEAD_REDIS, "gaitlab", timeout=1).ok


@pytest.mark.redis
def test_a_queue_nobody_serves_has_no_live_worker(redis_url: str, queue_name: str) -> None:
    assert check_redis(redis_url) == Check(True, "answers")
    check = check_worker(redis_url, queue_name)
    assert check == Check(
        False, f"no live worker of host {socket.gethostname()} on queue {queue_name!r}"
    )
