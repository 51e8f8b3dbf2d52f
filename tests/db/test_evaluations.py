"""Evaluations and the result cache: written once finished, served from the cache, shared."""

from __future__ import annotations

import threading
from typing import Any

from sqlalchemy import select

from db import queries
from db.models import (
    ArtifactStatus,
    CacheEntry,
    Evaluation,
    EvaluationStatus,
    split_evaluation_id,
    utcnow,
)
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


def _record(db: Db, rows: list[dict[str, Any]], **kwargs: Any) -> int:
    with db.write() as session:
        return queries.record_evaluations(session=session, rows=rows, **kwargs)


def _evaluation(db: Db, evaluation_id: str) -> Evaluation:
    with db.read() as session:
        found = session.get(Evaluation, split_evaluation_id(evaluation_id))
        assert found is not None
        return found


def _done(rows: list[dict[str, Any]], fitness: float = 1.0) -> list[dict[str, Any]]:
    return [dict(r, fitness=fitness) for r in rows]


def test_an_evaluation_is_recorded_once_with_its_result(db: Db) -> None:
    run_id = new_run(db)
    rows = _rows(run_id, 4)
    now = utcnow()
    first = [
        dict(rows[1], fitness=3.25, result={"distance": 0.5}, worker="w1", seconds=1.5),
        dict(rows[0], fitness=1.0),
        dict(rows[0], fitness=99.0),  # a duplicate inside the batch: the first one counts
    ]
    assert _record(db, first, now=now) == 2
    got = _evaluation(db, rows[1]["id"])
    assert (got.status, got.fitness, got.result, got.worker, got.seconds, got.finished_at) == (
        EvaluationStatus.DONE,
        3.25,
        {"distance": 0.5},
        "w1",
        1.5,
        now,
    )
    assert (got.attempts, got.cached, got.payload) == (1, False, rows[1]["payload"])
    # A redelivered job: the same results again, changed values included, are ignored.
    assert _record(db, [dict(rows[0], fitness=7.0), dict(rows[2], fitness=2.0)]) == 1
    assert _evaluation(db, rows[0]["id"]).fitness == 1.0
    assert _record(db, []) == 0
    assert count(db, Evaluation) == 3  # nothing is written for one still waiting


def test_a_failure_is_recorded_once_and_stays(db: Db) -> None:
    run_id = new_run(db)
    rows = _rows(run_id, 2)
    failed = dict(rows[0], status="failed", error="unstable", fitness=None, attempts=3)
    assert _record(db, [failed]) == 1
    got = _evaluation(db, rows[0]["id"])
    assert (got.status, got.error, got.fitness, got.attempts) == (
        EvaluationStatus.FAILED,
        "unstable",
        None,
        3,
    )
    assert got.finished_at is not None
    assert _record(db, _done(rows[:1])) == 0  # final stays final


def test_the_counts_by_status_over_every_run(db: Db) -> None:
    from api.queries import evaluations_by_status

    first, second = new_run(db), new_run(db, name="other")
    with db.read() as session:
        assert evaluations_by_status(session=session) == {
            EvaluationStatus.DONE: 0,
            EvaluationStatus.FAILED: 0,
        }
    failed = [dict(r, status="failed", error="killed", fitness=None) for r in _rows(second, 2)]
    _record(db, _done(_rows(first, 3)) + _done(_rows(second, 4, start=2)) + failed)
    with db.read() as session:
        assert evaluations_by_status(session=session) == {
            EvaluationStatus.DONE: 7,
            EvaluationStatus.FAILED: 2,
        }
        assert (
            queries.count_evaluations(
                session=session, run_id=second, status=EvaluationStatus.FAILED
            )
            == 2
        )


def test_a_workers_name_is_kept_once_and_its_evaluations_counted(db: Db) -> None:
    from api.queries import evaluations_by_worker
    from db.models import Worker

    first, second = new_run(db), new_run(db, name="other")
    a, b = _rows(first, 3), _rows(second, 2)
    _record(db, [dict(r, fitness=1.0, worker="rq-a") for r in a[:2]] + _done(a[2:]))
    _record(db, [dict(b[0], fitness=1.0, worker="rq-a"), dict(b[1], fitness=1.0, worker="rq-b")])
    with db.read() as session:
        names = sorted(w.name for w in session.scalars(select(Worker)))
        by_worker = evaluations_by_worker(session=session, names=["rq-a", "rq-b", "rq-c"])
    assert names == ["rq-a", "rq-b"]  # each once, whatever the runs and batches
    assert by_worker == {"rq-a": 3, "rq-b": 1, "rq-c": 0}
    assert _evaluation(db, b[1]["id"]).worker == "rq-b"
    assert _evaluation(db, a[2]["id"]).worker is None


