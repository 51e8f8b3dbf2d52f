"""The RQ dispatcher against a real Redis: what it reports for each fate of a job."""

from __future__ import annotations

import time
import uuid
from pathlib import Path

from redis import Redis

from dispatch.backends import LocalDispatcher, Outcome, RQDispatcher

PAYLOAD = {"setup": {}, "items": []}


def _collect_until(dispatcher: RQDispatcher | LocalDispatcher, seconds: float) -> list[Outcome]:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        outcomes = dispatcher.collect(0.05)
        if outcomes:
            return outcomes
    return []


def test_a_job_vanished_from_redis_is_lost(redis_url: str, queue_name: str) -> None:
    dispatcher = RQDispatcher(redis_url, queue=queue_name, stale_seconds=1)
    job = f"gaitlab-test-vanish-{uuid.uuid4().hex[:8]}"
    dispatcher.submit(job, PAYLOAD)
    assert dispatcher.collect(0.01) == []  # queued, nobody took it: keep waiting
    Redis.from_url(redis_url).delete(f"rq:job:{job}")
    [outcome] = _collect_until(dispatcher, 5)
    assert outcome.kind == "lost" and "vanished" in (outcome.error or "")
    dispatcher.close()


def test_a_job_taken_off_the_queue_and_never_started_is_lost(
    redis_url: str, queue_name: str
) -> None:
    dispatcher = RQDispatcher(redis_url, queue=queue_name, stale_seconds=1)
    job = f"gaitlab-test-stranded-{uuid.uuid4().hex[:8]}"
    dispatcher.submit(job, PAYLOAD)
    # What a worker does when it takes a job (RQ's reliable dequeue), then dies at once.
    connection = Redis.from_url(redis_url)
    queue = dispatcher.queue
    assert connection.lmove(queue.key, queue.intermediate_queue_key) is not None
    started = time.monotonic()
    [outcome] = _collect_until(dispatcher, 10)
    assert outcome.kind == "lost" and "never started" in (outcome.error or "")
    assert time.monotonic() - started >= 1  # not before the stale limit
    dispatcher.close()


def test_a_queued_job_waits_however_long_no_worker_comes(redis_url: str, queue_name: str) -> None:
    dispatcher = RQDispatcher(redis_url, queue=queue_name, stale_seconds=0.5)
    job = f"gaitlab-test-waiting-{uuid.uuid4().hex[:8]}"
    dispatcher.submit(job, PAYLOAD)
    assert _collect_until(dispatcher, 1.5) == []
    assert dispatcher.pending() == 1
    dispatcher.close()


def test_the_local_pool_retries_then_reports_the_error() -> None:
    dispatcher = LocalDispatcher(1, max_attempts=2, job_function="json.no_such_function")
    dispatcher.submit("job-1", PAYLOAD)
    [outcome] = _collect_until(dispatcher, 60)
    assert outcome.kind == "failed" and "no_such_function" in (outcome.error or "")
    dispatcher.close()


def test_the_local_pool_survives_a_process_killed_mid_job(tmp_path: Path) -> None:
    dispatcher = LocalDispatcher(
        1, max_attempts=3, job_function="tests.dispatch.dying_jobs.evaluate_batch"
    )
    marker = tmp_path / "died-once"
    dispatcher.submit("job-1", {**PAYLOAD, "marker": str(marker)})
    [outcome] = _collect_until(dispatcher, 120)
    assert marker.exists(), "the first attempt never ran"
    assert outcome.kind == "finished"
    assert outcome.result is not None and outcome.result["worker"] != marker.read_text()
    dispatcher.close()


