"""Real RQ workers: a run that stops frees the fleet, and a hung work horse is backed up.

Each job notes its start and end in a shared log (tests/scheduler/logged_jobs.py), and
the test's dispatcher notes there when it withdrew a run's jobs, so the assertions are on
the order of events, never on wall-clock thresholds.
"""

from __future__ import annotations

import os
import signal
import threading
from collections.abc import Iterable, Sequence
from contextlib import suppress
from pathlib import Path
from typing import Any

import pytest
from sqlalchemy import func, select

from db import queries
from db.engine import write_session
from db.models import Evaluation, Run
from db.store import SqlRunStore
from dispatch.backends import LocalDispatcher, RQDispatcher
from gaitlab.wiring.database import open_database
from scheduler.coordinator import Coordinator

from .fleet import env_for, tiny_config, wait_for, worker_fleet, worker_kind
from .logged_jobs import HOLD_ENV, LOG_ENV, LOGGED_JOB, note, read_log
from .runs import create_run, drive, make_settings, outcome

pytestmark = [pytest.mark.redis, pytest.mark.slow]  # real RQ worker processes, whole runs

WORKERS = 2


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """The undisturbed run, on the local backend."""
    tmp = tmp_path_factory.mktemp("reference")
    url = f"sqlite:///{tmp / 'reference.db'}"
    run_id = create_run(url, tiny_config())
    assert drive(url, run_id, LocalDispatcher(2), make_settings(tmp)) == "finished"
    return outcome(url, run_id)


def _same_run(result: dict[str, Any], reference: dict[str, Any]) -> None:
    assert result["status"] == "finished", result["reason"]
    # "counts": the run's evaluations and cache hits, and each generation's.
    for key in ("stats", "champion", "evaluations", "counts"):
        assert result[key] == reference[key], key
    assert result["not_done"] == 0


class Recording(RQDispatcher):
    """The RQ dispatcher, noting what the coordinator asks of it; at its first withdrawal
    of jobs it also notes `withdrawn` in the job log, and what the queue still holds."""

    def __init__(self, *args: Any, log: Path, **kwargs: Any) -> None:
        super().__init__(*args, job_function=LOGGED_JOB, **kwargs)
        self.log = log
        self.submitted: dict[str, list[str]] = {}  # job id -> its request ids, in order
        self.stragglers: list[tuple[str, float]] = []
        self.cancelled: list[str] = []
        self.before_withdrawal: list[str] | None = None
        self.left_queued: list[str] = []

    def submit_many(self, jobs: Sequence[tuple[str, dict[str, Any]]]) -> None:
        for job_id, payload in jobs:
            self.submitted[job_id] = [str(item["id"]) for item in payload["items"]]
        super().submit_many(jobs)

    def mark_straggler(self, job_id: str, *, limit_seconds: float) -> None:
        self.stragglers.append((job_id, limit_seconds))
        super().mark_straggler(job_id, limit_seconds=limit_seconds)

    def cancel(self, job_ids: Iterable[str]) -> None:
        ids = list(job_ids)
        self.cancelled.extend(ids)
        super().cancel(ids)

    def forget_all(self) -> None:
        first = self.before_withdrawal is None and bool(self._jobs)
        super().forget_all()
        if first:
            self.before_withdrawal = list(self.submitted)
            self.left_queued = self.queue.get_job_ids()
            note("withdrawn", self.log)


def _rq(redis_url: str, queue: str, log: Path, **dispatch: Any) -> Recording:
    d = tiny_config(**{f"dispatch.{k}": v for k, v in dispatch.items()}).dispatch
    return Recording(
        redis_url,
        queue=queue,
        job_timeout=d.job_timeout,
        max_attempts=d.max_attempts,
        stale_seconds=d.stale_seconds,
        log=log,
    )


