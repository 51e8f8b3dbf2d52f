"""Evaluations and the result cache: insert-if-missing, ingest-once, re-dispatch, sharing."""

from __future__ import annotations

import threading
from datetime import timedelta
from typing import Any

from db import queries
from db.models import ArtifactStatus, CacheEntry, Evaluation, EvaluationStatus, utcnow
from tests.db.helpers import Db, count, new_run


def _rows(run_id: int, n: int, *, generation: int = 0, start: int = 0) -> list[dict[str, Any]]:
    return [
        {
            "id": f"{run_id}:g{generation:04d}.f.{i:04d}",
            "run_id": run_id,
            "generation": generation,
            "request_id": f"g{generation:04d}.f.{i:04d}",
            "cache_key": f"{i:064x}",
            "payload": {"id": f"g{generation:04d}.f.{i:04d}", "programs": ["x", "x", "x"]},
        }
        for i in range(start, start + n)
    ]


def _add(db: Db, rows: list[dict[str, Any]]) -> list[str]:
    with db.write() as session:
        return queries.add_evaluations(session=session, rows=rows)


def _record(db: Db, results: list[dict[str, Any]]) -> list[str]:
    with db.write() as session:
        return queries.record_results(session=session, results=results)


def _evaluation(db: Db, evaluation_id: str) -> Evaluation:
    with db.read() as session:
        found = session.get(Evaluation, evaluation_id)
        assert found is not None
        return found


def test_add_inserts_only_new_ids(db: Db) -> None:
    run_id = new_run(db)
    rows = _rows(run_id, 5)
    assert sorted(_add(db, rows[:3])) == [r["id"] for r in rows[:3]]
    changed = [dict(r, payload={"changed": True}) for r in rows]
    assert sorted(_add(db, changed + changed[:1])) == [r["id"] for r in rows[3:]]
    assert _evaluation(db, rows[0]["id"]).payload == rows[0]["payload"]  # left alone
    first = _evaluation(db, rows[0]["id"])
    assert (first.status, first.attempts, first.cached, first.fitness) == (
        EvaluationStatus.PENDING,
        0,
        False,
        None,
    )
    assert _add(db, []) == []


def test_an_evaluation_served_from_the_cache_is_added_done(db: Db) -> None:
    run_id = new_run(db)
    [row] = _rows(run_id, 1)
    row |= {"status": "done", "cached": True, "fitness": 2.5, "result": {"distance": 1.0}}
    _add(db, [row])
    added = _evaluation(db, row["id"])
    assert (added.status, added.cached, added.fitness, added.result) == (
        EvaluationStatus.DONE,
        True,
        2.5,
        {"distance": 1.0},
    )


def test_mark_enqueued_counts_attempts(db: Db) -> None:
    run_id = new_run(db)
    rows = _rows(run_id, 3)
    _add(db, rows)
    now = utcnow()
    ids = [r["id"] for r in rows]
    with db.write() as session:
        assert queries.mark_enqueued(session=session, ids=ids, now=now) == 3
    _record(db, [{"id": ids[0], "fitness": 1.0}])
    with db.write() as session:  # done ones are not sent again
        assert queries.mark_enqueued(session=session, ids=ids, now=now + timedelta(1)) == 2
    second = _evaluation(db, ids[1])
    assert (second.status, second.attempts, second.enqueued_at) == (
        EvaluationStatus.QUEUED,
        2,
        now + timedelta(1),
    )
    assert _evaluation(db, ids[0]).attempts == 1


def test_results_are_ingested_once(db: Db) -> None:
    run_id = new_run(db)
    rows = _rows(run_id, 4)
    _add(db, rows)
    ids = [r["id"] for r in rows]
    now = utcnow()
    first = [
        {
            "id": ids[1],
            "fitness": 3.25,
            "result": {"distance": 0.5},
            "worker": "w1",
            "seconds": 1.5,
        },
        {"id": ids[0], "fitness": 1.0},
        {"id": ids[0], "fitness": 99.0},  # a duplicate inside the batch: the first one counts
        {"id": "nope:g0000.f.0000", "fitness": 1.0},  # never added: ignored
    ]
    with db.write() as session:
        assert queries.record_results(session=session, results=first, now=now) == ids[:2]
    got = _evaluation(db, ids[1])
    assert (got.status, got.fitness, got.result, got.worker, got.seconds, got.finished_at) == (
        EvaluationStatus.DONE,
        3.25,
        {"distance": 0.5},
        "w1",
        1.5,
        now,
    )
    assert _evaluation(db, ids[0]).fitness == 1.0
    # A redelivered job: the same results again, changed values included, are ignored.
    assert _record(db, [{"id": ids[0], "fitness": 7.0}, {"id": ids[2], "fitness": 2.0}]) == [ids[2]]
    assert _evaluation(db, ids[0]).fitness == 1.0
    assert _record(db, []) == []


def test_a_failed_result_and_fail_evaluation(db: Db) -> None:
    run_id = new_run(db)
    rows = _rows(run_id, 3)
    _add(db, rows)
    ids = [r["id"] for r in rows]
    assert _record(db, [{"id": ids[0], "status": "failed", "error": "unstable"}]) == [ids[0]]
    assert _evaluation(db, ids[0]).status == EvaluationStatus.FAILED
    with db.write() as session:
        assert queries.fail_evaluation(session=session, evaluation_id=ids[1], error="timeout")
        assert not queries.fail_evaluation(session=session, evaluation_id=ids[1], error="again")
        assert not queries.fail_evaluation(session=session, evaluation_id="missing", error="x")
    failed = _evaluation(db, ids[1])
    assert (failed.status, failed.error) == (EvaluationStatus.FAILED, "timeout")
    assert failed.finished_at is not None
    assert _record(db, [{"id": ids[1], "fitness": 1.0}]) == []  # final stays final


