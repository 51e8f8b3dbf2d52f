"""The local pool's two faces on one pool: the API's run/start/poll and the coordinator's
batches, a child killed mid-job, and errors that do not survive pickling."""

from __future__ import annotations

import os
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from dispatch.backends import LocalDispatcher, Outcome
from dispatch.exceptions import JobFailed, JobTimeout
from dispatch.interfaces import JobState

ECHO = "tests.dispatch.jobs.echo"
FAIL = "tests.dispatch.jobs.fail"
SLEEP = "tests.dispatch.jobs.sleep"
DIE_ONCE = "tests.dispatch.dying_jobs.evaluate_batch"


@pytest.fixture
def pool() -> Iterator[LocalDispatcher]:
    dispatcher = LocalDispatcher(1, warm_up=None, job_function=ECHO)
    yield dispatcher
    dispatcher.close()


def _settled(pool: LocalDispatcher, job_id: str, seconds: float = 60) -> JobState:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        state = pool.poll(job_id)
        if state.kind != "running":
            return state
        time.sleep(0.05)
    raise AssertionError(f"job {job_id} still running after {seconds:.0f}s")


def _outcomes(pool: LocalDispatcher, seconds: float = 120) -> list[Outcome]:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        outcomes = pool.collect(0.05)
        if outcomes:
            return outcomes
    return []


def test_run_calls_the_function_by_name_in_a_child(pool: LocalDispatcher) -> None:
    assert pool.backend == "local"
    result = pool.run(ECHO, {"a": 1}, 60)
    assert result["echo"] == {"a": 1} and result["worker"] != str(os.getpid())


def test_a_failure_that_does_not_unpickle_is_job_failed_and_the_pool_lives_on(
    pool: LocalDispatcher,
) -> None:
    with pytest.raises(JobFailed) as failed:
        pool.run(FAIL, {"what": "the pair"}, 60)
    assert str(failed.value) == "the job failed: tests.dispatch.jobs.Unpicklable: refused the pair"
    assert pool.run(ECHO, {}, 60)["echo"] == {}


def test_a_job_past_its_timeout_is_job_timeout(pool: LocalDispatcher) -> None:
    with pytest.raises(JobTimeout, match=r"did not finish within 0\.2 s"):
        pool.run(SLEEP, {"seconds": 3}, 0.2)


def test_a_started_job_is_polled_until_read_and_a_second_start_adopts_it(
    pool: LocalDispatcher,
) -> None:
    assert pool.poll("nobody") == JobState("missing")
    pool.start("job-1", ECHO, {"n": 1}, 60)
    pool.start("job-1", ECHO, {"n": 2}, 60)  # the same id: the first job is kept
    state = _settled(pool, "job-1")
    assert state.kind == "finished" and state.result is not None
    assert state.result["echo"] == {"n": 1}
    assert pool.poll("job-1") == JobState("missing")  # read once, then forgotten
    pool.start("job-2", FAIL, {}, 60)
    failed = _settled(pool, "job-2")
    assert failed.kind == "failed" and "Unpicklable: refused it" in (failed.error or "")


def test_a_child_killed_mid_job_fails_that_job_and_the_pool_recovers(
    pool: LocalDispatcher, tmp_path: Path
) -> None:
    with pytest.raises(JobFailed, match="terminated abruptly"):
        pool.run(DIE_ONCE, {"marker": str(tmp_path / "run")}, 120)
    assert pool.run(ECHO, {"after": "run"}, 120)["echo"] == {"after": "run"}
    pool.start("doomed", DIE_ONCE, {"marker": str(tmp_path / "start")}, 120)
    state = _settled(pool, "doomed", 120)
    assert state.kind == "failed" and "BrokenProcessPool" in (state.error or "")
    pool.start("after", ECHO, {}, 120)
    assert _settled(pool, "after", 120).kind == "finished"


def test_one_pool_serves_batches_and_single_jobs_and_recovers_for_both(
    tmp_path: Path,
) -> None:
    pool = LocalDispatcher(2, warm_up=None, job_function=DIE_ONCE, max_attempts=3)
    try:
        # A single job kills its child: the next batch runs on a fresh pool.
        with pytest.raises(JobFailed):
            pool.run(DIE_ONCE, {"marker": str(tmp_path / "single")}, 120)
        marker = tmp_path / "batch"
        pool.submit("batch-1", {"marker": str(marker)})
        # A batch kills its child: it is sent again, and single jobs still run.
        [outcome] = _outcomes(pool)
        assert outcome.kind == "finished" and outcome.job_id == "batch-1"
        assert outcome.result is not None and outcome.result["worker"] != marker.read_text()
        assert pool.run(ECHO, {}, 120)["echo"] == {}
        assert pool.pending() == 0
    finally:
        pool.close()


def test_a_batch_whose_error_does_not_unpickle_fails_with_its_traceback() -> None:
    pool = LocalDispatcher(1, warm_up=None, job_function=FAIL, max_attempts=2)
    try:
        pool.submit("batch-1", {"what": "batch-1"})
        [outcome] = _outcomes(pool)
        assert outcome.kind == "failed"
        error = outcome.error or ""
        assert error.splitlines()[-1] == "tests.dispatch.jobs.Unpicklable: refused batch-1"
        assert "Traceback" in error and "BrokenProcessPool" not in error
    finally:
        pool.close()