def _statuses(url: str, run_id: int) -> dict[str, int]:
    with open_database(url).begin() as session:
        rows = session.execute(
            select(Evaluation.status, func.count())
            .where(Evaluation.run_id == run_id)
            .group_by(Evaluation.status)
        )
        return {str(status): int(count) for status, count in rows}


def _run_status(url: str, run_id: int) -> str:
    with open_database(url).begin() as session:
        return str(session.scalar(select(Run.status).where(Run.id == run_id)))


def _act(url: str, run_id: int, action: str) -> None:
    with write_session(open_database(url)) as session:
        queries.request_status_change(session=session, run_id=run_id, action=action)  # type: ignore[arg-type]


def _rq_registries(redis_url: str, queue: str) -> tuple[int, int, int]:
    """(jobs queued, started, failed) on the queue, as RQ's registries count them."""
    from redis import Redis
    from rq import Queue
    from rq.registry import FailedJobRegistry, StartedJobRegistry

    connection = Redis.from_url(redis_url)
    try:
        q = Queue(queue, connection=connection)
        return q.count, StartedJobRegistry(queue=q).count, FailedJobRegistry(queue=q).count
    finally:
        connection.close()


def _unfinished_holds(log: Path) -> list[tuple[str, int]]:
    """(job id, horse pid) of the jobs waiting at the hold (noted `held`, not ended)."""
    events = read_log(log)
    ended = {e[1] for e in events if e[0] == "end"}
    return [(e[1], int(e[2])) for e in events if e[0] == "held" and e[1] not in ended]


def test_a_cancelled_run_frees_the_fleet_for_the_next_one(
    tmp_path: Path, redis_url: str, queue_name: str, gaitlab_env: dict[str, str]
) -> None:
    url = f"sqlite:///{tmp_path / 'runs.db'}"
    # A: one ask of 40 pairs, in 20 jobs of about a second; B: the tiny run, queued behind.
    cancelled = create_run(url, tiny_config(21, **{"programs.population": 40, "sim.duration": 4.0}))
    following = create_run(url, tiny_config(22))
    log = tmp_path / "jobs.log"
    env = env_for(gaitlab_env, REDIS_URL=redis_url, GAITLAB_QUEUE=queue_name)
    env[LOG_ENV] = str(log)
    dispatcher = _rq(redis_url, queue_name, log)
    coordinator = Coordinator(
        store=SqlRunStore(open_database(url)),
        settings=make_settings(tmp_path),
        dispatcher=dispatcher,
        owner="test-coordinator",
    )
    stop = threading.Event()
    errors: list[BaseException] = []

    def serve() -> None:
        try:
            coordinator.serve(stop=stop.is_set)
        except BaseException as error:  # noqa: BLE001 - re-raised in the test
            errors.append(error)

    with worker_fleet(env, tmp_path, WORKERS):
        thread = threading.Thread(target=serve)
        thread.start()
        try:
            wait_for(lambda: _statuses(url, cancelled).get("done"), 180, "A's first result")
            _act(url, cancelled, "cancel")
            wait_for(lambda: _run_status(url, following) == "finished", 300, "B to finish")
        finally:
            stop.set()
            thread.join(timeout=120)
            dispatcher.close()
    assert not errors and not thread.is_alive()

    events = read_log(log)
    assert dispatcher.before_withdrawal is not None, "A's jobs were never withdrawn"
    a_jobs = set(dispatcher.before_withdrawal)
    b_jobs = set(dispatcher.submitted) - a_jobs
    assert a_jobs and b_jobs
    mark = events.index(["withdrawn"])
    after = events[mark + 1 :]
    # A's remaining jobs never start: none is left on the queue, and only a job a worker
    # had already taken off it (one per worker at most) starts after the withdrawal.
    assert not a_jobs & set(dispatcher.left_queued)
    assert len([e for e in after if e[0] == "start" and e[1] in a_jobs]) <= WORKERS
    started = {e[1] for e in events if e[0] == "start"}
    never = a_jobs - started
    assert len(never) >= len(a_jobs) // 2, (len(never), len(a_jobs))
    # B's first result comes within one job's time: before it, at most the A jobs already
    # running when A was withdrawn end (stopped, they mostly do not), none started later.
    first_b_end = next(i for i, e in enumerate(after) if e[0] == "end" and e[1] in b_jobs)
    a_ends = [e[1] for e in after[:first_b_end] if e[0] == "end" and e[1] in a_jobs]
    assert len(a_ends) <= WORKERS
    a_started_late = {e[1] for e in after[:first_b_end] if e[0] == "start" and e[1] in a_jobs}
    assert not a_started_late & set(a_ends), "a job of A ran whole after A was withdrawn"
    # No unfinished row (what was out has none), and what A counted came from jobs ended
    # before it stopped.
    assert set(_statuses(url, cancelled)) == {"done"}
    assert _run_status(url, cancelled) == "cancelled"
    ended_before = {e[1] for e in events[:mark] if e[0] == "end"}
    done_ids = set()
    with open_database(url).begin() as session:
        done_ids = set(
            session.scalars(
                select(Evaluation.request_id).where(
                    Evaluation.run_id == cancelled, Evaluation.status == "done"
                )
            )
        )
    counted_from = {i for j in ended_before & a_jobs for i in dispatcher.submitted[j]}
    assert done_ids <= counted_from
    assert set(_statuses(url, following)) == {"done"}
    # RQ holds nothing of A: nothing queued or started, and the stopped jobs were deleted
    # rather than left among the failed ones.
    assert _rq_registries(redis_url, queue_name) == (0, 0, 0)