def test_serving_an_ask_records_its_cache_hits_and_returns_what_the_run_kept(db: Db) -> None:
    run_id = new_run(db)
    rows = _rows(run_id, 4)
    with db.write() as session:
        queries.cache_put_many(
            session=session,
            rows=[{"key": rows[i]["cache_key"], "fitness": 0.5 + i} for i in (0, 1)],
        )
    # rows[1] was evaluated by this run before it was interrupted (and so cached).
    _record(db, [dict(rows[1], fitness=1.5, seconds=0.25, worker="w")])
    with db.write() as session:
        hits, kept = queries.serve_from_cache(session=session, rows=rows)
    assert hits == {rows[0]["cache_key"]: 0.5, rows[1]["cache_key"]: 1.5}
    assert kept == {rows[1]["id"]: (1.5, False, 0.25)}
    served = _evaluation(db, rows[0]["id"])
    assert (served.status, served.cached, served.fitness, served.attempts) == (
        EvaluationStatus.DONE,
        True,
        0.5,
        0,
    )
    assert _evaluation(db, rows[1]["id"]).worker == "w"  # kept as it was
    assert count(db, Evaluation) == 2  # the misses go to the queue, not to the table
    with db.write() as session:  # asked again: both are the run's own now
        _, again = queries.serve_from_cache(session=session, rows=rows)
    assert again == {rows[0]["id"]: (0.5, True, None), rows[1]["id"]: (1.5, False, 0.25)}


def test_evaluations_of_run_pages_in_id_order(db: Db) -> None:
    run_id = new_run(db)
    _record(db, _done(_rows(run_id, 3, generation=1) + _rows(run_id, 4, generation=0)))
    with db.read() as session:
        page = queries.evaluations_of_run(session=session, run_id=run_id, offset=2, limit=3)
        gen1 = queries.evaluations_of_run(session=session, run_id=run_id, generation=1)
        total = queries.count_evaluations(session=session, run_id=run_id)
        done = queries.count_evaluations(
            session=session, run_id=run_id, status=EvaluationStatus.DONE
        )
        none = queries.evaluations_of_run(session=session, run_id=run_id + 1)
    assert [e.request_id for e in page] == ["g0000.f.0002", "g0000.f.0003", "g0001.f.0000"]
    assert [e.generation for e in gen1] == [1, 1, 1]
    assert (total, done, none) == (7, 7, [])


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
    assert _record(db, _done(rows)) == 1300
    with db.read() as session:
        kept = queries.kept_evaluations(session=session, ids=[r["id"] for r in rows])
    assert len(kept) == 1300
    keys = [f"{i:064x}" for i in range(1300)]
    with db.write() as session:
        queries.cache_put_many(session=session, rows=[{"key": k, "fitness": 1.0} for k in keys])
    with db.read() as session:
        assert len(queries.cache_get_many(session=session, keys=keys)) == 1300
    assert count(db, CacheEntry) == 1300
    assert count(db, Evaluation, status=EvaluationStatus.DONE) == 1300


def test_concurrent_ingesters_count_each_result_once(db: Db) -> None:
    run_id = new_run(db)
    results = _done(_rows(run_id, 300))
    barrier = threading.Barrier(3)
    ingested = [0, 0, 0]
    errors: list[BaseException] = []

    def ingest(k: int) -> None:
        barrier.wait()
        # Overlapping, differently ordered batches of the same results.
        batch = results[k * 50 :] + results[: k * 50]
        try:
            ingested[k] = _record(db, batch[::-1] if k % 2 else batch)
        except BaseException as error:  # a deadlock, say: the test's failure
            errors.append(error)

    threads = [threading.Thread(target=ingest, args=(k,)) for k in range(3)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=60)
    assert errors == []
    assert sum(ingested) == 300 == count(db, Evaluation)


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