def test_withdrawn_queued_jobs_leave_redis_and_are_never_reported(
    redis_url: str, queue_name: str
) -> None:
    dispatcher = RQDispatcher(redis_url, queue=queue_name)
    connection = Redis.from_url(redis_url)
    try:
        ids = [f"gaitlab-test-withdraw-{uuid.uuid4().hex[:8]}-{i}" for i in range(3)]
        for job in ids:
            dispatcher.submit(job, PAYLOAD)
        assert dispatcher.queue.get_job_ids() == ids and dispatcher.running() == {}
        dispatcher.cancel([ids[1], "gaitlab-test-never-submitted"])
        assert dispatcher.queue.get_job_ids() == [ids[0], ids[2]]
        assert not connection.exists(f"rq:job:{ids[1]}")
        assert dispatcher.pending() == 2
        dispatcher.forget_all()  # the coordinator stops driving the run
        assert dispatcher.queue.get_job_ids() == [] and dispatcher.pending() == 0
        assert not any(connection.exists(f"rq:job:{job}") for job in ids)
        assert _collect_until(dispatcher, 0.5) == []
        dispatcher.submit(ids[0], PAYLOAD)  # the same id again (a resumed run): queued anew
        assert dispatcher.queue.get_job_ids() == [ids[0]]
    finally:
        dispatcher.forget_all()
        dispatcher.close()
        connection.close()


def test_jobs_not_yet_sent_are_withdrawn_too() -> None:
    dispatcher = RQDispatcher("redis://127.0.0.1:9/0", queue="gaitlab-test-dead")  # no Redis
    try:
        dispatcher.submit("gaitlab-test-dead-3", PAYLOAD)
        assert dispatcher.pending() == 1
        dispatcher.forget_all()
        assert dispatcher.pending() == 0 and dispatcher.collect(0.01) == []
    finally:
        dispatcher.close()


ECHO = "tests.dispatch.jobs.echo"


def _work_off(dispatcher: RQDispatcher) -> None:
    """What a worker does with everything queued, then it stops (a burst). Ours, not RQ's
    SimpleWorker, whose stop waits up to a minute for its pubsub thread (the race
    dispatch.worker.ResilientWorker.unsubscribe closes): this test took 60 s with it."""
    from dispatch.connection import JOB_SERIALIZER
    from dispatch.worker import ResilientWorker

    worker = ResilientWorker(
        [dispatcher.queue], connection=dispatcher.connection, serializer=JOB_SERIALIZER
    )
    worker.work(burst=True)


def test_jobs_sent_together_are_reported_once_each_and_adopted_when_sent_again(
    redis_url: str, queue_name: str
) -> None:
    dispatcher = RQDispatcher(redis_url, queue=queue_name, job_function=ECHO, stale_seconds=600)
    jobs = [(f"gaitlab-test-many-{uuid.uuid4().hex[:8]}", {"n": n, "items": []}) for n in range(6)]
    dispatcher.submit_many(jobs)
    assert dispatcher.pending() == 6 and dispatcher.queue.count == 6
    assert dispatcher.collect(0.01) == []  # a full scan: all queued
    dispatcher.watch.next_scan = time.monotonic() + 3600  # from here on, no scan
    _work_off(dispatcher)
    outcomes = dispatcher.collect(0.01)
    assert sorted(o.job_id for o in outcomes) == sorted(j for j, _ in jobs)
    assert all(o.kind == "finished" and o.result is not None for o in outcomes)
    assert {o.result["echo"]["n"] for o in outcomes if o.result} == set(range(6))
    assert dispatcher.collect(0.01) == [] and dispatcher.pending() == 0
    # The same ids again (a coordinator that took the run over): adopted, not run again.
    dispatcher.submit_many(jobs)
    assert dispatcher.queue.count == 0
    dispatcher.watch.next_scan = 0.0
    again = dispatcher.collect(0.01)
    assert sorted(o.job_id for o in again) == sorted(j for j, _ in jobs)
    dispatcher.close()


def _registries_emptied(dispatcher: RQDispatcher) -> None:
    """RQ's finished and failed registries of the queue forgotten: a poll that finds a job's
    end now found it on the dispatcher's list of ends."""
    for registry in (dispatcher.queue.finished_job_registry, dispatcher.queue.failed_job_registry):
        dispatcher.connection.delete(registry.key)


