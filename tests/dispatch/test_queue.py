"""The RQ backend's single-job face (the API's) against a real Redis and a real
`gaitlab worker` process: results, failures, timeouts, adoption by id, Redis gone."""

from __future__ import annotations

import os
import time
import uuid
from collections.abc import Iterator

import pytest

from dispatch.backends import RQDispatcher
from dispatch.exceptions import JobFailed, JobTimeout, QueueUnavailable
from dispatch.interfaces import JobState
from tests.scheduler.fleet import WorkerFleet, env_for, wait_for

pytestmark = [pytest.mark.redis, pytest.mark.slow]  # real RQ worker processes

ECHO = "tests.dispatch.jobs.echo"
FAIL = "tests.dispatch.jobs.fail"
SLEEP = "tests.dispatch.jobs.sleep"
DEAD_REDIS = "redis://127.0.0.1:9/0"  # nothing listens there: a real refused connection


@pytest.fixture(scope="module")
def served_queue(tmp_path_factory: pytest.TempPathFactory, redis_server_url: str) -> Iterator[str]:
    """A queue of this module's own with one live `gaitlab worker` on it."""
    from rq import Worker

    from dispatch.connection import job_queue, redis_connection

    name = f"gaitlab-test-{uuid.uuid4().hex[:10]}"
    tmp = tmp_path_factory.mktemp("queue")
    base = {k: v for k, v in os.environ.items() if not k.startswith(("GAITLAB_", "DATABASE_"))}
    env = env_for(
        base, GAITLAB_HOME=str(tmp / "home"), REDIS_URL=redis_server_url, GAITLAB_QUEUE=name
    )
    connection = redis_connection(redis_server_url)
    fleet = WorkerFleet(env, tmp)
    fleet.start(1)
    try:
        queue = job_queue(connection, name)
        wait_for(lambda: Worker.all(queue=queue), 60, "the worker to register")
        yield name
    finally:
        fleet.stop()
        connection.close()


@pytest.fixture
def jobs(served_queue: str, redis_url: str) -> Iterator[RQDispatcher]:
    dispatcher = RQDispatcher(redis_url, queue=served_queue)
    yield dispatcher
    dispatcher.close()


def _settled(jobs: RQDispatcher, job_id: str, seconds: float = 60) -> JobState:
    return wait_for(lambda: (s := jobs.poll(job_id)).kind != "running" and s, seconds, job_id)


def test_run_returns_what_the_worker_computed(jobs: RQDispatcher) -> None:
    assert jobs.backend == "rq"
    result = jobs.run(ECHO, {"a": [1, 2]}, 60)
    assert result["echo"] == {"a": [1, 2]} and result["worker"] != str(os.getpid())


def test_a_failing_job_is_job_failed_with_its_last_line(jobs: RQDispatcher) -> None:
    with pytest.raises(JobFailed) as failed:
        jobs.run(FAIL, {"what": "the pair"}, 60)
    assert str(failed.value) == "the job failed: tests.dispatch.jobs.Unpicklable: refused the pair"


def test_a_job_past_its_timeout_is_stopped_and_the_worker_is_free_again(
    jobs: RQDispatcher,
) -> None:
    with pytest.raises(JobTimeout, match=r"did not finish within 3 s"):
        jobs.run(SLEEP, {"seconds": 120}, 3)
    started = time.monotonic()
    assert jobs.run(ECHO, {}, 60)["echo"] == {}
    assert time.monotonic() - started < 60  # not behind the abandoned two minutes


def test_a_started_job_is_adopted_by_id_and_a_failed_one_sent_again(jobs: RQDispatcher) -> None:
    job_id = f"gaitlab-test-start-{uuid.uuid4().hex[:8]}"
    assert jobs.poll(job_id) == JobState("missing")
    jobs.start(job_id, ECHO, {"n": 1}, 60)
    first = _settled(jobs, job_id)
    assert first.kind == "finished" and first.result is not None
    jobs.start(job_id, ECHO, {"n": 2}, 60)  # finished: kept, not done again
    assert jobs.poll(job_id) == first
    failing = f"gaitlab-test-start-{uuid.uuid4().hex[:8]}"
    jobs.start(failing, FAIL, {}, 60)
    failed = _settled(jobs, failing)
    assert failed.kind == "failed" and "Unpicklable: refused it" in (failed.error or "")
    jobs.start(failing, ECHO, {"n": 3}, 60)  # failed: deleted, then sent again
    again = _settled(jobs, failing)
    assert again.kind == "finished" and again.result is not None
    assert again.result["echo"] == {"n": 3}


