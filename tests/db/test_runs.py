"""Runs: creation and listing, the transition table, deletion, and coordinator leases."""

from __future__ import annotations

import threading
from datetime import timedelta

import pytest

from db import queries
from db.exceptions import IllegalTransition, LeaseLost
from db.models import (
    Artifact,
    ArtifactStatus,
    CacheEntry,
    Champion,
    EngineState,
    Evaluation,
    Generation,
    Individual,
    Run,
    RunStatus,
    utcnow,
)
from tests.db.helpers import Db, commit, count, get_run, new_run, running_run


def _claim(db: Db, owner: str, *, lease: float = 60.0, now=None) -> Run | None:  # type: ignore[no-untyped-def]
    with db.write() as session:
        return queries.claim_run(session=session, owner=owner, lease_seconds=lease, now=now)


def _renew(db: Db, run_id: int, owner: str, *, lease: float = 60.0, now=None) -> bool:  # type: ignore[no-untyped-def]
    with db.write() as session:
        return queries.renew_lease(
            session=session, run_id=run_id, owner=owner, lease_seconds=lease, now=now
        )


def _release(db: Db, run_id: int, owner: str, status: RunStatus, reason: str | None = None) -> bool:
    with db.write() as session:
        return queries.release_run(
            session=session, run_id=run_id, owner=owner, status=status, reason=reason
        )


def _change(db: Db, run_id: int, action: str) -> Run | None:
    with db.write() as session:
        return queries.request_status_change(session=session, run_id=run_id, action=action)  # type: ignore[arg-type]


def test_create_and_get(db: Db) -> None:
    before = utcnow()
    run_id = new_run(db, name="crab", preset="crab-walk", generations_total=200)
    run = get_run(db, run_id)
    assert (run.name, run.preset, run.status, run.generation, run.generations_total) == (
        "crab",
        "crab-walk",
        RunStatus.QUEUED,
        0,
        200,
    )
    assert run.config == {"preset": "demo", "population": {"f": 8, "s": 4}, "seed": 12345678901}
    assert run.seed == 12345678901  # beyond 32 bits, read from the config
    assert (run.evaluations_done, run.cache_hits, run.eval_seconds, run.best_fitness) == (
        0,
        0,
        0.0,
        None,
    )
    assert run.created_at >= before and run.started_at is None and run.lease_owner is None


def test_missing_things_are_none(db: Db) -> None:
    with db.write() as session:
        assert queries.get_run(session=session, run_id=999) is None
        assert queries.request_status_change(session=session, run_id=999, action="pause") is None
        assert queries.delete_run(session=session, run_id=999) is False
        assert queries.claim_run(session=session, owner="c", lease_seconds=5) is None
        assert queries.renew_lease(session=session, run_id=999, owner="c", lease_seconds=5) is False
        assert queries.get_champion(session=session, run_id=999) is None
        assert queries.latest_engine_state(session=session, run_id=999) is None
        assert queries.get_artifact(session=session, run_id=999, kind="video") is None
        assert (
            queries.put_artifact(
                session=session, run_id=999, kind="video", status=ArtifactStatus.RENDERING
            )
            is None
        )


def test_list_and_count(db: Db) -> None:
    ids = [new_run(db, name=f"r{i}") for i in range(5)]
    _claim(db, "c")  # the oldest, ids[0], is now running
    with db.read() as session:
        listed = queries.list_runs(session=session)
        assert [r.id for r in listed] == ids[::-1]  # newest first
        page = queries.list_runs(session=session, offset=1, limit=2)
        assert [r.id for r in page] == [ids[3], ids[2]]
        queued = queries.list_runs(session=session, status=RunStatus.QUEUED)
        assert [r.id for r in queued] == ids[:0:-1]
        assert queries.count_runs(session=session) == 5
        assert queries.count_runs(session=session, status=RunStatus.RUNNING) == 1
        by_status = queries.runs_by_status(session=session)
    assert by_status == {s: 0 for s in RunStatus} | {RunStatus.QUEUED: 4, RunStatus.RUNNING: 1}