def test_outstanding_evaluations(db: Db) -> None:
    run_id, other = new_run(db), new_run(db)
    rows = _rows(run_id, 5)
    _add(db, rows + _rows(other, 2))
    ids = [r["id"] for r in rows]
    t0 = utcnow()
    with db.write() as session:
        queries.mark_enqueued(session=session, ids=ids[:3], now=t0)
        queries.mark_enqueued(session=session, ids=ids[3:4], now=t0 + timedelta(seconds=30))
        queries.mark_enqueued(session=session, ids=[f"{other}:g0000.f.0000"], now=t0)
    _record(db, [{"id": ids[0], "fitness": 1.0}])
    with db.read() as session:
        late = queries.outstanding_evaluations(
            session=session, run_id=run_id, enqueued_before=t0 + timedelta(seconds=10)
        )
    # ids[1], ids[2]: enqueued long ago; ids[4]: never enqueued. Not: done, recent, other run.
    assert [e.id for e in late] == [ids[1], ids[2], ids[4]]


def test_evaluations_of_run_pages_in_id_order(db: Db) -> None:
    run_id = new_run(db)
    _add(db, _rows(run_id, 3, generation=1) + _rows(run_id, 4, generation=0))
    with db.read() as session:
        page = queries.evaluations_of_run(session=session, run_id=run_id, offset=2, limit=3)
        gen1 = queries.evaluations_of_run(session=session, run_id=run_id, generation=1)
        total = queries.count_evaluations(session=session, run_id=run_id)
        pending = queries.count_evaluations(
            session=session, run_id=run_id, status=EvaluationStatus.PENDING
        )
        none = queries.evaluations_of_run(session=session, run_id=run_id + 1)
    assert [e.request_id for e in page] == ["g0000.f.0002", "g0000.f.0003", "g0001.f.0000"]
    assert [e.generation for e in gen1] == [1, 1, 1]
    assert (total, pending, none) == (7, 7, [])


def test_the_cache_is_shared_and_first_write_wins(db: Db) -> None:
    key_a, key_b = "a" * 64, "b" * 64
    with db.write() as session:
        assert (
            queries.cache_put_many(
                session=session,
                rows=[
                    {"key": key_a, "fitness": 1.5, "result": {"distance": 2.0}},
                    {"key": key_a, "fitness": 9.0},
                ],
            )
            == 1
        )
    with db.write() as session:  # another run, later, brings the same pair and a new one
        assert (
            queries.cache_put_many(
                session=session,
                rows=[
                    {"key": key_a, "fitness": 8.0},
                    {"key": key_b, "fitness": 2.5},
                ],
            )
            == 1
        )
        assert queries.cache_put_many(session=session, rows=[]) == 0
    with db.read() as session:
        found = queries.cache_get_many(session=session, keys=[key_a, key_b, "c" * 64])
        assert queries.cache_get_many(session=session, keys=[]) == {}
    assert found == {key_a: (1.5, {"distance": 2.0}), key_b: (2.5, None)}


def test_bulk_sizes_beyond_one_chunk(db: Db) -> None:
    run_id = new_run(db)
    rows = _rows(run_id, 1300)
    assert len(_add(db, rows)) == 1300
    ids = [r["id"] for r in rows]
    with db.write() as session:
        assert queries.mark_enqueued(session=session, ids=ids) == 1300
    assert len(_record(db, [{"id": i, "fitness": 1.0} for i in ids])) == 1300
    keys = [f"{i:064x}" for i in range(1300)]
    with db.write() as session:
        queries.cache_put_many(session=session, rows=[{"key": k, "fitness": 1.0} for k in keys])
    with db.read() as session:
        assert len(queries.cache_get_many(session=session, keys=keys)) == 1300
    assert count(db, CacheEntry) == 1300
    assert count(db, Evaluation, status=EvaluationStatus.DONE) == 1300


def test_concurrent_ingesters_count_each_result_once(db: Db) -> None:
    run_id = new_run(db)
    rows = _rows(run_id, 300)
    _add(db, rows)
    results = [{"id": r["id"], "fitness": 1.0} for r in rows]
    barrier = threading.Barrier(3)
    ingested: list[list[str]] = [[], [], []]

    def ingest(k: int) -> None:
        barrier.wait()
        # Overlapping, differently ordered batches of the same results.
        batch = results[k * 50 :] + results[: k * 50]
        ingested[k] = _record(db, batch[::-1] if k % 2 else batch)

    threads = [threading.Thread(target=ingest, args=(k,)) for k in range(3)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=60)
    every = [i for part in ingested for i in part]
    assert sorted(every) == sorted(r["id"] for r in rows)


def test_artifacts_are_upserted(db: Db) -> None:
    run_id = new_run(db)
    with db.write() as session:
        first = queries.put_artifact(
            session=session, run_id=run_id, kind="video", status=ArtifactStatus.RENDERING
        )
        assert first is not None and first.status == ArtifactStatus.RENDERING
    with db.write() as session:
        ready = queries.put_artifact(
            session=session,
            run_id=run_id,
            kind="video",
            status=ArtifactStatus.READY,
            data=b"\x00\x01mp4",
            media_type="video/mp4",
        )
        assert ready is not None
    with db.read() as session:
        got = queries.get_artifact(session=session, run_id=run_id, kind="video")
        assert queries.get_artifact(session=session, run_id=run_id, kind="gif") is None
    assert got is not None
    assert (got.status, got.data, got.media_type, got.error) == (
        ArtifactStatus.READY,
        b"\x00\x01mp4",
        "video/mp4",
        None,
    )