def test_a_paused_run_leaves_nothing_on_the_fleet_and_resumes_to_the_same_run(
    reference: dict[str, Any],
    tmp_path: Path,
    redis_url: str,
    queue_name: str,
    gaitlab_env: dict[str, str],
) -> None:
    url = f"sqlite:///{tmp_path / 'runs.db'}"
    run_id = create_run(url, tiny_config())
    log, hold = tmp_path / "jobs.log", tmp_path / "hold"
    env = env_for(gaitlab_env, REDIS_URL=redis_url, GAITLAB_QUEUE=queue_name)
    env.update({LOG_ENV: str(log), HOLD_ENV: str(hold)})
    with worker_fleet(env, tmp_path, WORKERS):
        first = _rq(redis_url, queue_name, log)
        status: list[str] = []
        thread = threading.Thread(
            target=lambda: status.append(drive(url, run_id, first, make_settings(tmp_path)))
        )
        thread.start()
        try:
            wait_for(lambda: outcome(url, run_id)["generation"] >= 1, 180, "generation 1")
            hold.touch()  # the next jobs wait: the pause strikes with both workers busy
            held = wait_for(
                lambda: len(_unfinished_holds(log)) >= WORKERS and _unfinished_holds(log),
                120,
                "both workers at the hold",
            )
            _act(url, run_id, "pause")
            thread.join(timeout=120)
        finally:
            hold.unlink(missing_ok=True)
            thread.join(timeout=120)
        assert status == ["stopped"]
        assert _run_status(url, run_id) == "paused"
        # Nothing of the run is left in Redis, nor any unfinished row: what the held jobs
        # held has no row at all.
        assert set(_statuses(url, run_id)) == {"done"}
        # The held jobs were stopped, not finished, once the hold was lifted; nothing left.
        wait_for(lambda: _rq_registries(redis_url, queue_name)[:2] == (0, 0), 60, "idle RQ")
        ended = {e[1] for e in read_log(log) if e[0] == "end"}
        assert not {job for job, _ in held} & ended

        _act(url, run_id, "resume")
        second = _rq(redis_url, queue_name, log)
        assert drive(url, run_id, second, make_settings(tmp_path)) == "finished"
    _same_run(outcome(url, run_id), reference)


