"""The shared Redis and worker probes against a real Redis, and one that does not answer."""

from __future__ import annotations

import os
import socket
import tempfile
from pathlib import Path

import pytest

from dispatch.health import Check, check_redis, check_worker, noted_worker, notes_folder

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


@pytest.fixture
def notes(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A temporary folder of this test's own, where noted_worker writes."""
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    return notes_folder()


@pytest.mark.redis
def test_a_worker_counts_only_once_a_live_process_here_noted_its_name(
    redis_url: str, queue_name: str, notes: Path
) -> None:
    """Containers in the host's network share the hostname, and each one's worker may be
    its pid 7: a registration with this host's name and a pid alive here may be another
    container's worker. It counts only when a live process here noted it, and was made
    after that process started (a dead worker's note, its pid now another process's,
    vouches for nothing)."""
    from rq import Worker

    from dispatch.connection import job_queue, redis_connection

    connection = redis_connection(redis_url, timeout=5)
    queues = [job_queue(connection, queue_name)]
    other = Worker(queues, connection=connection, name=f"{queue_name}-other")
    mine = Worker(queues, connection=connection, name=f"{queue_name}-mine")
    other.register_birth()  # this host's name, and this test's pid: alive here
    try:
        assert not check_worker(redis_url, queue_name).ok
        with noted_worker(mine.name):
            assert not check_worker(redis_url, queue_name).ok  # noted, but not registered
            mine.register_birth()
            mine.set_state("idle")
            assert (notes / str(os.getpid())).read_text() == mine.name
            assert check_worker(redis_url, queue_name) == Check(
                True, f"queue {queue_name!r}: {mine.name} (idle)"
            )
            connection.hset(mine.key, "birth", "2000-01-01T00:00:00.000000Z")
            assert not check_worker(redis_url, queue_name).ok
        assert not (notes / str(os.getpid())).exists()
    finally:
        for worker in (other, mine):
            worker.register_death()
        connection.close()