def _run_in(db: Db, status: RunStatus) -> int:
    if status == RunStatus.QUEUED:
        return new_run(db)
    run_id = running_run(db, owner="c")
    if status == RunStatus.PAUSED:
        _change(db, run_id, "pause")
    elif status == RunStatus.CANCELLED:
        _change(db, run_id, "cancel")
    elif status in (RunStatus.FINISHED, RunStatus.FAILED):
        assert _release(db, run_id, "c", status)
    assert get_run(db, run_id).status == status
    return run_id


LEGAL = {
    ("pause", RunStatus.QUEUED): RunStatus.PAUSED,
    ("pause", RunStatus.RUNNING): RunStatus.PAUSED,
    ("resume", RunStatus.PAUSED): RunStatus.QUEUED,
    ("cancel", RunStatus.QUEUED): RunStatus.CANCELLED,
    ("cancel", RunStatus.RUNNING): RunStatus.CANCELLED,
    ("cancel", RunStatus.PAUSED): RunStatus.CANCELLED,
}


@pytest.mark.parametrize("status", list(RunStatus))
@pytest.mark.parametrize("action", ["pause", "resume", "cancel"])
def test_transition_table(db: Db, action: str, status: RunStatus) -> None:
    run_id = _run_in(db, status)
    target = LEGAL.get((action, status))
    if target is None:
        with pytest.raises(IllegalTransition) as caught:
            _change(db, run_id, action)
        assert (caught.value.status, caught.value.action) == (status, action)
        assert get_run(db, run_id).status == status
        return
    changed = _change(db, run_id, action)
    assert changed is not None and changed.status == target
    run = get_run(db, run_id)
    assert run.status == target and run.lease_owner is None and run.lease_expires_at is None
    assert (run.finished_at is not None) == (target == RunStatus.CANCELLED)


def test_unknown_action_is_refused(db: Db) -> None:
    run_id = new_run(db)
    with pytest.raises(ValueError, match="unknown action"):
        _change(db, run_id, "explode")


def test_pausing_a_running_run_takes_the_lease_away(db: Db) -> None:
    run_id = running_run(db, owner="c")
    _change(db, run_id, "pause")
    assert not _renew(db, run_id, "c")
    with pytest.raises(LeaseLost):
        commit(db, run_id, 0, owner="c")
    assert not _release(db, run_id, "c", RunStatus.FINISHED)
    assert get_run(db, run_id).status == RunStatus.PAUSED
    _change(db, run_id, "resume")
    claimed = _claim(db, "d")
    assert claimed is not None and claimed.id == run_id and claimed.lease_owner == "d"


def test_delete_refuses_a_running_run(db: Db) -> None:
    run_id = running_run(db)
    with pytest.raises(IllegalTransition), db.write() as session:
        queries.delete_run(session=session, run_id=run_id)
    assert get_run(db, run_id).status == RunStatus.RUNNING


def test_delete_cascades_to_everything_the_run_owns(db: Db) -> None:
    keep = running_run(db, owner="c")
    gone = new_run(db)
    with db.write() as session:
        assert queries.claim_run(session=session, owner="c2", lease_seconds=60).id == gone  # type: ignore[union-attr]
    for run_id, owner in ((keep, "c"), (gone, "c2")):
        commit(db, run_id, 0, owner=owner)
        with db.write() as session:
            queries.record_evaluations(
                session=session,
                rows=[
                    {
                        "id": f"{run_id}:g0000.f.0000",
                        "run_id": run_id,
                        "generation": 0,
                        "request_id": "g0000.f.0000",
                        "cache_key": f"{run_id:064x}",
                        "payload": {},
                        "fitness": 1.0,
                    }
                ],
            )
            queries.cache_put_many(
                session=session, rows=[{"key": f"{run_id:064x}", "fitness": 1.0}]
            )
            queries.put_artifact(
                session=session,
                run_id=run_id,
                kind="video",
                status=ArtifactStatus.READY,
                data=b"\x00mp4",
                media_type="video/mp4",
            )
    assert _release(db, gone, "c2", RunStatus.FINISHED)
    with db.write() as session:
        assert queries.delete_run(session=session, run_id=gone) is True
    for model in (Generation, Individual, Evaluation, Champion, EngineState, Artifact):
        assert count(db, model, run_id=gone) == 0, model.__name__
        assert count(db, model, run_id=keep) > 0, model.__name__
    assert count(db, Run) == 1
    assert count(db, CacheEntry) == 2  # the cache belongs to no run


