"""The one Redis/RQ factory against a real Redis: jobs stored as JSON, never as pickles."""

from __future__ import annotations

import json
import socket
import zlib

import pytest

from dispatch.connection import (
    JOB_SERIALIZER,
    REDIS_TIMEOUTS,
    fetch_jobs,
    job_queue,
    redis_connection,
)

pytestmark = pytest.mark.redis


def test_a_job_is_stored_as_json_and_read_back_by_id(redis_url: str, queue_name: str) -> None:
    connection = redis_connection(redis_url, timeout=5, connect_timeout=5)
    queue = job_queue(connection, queue_name)
    try:
        assert queue.serializer is JOB_SERIALIZER
        job = queue.enqueue_call("tests.dispatch.jobs.echo", args=({"a": 1},), job_id=queue_name)
        raw = connection.hget(f"rq:job:{job.id}", "data")
        assert raw is not None
        function, _instance, args, _kwargs = json.loads(zlib.decompress(raw))
        assert function == "tests.dispatch.jobs.echo" and args == [{"a": 1}]
        found, missing = fetch_jobs(connection, [job.id, f"{queue_name}-none"])
        assert missing is None and found is not None and list(found.args) == [{"a": 1}]
    finally:
        queue.empty()
        connection.close()


def test_every_connection_has_bounded_network_waits(redis_url: str) -> None:
    for role, timeouts in REDIS_TIMEOUTS.items():
        connection = redis_connection(redis_url, role=role)
        kwargs = connection.connection_pool.connection_kwargs
        assert kwargs["socket_connect_timeout"] == timeouts.connect
        assert kwargs["socket_keepalive"] is True
        assert kwargs["health_check_interval"] == timeouts.health_check
        options = kwargs["socket_keepalive_options"]
        assert options[socket.TCP_KEEPIDLE] == timeouts.keepalive_idle
        assert options[socket.TCP_USER_TIMEOUT] == timeouts.dead_after * 1000
        assert kwargs.get("socket_timeout") == timeouts.read  # the worker's: RQ's to set
        assert connection.ping()
        connection.close()


def test_explicit_timeouts_replace_the_roles(redis_url: str) -> None:
    given = redis_connection(redis_url, timeout=2.5, connect_timeout=1.5)
    kwargs = given.connection_pool.connection_kwargs
    assert (kwargs["socket_timeout"], kwargs["socket_connect_timeout"]) == (2.5, 1.5)
    # A worker's: no read timeout of its own, so the URL's options (here 7 s) still count.
    worker = redis_connection(f"{redis_url}?socket_timeout=7", role="worker")
    assert worker.connection_pool.connection_kwargs["socket_timeout"] == 7
    assert worker.ping()
    given.close()
    worker.close()


def test_a_job_fragment_without_data_counts_as_missing(redis_url: str, queue_name: str) -> None:
    connection = redis_connection(redis_url, timeout=5, connect_timeout=5)
    queue = job_queue(connection, queue_name)
    whole = queue.enqueue_call("tests.dispatch.jobs.echo", args=({"a": 1},), job_id=queue_name)
    fragment = f"{queue_name}-fragment"
    connection.hset(f"rq:job:{fragment}", "last_heartbeat", "2030-01-01T00:00:00Z")
    try:
        jobs = fetch_jobs(connection, [whole.id, fragment, f"{queue_name}-never"])
        assert [j is not None for j in jobs] == [True, False, False]
        assert jobs[0] is not None and jobs[0].id == whole.id
    finally:
        connection.delete(f"rq:job:{fragment}")
        whole.delete()
        connection.close()


def test_results_read_as_rq_reads_them(redis_url: str, queue_name: str) -> None:
    """latest_results decodes RQ's result stream itself (no Result objects): for what a
    worker writes on success and on failure, it reads what rq.results.Result does."""
    from rq.results import Result

    from dispatch.connection import latest_results

    connection = redis_connection(redis_url, timeout=5, connect_timeout=5)
    queue = job_queue(connection, queue_name)
    try:
        done = queue.enqueue_call("tests.dispatch.jobs.echo", args=({"a": [1.5, None]},))
        failed = queue.enqueue_call("tests.dispatch.jobs.echo", args=({},))
        Result.create(done, Result.Type.SUCCESSFUL, 60, return_value={"x": [0.1, True]})
        Result.create_failure(failed, 60, exc_string="Traceback: boom")
        ids = [done.id, failed.id, f"{queue_name}-none"]
        ours = latest_results(connection, ids)
        theirs = [Result.fetch_latest(job, serializer=JOB_SERIALIZER) for job in (done, failed)]
        assert [(r.type, r.return_value) for r in ours[:2] if r is not None] == [
            (r.type, r.return_value) for r in theirs if r is not None
        ]
        first, second, missing = ours
        assert first is not None and first.successful
        assert first.return_value == {"x": [0.1, True]}
        assert second is not None and not second.successful and missing is None
    finally:
        queue.empty()
        connection.close()


def test_the_list_of_ends_is_read_with_each_job_s_status_and_result(
    redis_url: str, queue_name: str
) -> None:
    """drain_ended takes the ids off the list, in order, each with what RQ stored of its
    job: status, and for a finished one its latest result as RQ's Result reads it."""
    from rq.results import Result

    from dispatch.connection import drain_ended

    connection = redis_connection(redis_url, timeout=5, connect_timeout=5)
    queue = job_queue(connection, queue_name)
    key = f"{queue_name}:ended"
    try:
        done = queue.enqueue_call("tests.dispatch.jobs.echo", args=({},))
        failed = queue.enqueue_call("tests.dispatch.jobs.echo", args=({},))
        Result.create(done, Result.Type.SUCCESSFUL, 60, return_value={"x": [0.1, True]})
        done.set_status("finished")
        failed.set_status("failed")
        connection.rpush(key, done.id, failed.id, f"{queue_name}-gone", done.id)
        drained = drain_ended(connection, key)
        assert [(i, f and f.status) for i, f, _ in drained] == [
            (done.id, "finished"),
            (failed.id, "failed"),
            (f"{queue_name}-gone", None),
            (done.id, "finished"),
        ]
        first = drained[0][2]
        assert first is not None and first.successful and first.return_value == {"x": [0.1, True]}
        assert drained[1][2] is None and drained[2][2] is None  # only a finished job's is read
        assert drain_ended(connection, key) == [] and connection.exists(key) == 0
    finally:
        queue.empty()
        connection.delete(key)
        connection.close()


def test_the_jobs_held_on_a_queue_are_those_whose_hashes_redis_keeps(
    redis_url: str, queue_name: str
) -> None:
    from dispatch.connection import held_on_queue

    connection = redis_connection(redis_url, timeout=5, connect_timeout=5)
    queue = job_queue(connection, queue_name)
    try:
        kept = queue.enqueue_call("tests.dispatch.jobs.echo", args=({},))
        lost = queue.enqueue_call("tests.dispatch.jobs.echo", args=({},))
        connection.delete(lost.key)  # its id stays on the list, its hash is gone
        assert held_on_queue(connection, queue.key) == {kept.id}
        assert held_on_queue(connection, f"{queue.key}-empty") == set()
    finally:
        queue.empty()
        connection.close()
