"""The coordinator's job writes against RQ's own, on a real Redis: the same job read back
by RQ, field by field, and run by a real RQ worker."""

from __future__ import annotations

import json
from collections.abc import Iterator
from typing import Any

import pytest
from redis import Redis
from rq import Queue, Retry
from rq.job import Job

from dispatch.connection import JOB_SERIALIZER, job_fields, job_queue, redis_connection
from dispatch.enqueue import PER_JOB_FIELDS, JobShape, JobWriter
from dispatch.worker import ResilientWorker

pytestmark = pytest.mark.redis

ECHO = "tests.dispatch.jobs.echo"
FAIL = "tests.dispatch.jobs.fail"
SETUP = {"robot": {"legs": 4}, "sim": {"duration": 10.0, "gravity": [0, 0, -9.81]}}
SHAPE = JobShape(ECHO, timeout=600, result_ttl=3600, failure_ttl=86400, retries=2)

# What a restored job is, to its worker: the call, its limits, its retries, its origin.
ATTRIBUTES = (
    "func_name", "args", "kwargs", "timeout", "result_ttl", "failure_ttl", "ttl",
    "retries_left", "retry_intervals", "origin", "description", "meta", "group_id",
    "worker_name", "started_at", "ended_at", "last_heartbeat", "_success_callback_name",
    "_failure_callback_name", "_stopped_callback_name", "enqueue_at_front_on_retry",
)  # fmt: skip


@pytest.fixture
def queue(redis_url: str, queue_name: str) -> Iterator[Queue]:
    connection = redis_connection(redis_url, timeout=10, connect_timeout=5)
    found = job_queue(connection, queue_name)
    yield found
    for job_id in found.get_job_ids():
        Job(job_id, connection=connection).delete()
    for registry in (found.finished_job_registry, found.failed_job_registry):
        for job_id in registry.get_job_ids():
            found.connection.delete(Job.redis_job_namespace_prefix + job_id)
            registry.remove(job_id)
    found.delete(delete_jobs=True)
    connection.close()


def _payload(items: int) -> dict[str, Any]:
    return {
        "setup": SETUP,
        "items": [{"id": f"g1_f_{i}", "programs": ["(sin t)", "(+ 1 2)"]} for i in range(items)],
        "trajectories": "best",
    }


def _write(queue: Queue, jobs: list[tuple[str, dict[str, Any], str]]) -> None:
    JobWriter(queue).write(queue.connection, SHAPE, jobs)


def _work(queue: Queue) -> None:
    """Serve the queue until it is empty: gaitlab's worker (RQ's, forking a work horse per
    job), in this process."""
    worker = ResilientWorker([queue], connection=queue.connection, serializer=JOB_SERIALIZER)
    worker.work(burst=True)


def _rq_enqueue(queue: Queue, job_id: str, payload: dict[str, Any], description: str) -> Job:
    return queue.enqueue_call(
        SHAPE.function,
        args=(payload,),
        job_id=job_id,
        timeout=SHAPE.timeout,
        result_ttl=SHAPE.result_ttl,
        failure_ttl=SHAPE.failure_ttl,
        retry=Retry(max=SHAPE.retries),
        description=description,
    )


def test_a_written_job_reads_back_as_the_one_rq_enqueues(queue: Queue) -> None:
    connection: Redis = queue.connection
    payload = _payload(4)
    their_id, our_id = f"{queue.name}-theirs", f"{queue.name}-ours"
    _rq_enqueue(queue, their_id, payload, "a batch")
    _write(queue, [(our_id, payload, "a batch")])
    theirs = Job.fetch(their_id, connection=connection, serializer=JOB_SERIALIZER)
    ours = Job.fetch(our_id, connection=connection, serializer=JOB_SERIALIZER)
    for name in ATTRIBUTES:
        assert getattr(ours, name) == getattr(theirs, name), name
    assert ours.args == (payload,) or list(ours.args) == [payload]
    assert ours.get_status(refresh=True) == theirs.get_status(refresh=True) == "queued"
    assert ours.enqueued_at is not None and ours.created_at is not None
    # Every field RQ writes with content, ours writes with the same content (the per-job
    # fields aside); the only ones ours leaves out are RQ's empty ones.
    raw_theirs = connection.hgetall(Job.redis_job_namespace_prefix + their_id)
    raw_ours = connection.hgetall(Job.redis_job_namespace_prefix + our_id)
    for field, value in raw_theirs.items():
        if field in PER_JOB_FIELDS:
            continue
        assert raw_ours.get(field, b"") == value, field
    assert set(raw_ours) <= set(raw_theirs)
    assert queue.get_job_ids() == [their_id, our_id]


@pytest.mark.parametrize(
    "payload",
    [
        _payload(3),
        {"setup": SETUP},
        {"items": [1, 2.5, None, "é"], "trajectories": "none"},
        {"setup": SETUP, "items": [], "extra": {"nested": [True, False]}},
    ],
    ids=["batch", "setup-only", "no-setup", "extra"],
)
def test_the_job_data_is_the_payloads_json(queue: Queue, payload: dict[str, Any]) -> None:
    writer = JobWriter(queue)
    data = writer.data(ECHO, payload)
    assert json.loads(data) == [ECHO, None, [payload], {}]
    assert writer.data(ECHO, payload) == data  # the setup's text, reused, is the same


def test_a_setup_changed_between_jobs_is_serialised_again(queue: Queue) -> None:
    writer = JobWriter(queue)
    first = {"setup": {"a": 1}, "items": []}
    writer.data(ECHO, first)
    second = {"setup": {"a": 2}, "items": []}
    assert json.loads(writer.data(ECHO, second))[2][0] == second


def test_written_jobs_run_on_a_real_rq_worker_in_queue_order(queue: Queue) -> None:
    connection: Redis = queue.connection
    jobs = [(f"{queue.name}-{i}", {**_payload(i + 1), "n": i}, f"batch {i}") for i in range(5)]
    _write(queue, jobs)
    assert [f and f.status for f in job_fields(connection, [j for j, _, _ in jobs])] == [
        "queued"
    ] * 5
    _work(queue)
    for job_id, payload, _ in jobs:
        job = Job.fetch(job_id, connection=connection, serializer=JOB_SERIALIZER)
        assert job.get_status() == "finished"
        result = job.return_value()
        assert result is not None and result["echo"] == payload
    assert job_fields(connection, [jobs[0][0], f"{queue.name}-missing"])[1] is None


def test_a_written_job_that_fails_is_retried_as_rq_retries(queue: Queue) -> None:
    connection: Redis = queue.connection
    shape = JobShape(FAIL, timeout=60, result_ttl=60, failure_ttl=600, retries=1)
    ours, theirs = f"{queue.name}-ours", f"{queue.name}-theirs"
    JobWriter(queue).write(connection, shape, [(ours, {"what": "it"}, "fails")])
    queue.enqueue_call(
        FAIL, args=({"what": "it"},), job_id=theirs, timeout=60, result_ttl=60,
        failure_ttl=600, retry=Retry(max=1),
    )  # fmt: skip
    _work(queue)
    ended = [Job.fetch(i, connection=connection, serializer=JOB_SERIALIZER) for i in (ours, theirs)]
    assert [job.get_status() for job in ended] == ["failed", "failed"]
    assert [job.retries_left for job in ended] == [0, 0]  # the one retry was taken
    assert len(list(ended[0].results())) == len(list(ended[1].results())) >= 1