def test_claim_takes_the_oldest_queued_run(db: Db) -> None:
    first, second = new_run(db), new_run(db)
    paused = new_run(db)
    _change(db, paused, "pause")
    now = utcnow()
    claimed = _claim(db, "c", lease=30, now=now)
    assert claimed is not None and claimed.id == first
    assert claimed.status == RunStatus.RUNNING and claimed.lease_owner == "c"
    assert claimed.lease_expires_at == now + timedelta(seconds=30)
    assert claimed.started_at == now
    assert _claim(db, "d").id == second  # type: ignore[union-attr]
    assert _claim(db, "e") is None  # paused runs are not claimable


def test_a_live_lease_is_renewed_and_not_taken(db: Db) -> None:
    now = utcnow()
    run_id = running_run(db, owner="c", lease_seconds=10)
    assert _claim(db, "d", now=now + timedelta(seconds=5)) is None
    assert _renew(db, run_id, "c", lease=10, now=now + timedelta(seconds=8))
    assert get_run(db, run_id).lease_expires_at == now + timedelta(seconds=18)
    assert _claim(db, "d", now=now + timedelta(seconds=15)) is None
    assert not _renew(db, run_id, "d")  # not the owner


def test_an_expired_lease_is_taken_over(db: Db) -> None:
    start = utcnow()
    run_id = running_run(db, owner="c", lease_seconds=10)
    started_at = get_run(db, run_id).started_at
    commit(db, run_id, 0, owner="c")
    later = start + timedelta(seconds=60)
    taken = _claim(db, "d", now=later)
    assert taken is not None and taken.id == run_id and taken.lease_owner == "d"
    assert taken.started_at == started_at  # the run started once
    assert taken.generation == 1  # and continues where it was
    # The old owner finds out at its next step and touches nothing.
    assert not _renew(db, run_id, "c", now=later)
    with pytest.raises(LeaseLost):
        commit(db, run_id, 1, owner="c")
    assert not _release(db, run_id, "c", RunStatus.FAILED)
    assert commit(db, run_id, 1, owner="d")
    run = get_run(db, run_id)
    assert (run.status, run.lease_owner, run.generation) == (RunStatus.RUNNING, "d", 2)


def test_an_expired_lease_nobody_took_can_still_be_renewed(db: Db) -> None:
    now = utcnow()
    run_id = running_run(db, owner="c", lease_seconds=1)
    assert _renew(db, run_id, "c", lease=30, now=now + timedelta(seconds=5))
    assert _claim(db, "d", now=now + timedelta(seconds=6)) is None


@pytest.mark.parametrize("status", [RunStatus.FINISHED, RunStatus.FAILED, RunStatus.CANCELLED])
def test_release_ends_a_run(db: Db, status: RunStatus) -> None:
    run_id = running_run(db, owner="c")
    assert _release(db, run_id, "c", status, reason="why not")
    run = get_run(db, run_id)
    assert (run.status, run.reason, run.lease_owner, run.lease_expires_at) == (
        status,
        "why not",
        None,
        None,
    )
    assert run.finished_at is not None
    assert not _release(db, run_id, "c", status)  # released once


def test_release_to_queued_hands_the_run_back(db: Db) -> None:
    run_id = running_run(db, owner="c")
    assert _release(db, run_id, "c", RunStatus.QUEUED)
    run = get_run(db, run_id)
    assert run.status == RunStatus.QUEUED and run.finished_at is None
    assert _claim(db, "d").id == run_id  # type: ignore[union-attr]
    with pytest.raises(ValueError, match="running"):
        _release(db, run_id, "d", RunStatus.RUNNING)


def _claim_until_none(db: Db, owner: str, barrier: threading.Barrier, out: list[int]) -> None:
    barrier.wait()
    while (run := _claim(db, owner)) is not None:
        out.append(run.id)