def test_a_hung_work_horse_is_backed_up_and_the_run_is_the_undisturbed_one(
    reference: dict[str, Any],
    tmp_path: Path,
    redis_url: str,
    queue_name: str,
    gaitlab_env: dict[str, str],
) -> None:
    import psutil

    url = f"sqlite:///{tmp_path / 'runs.db'}"
    config = tiny_config(**{"dispatch.backup_floor": 2.0})  # RQ's job timeout stays 600 s
    run_id = create_run(url, config)
    log, hold = tmp_path / "jobs.log", tmp_path / "hold"
    env = env_for(gaitlab_env, REDIS_URL=redis_url, GAITLAB_QUEUE=queue_name)
    env.update({LOG_ENV: str(log), HOLD_ENV: str(hold)})
    stopped: list[tuple[str, int]] = []
    with worker_fleet(env, tmp_path, WORKERS) as fleet:
        dispatcher = _rq(redis_url, queue_name, log, backup_floor=2.0)
        status: list[str] = []
        thread = threading.Thread(
            target=lambda: status.append(drive(url, run_id, dispatcher, make_settings(tmp_path)))
        )
        thread.start()
        try:
            # After generation 0 (the run knows its pace), a job is caught at the hold and
            # its work horse alone is stopped, as by a physics step that never returns: the
            # worker's parent keeps its heartbeat, so RQ sees nothing wrong.
            wait_for(lambda: outcome(url, run_id)["generation"] >= 1, 180, "generation 1")
            hold.touch()
            job, pid = wait_for(lambda: _unfinished_holds(log)[:1], 120, "a job at the hold")[0]
            os.kill(pid, signal.SIGSTOP)
            stopped.append((job, pid))
            hold.unlink()
            thread.join(timeout=300)
            assert status == ["finished"], "the run waited for the hung work horse"
            # The run ended while the hung copy had not: nobody waited for it. (Let go, a
            # copy run in the worker itself may still finish its function's body in the
            # moment before the process is replaced; its result is never delivered.)
            at_the_end = read_log(log)
            if worker_kind() == "simple":
                # The job ran in the worker itself, stopped whole: let go, it finds the
                # stop-job command of the withdrawn copy and replaces its own process.
                os.kill(pid, signal.SIGCONT)
                stopped.clear()
                wait_for(
                    lambda: any(
                        f"job {job}: Job stopped on request; worker process replaced"
                        in log.read_text(errors="replace")
                        for log in tmp_path.glob("worker-*.log")
                    ),
                    60,
                    "the worker to stop the withdrawn copy",
                )
            else:
                # The hung copy was withdrawn: its worker killed the stopped horse and lives on.
                wait_for(lambda: not _alive(psutil, pid), 60, "the stopped horse to be killed")
            assert all(proc.poll() is None for proc in fleet.procs)
        finally:
            hold.unlink(missing_ok=True)
            for _, horse in stopped:
                if _alive(psutil, horse):
                    with suppress(ProcessLookupError):
                        os.kill(horse, signal.SIGCONT)
                        os.kill(horse, signal.SIGKILL)
            thread.join(timeout=120)
    assert job in [j for j, _ in dispatcher.stragglers]
    assert f"{job}-b1" in dispatcher.submitted and job in dispatcher.cancelled
    assert ["end", job] not in at_the_end
    if worker_kind() != "simple":
        assert ["end", job] not in read_log(log)  # killed where it hung
    _same_run(outcome(url, run_id), reference)
    with open_database(url).begin() as session:
        attempts = session.scalars(
            select(Evaluation.attempts).where(
                Evaluation.run_id == run_id,
                Evaluation.request_id.in_(dispatcher.submitted[job]),
            )
        ).all()
    assert attempts and all(a >= 2 for a in attempts)  # the backup's result counted


def _alive(psutil: Any, pid: int) -> bool:
    try:
        return bool(psutil.Process(pid).status() != psutil.STATUS_ZOMBIE)
    except psutil.NoSuchProcess:
        return False