def test_withdrawn_batches_not_started_never_run_and_none_is_reported() -> None:
    pool = LocalDispatcher(1, warm_up=None, job_function=SLEEP)
    try:
        pool.submit("first", {"seconds": 1.0})
        for i in range(4):
            pool.submit(f"queued-{i}", {"seconds": 0})
        deadline = time.monotonic() + 60
        while "first" not in pool.running() and time.monotonic() < deadline:
            time.sleep(0.02)
        assert pool.running()["first"] >= 0
        pool.cancel(["queued-3", "nobody"])
        assert pool.pending() == 4
        pool.forget_all()  # what a stopping coordinator does: nothing is reported any more
        assert pool.pending() == 0 and pool.running() == {}
        assert _outcomes(pool, 1.5) == []
        # The pool lives on for the next run.
        pool.submit("next", {"seconds": 0})
        [outcome] = _outcomes(pool)
        assert outcome.job_id == "next" and outcome.kind == "finished"
    finally:
        pool.close()


# A parent that starts a pool of two, gives one child a long job and the other a short one
# (so both are up), prints its children's pids and waits to be killed.
_DOOMED_PARENT = """
import sys, time, psutil
from dispatch.backends import LocalDispatcher
pool = LocalDispatcher(2, warm_up=None)
pool.start("long", "tests.dispatch.jobs.sleep", {"seconds": 600}, 900)
assert pool.run("tests.dispatch.jobs.echo", {}, 120)["echo"] == {}
while len(psutil.Process().children()) < 3:  # the two children and the resource tracker
    time.sleep(0.05)
print(" ".join(str(c.pid) for c in psutil.Process().children()), flush=True)
time.sleep(900)
"""


def test_the_children_of_a_pool_whose_parent_is_killed_leave(tmp_path: Path) -> None:
    import subprocess
    import sys
    from contextlib import suppress

    import psutil

    from tests.scheduler.fleet import ROOT, wait_for

    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    parent = subprocess.Popen(
        [sys.executable, "-c", _DOOMED_PARENT], env=env, cwd=ROOT, stdout=subprocess.PIPE
    )
    try:
        assert parent.stdout is not None
        pids = [int(p) for p in parent.stdout.readline().split()]
        assert len(pids) == 3
    finally:
        parent.kill()  # as the OOM killer or a SIGKILL would: no shutdown runs
        parent.wait(timeout=30)

    def gone(pid: int) -> bool:
        try:
            return psutil.Process(pid).status() == psutil.STATUS_ZOMBIE
        except psutil.NoSuchProcess:
            return True

    try:  # the busy child too: nobody would read its result
        wait_for(lambda: all(gone(p) for p in pids), 60, "the orphaned pool processes to leave")
    finally:
        for pid in pids:  # what a failure left behind
            with suppress(psutil.NoSuchProcess):
                psutil.Process(pid).kill()


def test_closing_the_pool_stops_a_child_mid_job_at_once() -> None:
    import psutil

    from tests.scheduler.fleet import wait_for

    here = psutil.Process()
    before = {c.pid for c in here.children()}  # other tests' (a browser driver, servers)

    def pool_child() -> list[psutil.Process]:
        new = [c for c in here.children() if c.pid not in before]
        return [c for c in new if "spawn_main" in " ".join(c.cmdline())]

    pool = LocalDispatcher(1, warm_up=None)
    pool.start("long", SLEEP, {"seconds": 600}, 900)
    busy = wait_for(pool_child, 60, "the pool's child")
    wait_for(lambda: pool.poll("long").kind == "running", 60, "the job to run")
    pool.close()
    gone, alive = psutil.wait_procs(busy, timeout=30)
    assert not alive, "a child still runs its job after close()"


@pytest.mark.parametrize("busy", [False, True], ids=["idle", "mid-job"])
def test_closing_the_pool_ends_its_manager_thread_before_it_returns(busy: bool) -> None:
    # CPython's exit hook wakes each pool's manager thread through a pipe, unlocked, while
    # that thread closes the pipe as it ends: a process that exits between the two prints
    # "Exception ignored ... Bad file descriptor". close() leaves no such thread running.
    import threading
    from concurrent.futures.process import _ExecutorManagerThread

    from tests.scheduler.fleet import wait_for

    def managers() -> set[threading.Thread]:
        return {t for t in threading.enumerate() if isinstance(t, _ExecutorManagerThread)}

    others = managers()  # other tests' pools
    pool = LocalDispatcher(2, warm_up=None, job_function=ECHO)
    pool.submit_many([("a", {"x": 1}), ("b", {"x": 2})])
    done: list[Outcome] = []
    wait_for(lambda: done.extend(pool.collect(0.05)) or len(done) == 2, 60, "both batches")
    if busy:
        pool.start("long", SLEEP, {"seconds": 600}, 900)
        wait_for(lambda: pool.poll("long").kind == "running", 60, "the job to run")
    own = managers() - others
    assert own
    pool.close()
    assert not [t for t in own if t.is_alive()]