def test_between_scans_a_poll_reads_the_ends_its_workers_pushed(
    redis_url: str, queue_name: str
) -> None:
    dispatcher = RQDispatcher(redis_url, queue=queue_name, job_function=ECHO, stale_seconds=600)
    jobs = [
        (f"gaitlab-test-pushed-{uuid.uuid4().hex[:8]}", {"n": n, "items": []}) for n in range(3)
    ]
    try:
        dispatcher.submit_many(jobs)
        assert dispatcher.collect(0.01) == []  # a full scan: all queued
        dispatcher.watch.next_scan = time.monotonic() + 3600  # from here on, no scan
        _work_off(dispatcher)
        _registries_emptied(dispatcher)
        outcomes = dispatcher.collect(0.01)
        assert sorted(o.job_id for o in outcomes) == sorted(j for j, _ in jobs)
        assert {o.result["echo"]["n"] for o in outcomes if o.result} == {0, 1, 2}
        assert dispatcher.connection.llen(dispatcher.watch.ended_key or "") == 0  # drained
    finally:
        dispatcher.close()


def test_jobs_adopted_from_another_dispatcher_are_found_in_the_registries(
    redis_url: str, queue_name: str
) -> None:
    """Their meta names the first dispatcher's list: the second finds their ends in RQ's
    registries between scans, and none on its own list; one of its own sent beside them
    it reads from its list."""
    first = RQDispatcher(redis_url, queue=queue_name, job_function=ECHO, stale_seconds=600)
    second = RQDispatcher(redis_url, queue=queue_name, job_function=ECHO, stale_seconds=600)
    adopted = [
        (f"gaitlab-test-adopted-{uuid.uuid4().hex[:8]}", {"n": n, "items": []}) for n in range(2)
    ]
    own = (f"gaitlab-test-own-{uuid.uuid4().hex[:8]}", {"n": 9, "items": []})
    try:
        first.submit_many(adopted)
        second.submit_many([*adopted, own])  # the first two adopted, the third sent
        assert second.watch.silent == {j for j, _ in adopted}
        assert second.collect(0.01) == []  # a full scan: all queued
        second.watch.next_scan = time.monotonic() + 3600  # from here on, no scan
        _work_off(second)
        ends = second.connection.lrange(second.watch.ended_key or "", 0, -1)
        assert [e.decode() for e in ends] == [own[0]]
        outcomes = second.collect(0.01)
        assert sorted(o.job_id for o in outcomes) == sorted([own[0], *(j for j, _ in adopted)])
        assert all(o.kind == "finished" for o in outcomes) and not second.watch.silent
    finally:
        first.close()
        second.close()


def test_a_scan_reads_every_job_when_the_pushed_ends_are_lost(
    redis_url: str, queue_name: str
) -> None:
    """The list of ends lost (a Redis restart) and the registries too: the next scan finds
    the ended jobs from their own status fields."""
    dispatcher = RQDispatcher(redis_url, queue=queue_name, job_function=ECHO, stale_seconds=600)
    job = (f"gaitlab-test-unpushed-{uuid.uuid4().hex[:8]}", {"n": 1, "items": []})
    try:
        dispatcher.submit_many([job])
        assert dispatcher.collect(0.01) == []
        dispatcher.watch.next_scan = time.monotonic() + 3600
        _work_off(dispatcher)
        _registries_emptied(dispatcher)
        dispatcher.connection.delete(dispatcher.watch.ended_key or "")
        assert dispatcher.collect(0.01) == []  # between scans: nothing to find it by
        dispatcher.watch.next_scan = 0.0
        [outcome] = dispatcher.collect(0.01)
        assert outcome.job_id == job[0] and outcome.kind == "finished"
    finally:
        dispatcher.close()


def test_polls_are_paced(redis_url: str, queue_name: str) -> None:
    dispatcher = RQDispatcher(redis_url, queue=queue_name, job_function=ECHO)
    dispatcher.submit(f"{queue_name}-paced", {"items": []})  # job ids are Redis-wide
    started = time.monotonic()
    for _ in range(3):
        dispatcher.collect(0.1)
    assert time.monotonic() - started >= 0.2  # three polls, 0.1 s apart at least
    assert dispatcher.workers() >= 1
    dispatcher.close()