def test_both_faces_share_one_queue(jobs: RQDispatcher, served_queue: str, redis_url: str) -> None:
    batches = RQDispatcher(redis_url, queue=served_queue, job_function=ECHO)
    try:
        job_id = f"gaitlab-test-batch-{uuid.uuid4().hex[:8]}"
        batches.submit(job_id, {"items": []})
        assert jobs.run(ECHO, {"single": True}, 60)["echo"] == {"single": True}
        [outcome] = wait_for(lambda: batches.collect(0.05), 60, "the batch")
        assert outcome.kind == "finished" and outcome.result is not None
        assert outcome.result["echo"] == {"items": []}
        assert jobs.poll(job_id).kind == "finished"  # the API face reads the batch too
    finally:
        batches.close()


def test_without_redis_every_call_is_queue_unavailable() -> None:
    jobs = RQDispatcher(DEAD_REDIS, queue="gaitlab-test-dead")
    try:
        with pytest.raises(QueueUnavailable, match="redis unreachable"):
            jobs.run(ECHO, {}, 5)
        with pytest.raises(QueueUnavailable):
            jobs.start("gaitlab-test-dead-1", ECHO, {}, 5)
        with pytest.raises(QueueUnavailable):
            jobs.poll("gaitlab-test-dead-1")
    finally:
        jobs.close()


def test_the_batch_face_waits_out_a_dead_redis() -> None:
    batches = RQDispatcher(DEAD_REDIS, queue="gaitlab-test-dead")
    try:
        batches.submit("gaitlab-test-dead-2", {"items": []})  # kept, sent once Redis answers
        assert batches.pending() == 1
        assert batches.collect(0.01) == []
        assert batches.pending() == 1
    finally:
        batches.close()


def test_a_withdrawn_started_batch_is_stopped_and_its_worker_takes_the_next(
    served_queue: str,
    redis_url: str,
) -> None:
    from redis import Redis
    from rq.registry import FailedJobRegistry

    sleeper = RQDispatcher(redis_url, queue=served_queue, job_function=SLEEP)
    echo = RQDispatcher(redis_url, queue=served_queue, job_function=ECHO)
    connection = Redis.from_url(redis_url)
    try:
        held = f"gaitlab-test-held-{uuid.uuid4().hex[:8]}"
        sleeper.submit(held, {"seconds": 300, "items": []})
        wait_for(lambda: sleeper.collect(0.05) == [] and held in sleeper.running(), 60, held)
        after = f"gaitlab-test-after-{uuid.uuid4().hex[:8]}"
        echo.submit(after, {"items": []})  # queued behind the one that holds the worker
        sleeper.cancel([held])
        [outcome] = wait_for(lambda: echo.collect(0.05), 60, "the next batch")
        assert outcome.job_id == after and outcome.kind == "finished"
        # The stopped one is never reported, and is deleted once its worker let go of it.
        reported: list[object] = []

        def deleted() -> bool:
            reported.extend(sleeper.collect(0.05))
            return not connection.exists(f"rq:job:{held}")

        wait_for(deleted, 60, "the stopped batch to be deleted")
        assert reported == []
        assert held not in FailedJobRegistry(queue=sleeper.queue).get_job_ids()
        assert sleeper.pending() == 0
    finally:
        sleeper.close()
        echo.close()
        connection.close()


def test_a_round_s_last_job_is_read_when_it_ends_not_at_the_next_poll(
    served_queue: str, redis_url: str
) -> None:
    # Polls a minute apart: the job's end, announced by its worker on the dispatcher's
    # channel, ends the wait (dispatch.wake); without it the outcome would come a minute on.
    sleeper = RQDispatcher(redis_url, queue=served_queue, job_function=SLEEP)
    try:
        job = f"gaitlab-test-wake-{uuid.uuid4().hex[:8]}"
        sleeper.submit(job, {"seconds": 1, "items": []})
        outcomes = sleeper.collect(60)  # the first poll comes at once
        if not outcomes:
            outcomes = sleeper.collect(60)
        assert [(o.job_id, o.kind) for o in outcomes] == [(job, "finished")]
        assert sleeper.wake.wakes == 1
    finally:
        sleeper.close()
