"""SqlRunStore, the coordinator's run store, on SQLite and on PostgreSQL."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from datetime import timedelta
from typing import Any

import pytest
from pydantic import ValidationError
from sqlalchemy import event, select, update

from core.config import ExperimentConfig
from db import queries
from db.exceptions import LeaseLost
from db.models import (
    CacheEntry,
    Champion,
    EngineState,
    Evaluation,
    Generation,
    Run,
    RunStatus,
    utcnow,
)
from db.store import (
    CachedResult,
    ChampionRecord,
    EvaluationRecord,
    KeptResult,
    PendingEvaluation,
    RunRecord,
    SavedState,
    ServedAsk,
    SqlRunStore,
)
from scheduler.store import RunStore
from tests.db.helpers import Db, champion, get_run, individuals

OWNER = "coord-a"
CONFIG = ExperimentConfig.model_validate({"name": "stored", "seed": 77})


@pytest.fixture
def store(db: Db) -> SqlRunStore:
    return SqlRunStore(db.factory)


def _new_run(db: Db, config: ExperimentConfig = CONFIG) -> int:
    with db.write() as session:
        return queries.create_run(session=session, **config.run_fields("demo")).id


def _claimed(db: Db, store: SqlRunStore, owner: str = OWNER) -> int:
    run_id = _new_run(db)
    assert store.claim(owner=owner, lease_seconds=60, run_id=run_id) == run_id
    return run_id


def _pending(*names: str) -> list[PendingEvaluation]:
    return [
        PendingEvaluation(
            f"g0000.f.{name}", f"feed{name:0>4}", {"id": f"g0000.f.{name}", "n": name}
        )
        for name in names
    ]


def _rows(db: Db, run_id: int) -> dict[str, Evaluation]:
    with db.read() as session:
        rows = session.scalars(select(Evaluation).where(Evaluation.run_id == run_id))
        return {row.request_id: row for row in rows}


def _commit(store: SqlRunStore, run_id: int, generation: int, **kw: Any) -> bool:
    args: dict[str, Any] = {
        "run_id": run_id,
        "owner": OWNER,
        "generation": generation,
        "stats": {"f_best": 4.0 - generation, "f_mean": 6.0, "s_best": 3.0},
        "individuals": individuals(4, 2, generation=generation),
        "champion": ChampionRecord(
            generation=generation,
            fitness=4.0 - generation,
            programs=("(sin x)", "(cos x)", "(* x 0.5)"),
            function_set="basic-v1",
            sync={"reversed": [False, True, False, True], "phases": [0.0, 0.5, 0.25, 0.75]},
            result={"distance": 1.5, "status": "ok"},
        ),
        "engine_state": {"format": "test", "generation": generation + 1},
        "evaluations": 6,
        "cache_hits": 2,
        "eval_seconds": 1.5,
        "seconds": 0.5,
    }
    args.update(kw)
    return store.commit_generation(**args)


def test_it_is_a_run_store(store: SqlRunStore) -> None:
    typed: RunStore = store  # mypy checks the protocol; this checks every method is there
    missing = [
        name for name in RunStore.__dict__ if not name.startswith("_") and not hasattr(typed, name)
    ]
    assert missing == []


# -- the run and its lease ----------------------------------------------------------------------
def test_claim_takes_the_oldest_queued_run_once(db: Db, store: SqlRunStore) -> None:
    first, second = _new_run(db), _new_run(db)
    assert store.claim(owner=OWNER, lease_seconds=60) == first
    assert store.claim(owner="coord-b", lease_seconds=60, run_id=first) is None  # held
    assert store.claim(owner="coord-b", lease_seconds=60) == second
    assert store.claim(owner="coord-c", lease_seconds=60) is None
    run = get_run(db, first)
    assert run.status == RunStatus.RUNNING and run.lease_owner == OWNER


def test_claim_takes_over_an_expired_lease(db: Db, store: SqlRunStore) -> None:
    run_id = _claimed(db, store)
    with db.write() as session:
        session.execute(
            update(Run).where(Run.id == run_id).values(lease_expires_at=utcnow() - timedelta(1))
        )
    assert store.claim(owner="coord-b", lease_seconds=60, run_id=run_id) == run_id
    assert get_run(db, run_id).lease_owner == "coord-b"


def test_load_gives_the_validated_config_and_the_latest_state(db: Db, store: SqlRunStore) -> None:
    assert store.load(run_id=999) is None
    run_id = _claimed(db, store)
    fresh = store.load(run_id=run_id)
    assert isinstance(fresh, RunRecord)
    assert fresh.config == CONFIG and fresh.config.seed == 77
    assert fresh.created_at == get_run(db, run_id).created_at
    assert fresh.created_at.utcoffset() == timedelta(0)
    assert fresh.engine_state is None
    assert _commit(store, run_id, 0) and _commit(store, run_id, 1)
    resumed = store.load(run_id=run_id)
    assert resumed is not None
    assert resumed.engine_state == SavedState(1, {"format": "test", "generation": 2})


def test_load_refuses_a_config_that_no_longer_validates(db: Db, store: SqlRunStore) -> None:
    run_id = _new_run(db)
    with db.write() as session:
        session.execute(update(Run).where(Run.id == run_id).values(config={"seed": -1}))
    with pytest.raises(ValidationError, match="seed"):
        store.load(run_id=run_id)


def test_renew_keeps_the_lease_of_its_owner_only(db: Db, store: SqlRunStore) -> None:
    run_id = _claimed(db, store)
    before = get_run(db, run_id).lease_expires_at
    assert before is not None
    assert store.renew(run_id=run_id, owner=OWNER, lease_seconds=600)
    after = get_run(db, run_id).lease_expires_at
    assert after is not None and after > before
    assert not store.renew(run_id=run_id, owner="coord-b", lease_seconds=600)
    with db.write() as session:
        queries.request_status_change(session=session, run_id=run_id, action="pause")
    assert not store.renew(run_id=run_id, owner=OWNER, lease_seconds=600)


@pytest.mark.parametrize(
    ("status", "reason"),
    [
        (RunStatus.FINISHED, None),
        (RunStatus.FAILED, "evaluation x failed"),
        (RunStatus.QUEUED, None),
    ],
)
def test_release_leaves_the_run_in_the_status_given(
    db: Db, store: SqlRunStore, status: RunStatus, reason: str | None
) -> None:
    run_id = _claimed(db, store)
    assert not store.release(run_id=run_id, owner="coord-b", status=status, reason=reason)
    assert store.release(run_id=run_id, owner=OWNER, status=status, reason=reason)
    run = get_run(db, run_id)
    assert run.status == status and run.reason == reason and run.lease_owner is None
    assert (run.finished_at is not None) == (status != RunStatus.QUEUED)
    assert not store.release(run_id=run_id, owner=OWNER, status=status)


# -- evaluations and the cache --------------------------------------------------------------
def test_cached_finds_the_keys_put(store: SqlRunStore) -> None:
    assert store.cached(keys=["c1", "c2"]) == {}
    assert store.cache_put(results={"c1": CachedResult(2.5, {"distance": 1.0})}) == 1
    assert store.cached(keys=["c1", "c2"]) == {"c1": CachedResult(2.5, {"distance": 1.0})}


def test_cache_put_keeps_the_first_result_of_a_key(db: Db, store: SqlRunStore) -> None:
    results = {"c1": CachedResult(1.0, {"a": 1}), "c2": CachedResult(2.0)}
    assert store.cache_put(results=results) == 2
    assert store.cache_put(results={"c1": CachedResult(9.0), "c3": CachedResult(3.0)}) == 1
    assert store.cached(keys=["c1", "c2", "c3"]) == {
        "c1": CachedResult(1.0, {"a": 1}),
        "c2": CachedResult(2.0, None),
        "c3": CachedResult(3.0, None),
    }
    with db.read() as session:
        assert len(session.scalars(select(CacheEntry.key)).all()) == 3


def _done(name: str, fitness: float | None, *, generation: int = 0, **kw: Any) -> EvaluationRecord:
    [pending] = _pending(name)
    return EvaluationRecord(
        pending.request_id, generation, pending.cache_key, pending.payload, fitness, **kw
    )


def test_record_results_writes_each_evaluation_once(db: Db, store: SqlRunStore) -> None:
    run_id = _claimed(db, store)
    results = [
        _done("0000", 1.25, result={"distance": 2.0}, worker="worker-1", seconds=0.5),
        _done("0001", 3.5, cached=True, attempts=0),
    ]
    assert store.record_results(run_id=run_id, results=results) == 2
    assert store.record_results(run_id=run_id, results=results) == 0  # a duplicate
    rows = _rows(db, run_id)
    worked, cached = rows["g0000.f.0000"], rows["g0000.f.0001"]
    assert worked.id == f"{run_id}:g0000.f.0000"
    assert worked.payload == {"id": "g0000.f.0000", "n": "0000"}
    assert (worked.status, worked.fitness, worked.result) == ("done", 1.25, {"distance": 2.0})
    assert (worked.worker, worked.seconds, worked.cached) == ("worker-1", 0.5, False)
    assert (worked.generation, worked.attempts) == (0, 1)
    assert (cached.status, cached.fitness, cached.result, cached.worker) == (
        "done",
        3.5,
        None,
        None,
    )
    assert cached.cached and cached.finished_at is not None


def test_record_results_writes_a_failure_once(db: Db, store: SqlRunStore) -> None:
    run_id = _claimed(db, store)
    failed = _done("0000", None, error="Boom\n", attempts=2)
    assert store.record_results(run_id=run_id, results=[failed]) == 1
    assert store.record_results(run_id=run_id, results=[_done("0000", 1.0)]) == 0
    row = _rows(db, run_id)["g0000.f.0000"]
    assert (row.status, row.error, row.fitness, row.attempts) == ("failed", "Boom\n", None, 2)


def test_serve_ask_records_the_cache_hits_alone_in_one_transaction(
    db: Db, store: SqlRunStore, statements: Callable[[Callable[[], Any]], list[str]]
) -> None:
    run_id = _claimed(db, store)
    store.cache_put(results={"feed0001": CachedResult(2.5, {"status": "ok"})})
    ask = [
        *_pending("0000", "0001"),
        PendingEvaluation("g0000.f.0002", "feed0000", {"twin": True}),  # the twin of 0000
    ]
    served: list[ServedAsk] = []
    issued = statements(
        lambda: served.append(store.serve_ask(run_id=run_id, generation=0, evaluations=ask))
    )
    assert [s for s in issued if s.startswith(("BEGIN", "COMMIT"))] in (
        ["BEGIN IMMEDIATE"],  # SQLite: the COMMIT is the DBAPI's own
        ["BEGIN (implicit)"],
        [],
    )
    assert served == [ServedAsk({"feed0001": 2.5})]
    rows = _rows(db, run_id)
    assert sorted(rows) == ["g0000.f.0001"]  # what goes to the queue has no row
    hit = rows["g0000.f.0001"]
    assert (hit.status, hit.cached, hit.fitness, hit.result, hit.attempts) == (
        "done",
        True,
        2.5,
        None,
        0,
    )


def test_serve_ask_gives_back_what_an_interrupted_run_recorded(db: Db, store: SqlRunStore) -> None:
    run_id = _claimed(db, store)
    ask = _pending("0000", "0001", "0002")
    store.serve_ask(run_id=run_id, generation=0, evaluations=ask)
    # Before the interruption: 0000 came back from a worker, 0001 as its twin's result.
    cache = {"feed0000": CachedResult(1.0), "feed0001": CachedResult(2.0)}
    results = [_done("0000", 1.0, seconds=0.25), _done("0001", 2.0, cached=True, seconds=0.25)]
    store.record_results(run_id=run_id, results=results, cache=cache)
    served = store.serve_ask(run_id=run_id, generation=0, evaluations=ask)
    assert served == ServedAsk(
        {"feed0000": 1.0, "feed0001": 2.0},
        {
            "g0000.f.0000": KeptResult(1.0, False, 0.25),
            "g0000.f.0001": KeptResult(2.0, True, 0.25),
        },
    )
    assert sorted(_rows(db, run_id)) == ["g0000.f.0000", "g0000.f.0001"]


def test_record_results_caches_in_the_same_transaction(db: Db, store: SqlRunStore) -> None:
    run_id = _claimed(db, store)
    cache = {"feed0000": CachedResult(1.25, {"status": "ok"})}
    results = [_done("0000", 1.25, result={"status": "ok"}, worker="w", seconds=0.5)]
    assert store.record_results(run_id=run_id, results=results, cache=cache) == 1
    assert store.cached(keys=["feed0000"]) == cache
    assert _rows(db, run_id)["g0000.f.0000"].result == {"status": "ok"}


def test_a_champion_simulated_again_replaces_its_summary_in_the_cache(
    db: Db, store: SqlRunStore
) -> None:
    run_id = _claimed(db, store)
    store.cache_put(results={"feedc0": CachedResult(4.0, {"status": "ok"})})
    whole = {"status": "ok", "trajectory": [[0.0, 0.0, 0.0, 0.1]]}
    record = ChampionRecord(0, 4.0, ("x", "x", "x"), "f", {}, whole, cache_key="feedc0")
    assert _commit(store, run_id, 0, champion=record)
    assert store.cached(keys=["feedc0"]) == {"feedc0": CachedResult(4.0, whole)}


def test_the_store_keeps_the_newest_engine_states(db: Db, store: SqlRunStore) -> None:
    run_id = _claimed(db, store)
    for generation in range(4):
        assert _commit(store, run_id, generation)
    with db.read() as session:
        kept = session.scalars(
            select(EngineState.generation).where(EngineState.run_id == run_id)
        ).all()
    assert sorted(kept) == [2, 3]
    loaded = store.load(run_id=run_id)
    assert loaded is not None and loaded.engine_state == SavedState(
        3, {"format": "test", "generation": 4}
    )


# -- a completed generation ---------------------------------------------------------------------
def test_commit_generation_persists_it_once(db: Db, store: SqlRunStore) -> None:
    run_id = _claimed(db, store)
    assert _commit(store, run_id, 0)
    assert not _commit(store, run_id, 0)  # already committed
    run = get_run(db, run_id)
    assert (run.generation, run.best_fitness, run.evaluations_done) == (1, 4.0, 6)
    assert (run.cache_hits, run.eval_seconds) == (2, 1.5)
    with db.read() as session:
        generation = session.get(Generation, (run_id, 0))
        stored = session.get(Champion, run_id)
        assert generation is not None and generation.best_f == 4.0 and generation.best_s == 3.0
        assert stored is not None and stored.programs == ["(sin x)", "(cos x)", "(* x 0.5)"]
        assert stored.result == {"distance": 1.5, "status": "ok"}
        assert stored.sync["phases"] == [0.0, 0.5, 0.25, 0.75]
    assert _commit(store, run_id, 1, champion=None)
    assert get_run(db, run_id).best_fitness == 3.0  # from the stats: f_best


def test_commit_generation_without_the_lease_writes_nothing(db: Db, store: SqlRunStore) -> None:
    run_id = _claimed(db, store)
    with pytest.raises(LeaseLost):
        _commit(store, run_id, 0, owner="coord-b")
    with db.read() as session:
        assert session.get(Generation, (run_id, 0)) is None
    assert get_run(db, run_id).generation == 0


# -- the same SQL as before the seam --------------------------------------------------------
@pytest.fixture
def statements(db: Db) -> Iterator[Callable[[Callable[[], Any]], list[str]]]:
    seen: list[str] = []

    def note(*args: Any) -> None:
        seen.append(args[2])  # (connection, cursor, statement, parameters, ...)

    def record(action: Callable[[], Any]) -> list[str]:
        seen.clear()
        action()
        return list(seen)

    event.listen(db.engine, "before_cursor_execute", note)
    yield record
    event.remove(db.engine, "before_cursor_execute", note)


def test_each_call_is_one_transaction_of_the_queries_it_replaces(
    db: Db, store: SqlRunStore, statements: Callable[[Callable[[], Any]], list[str]]
) -> None:
    a, b = _new_run(db), _new_run(db)
    sessions = db.factory

    def direct(call: Callable[..., Any], **kw: Any) -> Callable[[], Any]:
        def action() -> Any:
            with sessions.begin() as session:
                return call(session=session, **kw)

        return action

    rows = [
        {
            "id": f"{b}:{e.request_id}",
            "run_id": b,
            "generation": 0,
            "request_id": e.request_id,
            "cache_key": e.cache_key,
            "payload": e.payload,
        }
        for e in _pending("0000", "0001")
    ]
    results = [
        # A worker of its own: the store's "w" is known by now, this one is added as "w" was.
        {**rows[0], "status": "done", "fitness": 1.0, "result": None, "worker": "w-direct"},
        {**rows[1], "status": "done", "fitness": 2.0, "cached": True, "attempts": 1},
    ]
    champion_row = {**champion(4.0), "generation": 0}
    steps: list[tuple[Callable[[], Any], Callable[[], Any]]] = [
        (
            lambda: store.claim(owner=OWNER, lease_seconds=60, run_id=a),
            direct(queries.claim_run, owner=OWNER, lease_seconds=60, run_id=b),
        ),
        (
            lambda: store.renew(run_id=a, owner=OWNER, lease_seconds=60),
            direct(queries.renew_lease, run_id=b, owner=OWNER, lease_seconds=60),
        ),
        (
            lambda: store.serve_ask(run_id=a, generation=0, evaluations=_pending("0000", "0001")),
            direct(queries.serve_from_cache, rows=rows),
        ),
        (
            lambda: store.cached(keys=["feeda0"]),
            direct(queries.cache_get_many, keys=["feedb0"]),
        ),
        (
            lambda: store.cache_put(results={"feeda0": CachedResult(1.0, {"x": 1})}),
            direct(queries.cache_put_many, rows=[{"key": "feedb0", "fitness": 1.0, "result": {}}]),
        ),
        (
            lambda: store.record_results(
                run_id=a, results=[_done("0000", 1.0, worker="w"), _done("0001", 2.0, cached=True)]
            ),
            direct(queries.record_evaluations, rows=results),
        ),
        (
            lambda: _commit(store, a, 0),
            direct(
                queries.commit_generation,
                run_id=b,
                owner=OWNER,
                generation=0,
                stats={"f_best": 4.0, "f_mean": 6.0, "s_best": 3.0},
                individuals=individuals(4, 2, generation=0),
                champion=champion_row,
                engine_state={"format": "test", "generation": 1},
                evaluations=6,
                cache_hits=2,
                eval_seconds=1.5,
                seconds=0.5,
                keep_states=store.keep_states,  # the store keeps the newest states only
            ),
        ),
        (
            lambda: store.release(run_id=a, owner=OWNER, status=RunStatus.FINISHED),
            direct(queries.release_run, run_id=b, owner=OWNER, status=RunStatus.FINISHED),
        ),
    ]
    for through_store, through_queries in steps:
        issued = statements(through_store)
        assert issued and issued == statements(through_queries)
    # load() is get_run then latest_engine_state, in one transaction.
    loaded = statements(lambda: store.load(run_id=a))

    def load_directly() -> None:
        with sessions.begin() as session:
            queries.get_run(session=session, run_id=b)
            queries.latest_engine_state(session=session, run_id=b)

    assert loaded == statements(load_directly)
    assert _rows(db, a).keys() == _rows(db, b).keys()