def test_concurrent_claimers_never_share_a_run(db: Db) -> None:
    ids = {new_run(db, name=f"r{i}") for i in range(24)}
    threads_n = 6
    barrier = threading.Barrier(threads_n)
    claimed: list[list[int]] = [[] for _ in range(threads_n)]
    threads = [
        threading.Thread(target=_claim_until_none, args=(db, f"c{i}", barrier, claimed[i]))
        for i in range(threads_n)
    ]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=60)
    every = [run_id for owned in claimed for run_id in owned]
    assert sorted(every) == sorted(ids)  # each run claimed exactly once
    with db.read() as session:
        for owner, owned in zip((f"c{i}" for i in range(threads_n)), claimed, strict=True):
            for run_id in owned:
                run = queries.get_run(session=session, run_id=run_id)
                assert run is not None and run.lease_owner == owner


def test_a_deleted_run_is_gone_from_the_same_session(db: Db) -> None:
    run_id = running_run(db, owner="c")
    commit(db, run_id, 0, owner="c")
    _change(db, run_id, "cancel")
    with db.write() as session:
        assert queries.get_run(session=session, run_id=run_id) is not None
        assert queries.get_champion(session=session, run_id=run_id) is not None
        assert queries.delete_run(session=session, run_id=run_id)
        assert queries.get_run(session=session, run_id=run_id) is None
        assert queries.get_champion(session=session, run_id=run_id) is None


# -- ids, labels, filters, deleting many ------------------------------------------------
def test_a_deleted_runs_id_is_never_given_again(db: Db) -> None:
    first, newest = new_run(db), new_run(db)
    with db.write() as session:
        assert queries.delete_run(session=session, run_id=newest)
    again = new_run(db)
    assert again > newest > first
    with db.write() as session:
        assert queries.delete_runs(session=session, run_ids=[first, again]) == (
            [first, again],
            [],
        )
    assert new_run(db) > again


def _labelled(db: Db, name: str, *, task: str, robot: str, preset: str | None = None) -> int:
    with db.write() as session:
        config = {"seed": 1, "task_name": task, "robot": {"kind": robot}}
        run = queries.create_run(
            session=session, name=name, config=config, generations_total=2, preset=preset
        )
        return run.id


def test_runs_are_filtered_by_name_preset_task_robot_tag_and_date(db: Db) -> None:
    crab = _labelled(db, "Crab 100%_x", task="crab-walk", robot="crab", preset="demo")
    lizard = _labelled(db, "lizard", task="lizard-walk", robot="lizard", preset="lizard-walk")
    with db.write() as session:
        run = queries.set_run_labels(
            session=session, run_id=lizard, tags=["seeds", "b", "seeds"], note="a note"
        )
        assert run is not None and (run.tags, run.note) == (["seeds", "b"], "a note")
        assert queries.set_run_labels(session=session, run_id=999, tags=[]) is None

    def ids(**criteria: object) -> list[int]:
        where = queries.RunFilter(**criteria)  # type: ignore[arg-type]
        with db.read() as session:
            found = [r.id for r in queries.list_runs(session=session, where=where)]
            assert queries.count_runs(session=session, where=where) == len(found)
            return found

    assert ids() == [lizard, crab]
    assert ids(name="crab") == [crab] and ids(name="0%_") == [crab] and ids(name="0_") == []
    assert ids(preset="demo") == [crab]
    assert ids(task="lizard-walk") == [lizard] and ids(robot="crab") == [crab]
    assert ids(tag="seeds") == [lizard] and ids(tag="see") == []
    now = utcnow()
    assert ids(created_after=now - timedelta(hours=1), created_before=now) == [lizard, crab]
    assert ids(created_after=now) == []
    assert ids(status=RunStatus.QUEUED, robot="lizard") == [lizard]
    with db.write() as session:
        queries.set_run_labels(session=session, run_id=lizard, clear_note=True)
    assert get_run(db, lizard).note is None


def test_deleting_many_refuses_the_running_and_skips_the_missing(db: Db) -> None:
    running = running_run(db)
    queued = new_run(db)
    with db.write() as session:
        assert queries.delete_runs(session=session, run_ids=[queued, running, 999]) == (
            [queued],
            [running],
        )
    assert count(db, Run) == 1
