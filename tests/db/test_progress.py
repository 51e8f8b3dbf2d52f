"""commit_generation and the reads of a run's progress: atomic, idempotent, lease-checked."""

from __future__ import annotations

from typing import Any

import pytest
from sqlalchemy import event
from sqlalchemy.exc import IntegrityError

from db import queries
from db.exceptions import GenerationOrderError, LeaseLost
from db.models import Champion, EngineState, Generation, Individual, Run, utcnow
from tests.db.helpers import Db, champion, commit, count, get_run, individuals, running_run


def _snapshot(db: Db, run_id: int) -> dict[str, Any]:
    """What a commit may change, in comparable form."""
    run = get_run(db, run_id)
    with db.read() as session:
        best = queries.get_champion(session=session, run_id=run_id)
        state = queries.latest_engine_state(session=session, run_id=run_id)
        gens = queries.generations_since(session=session, run_id=run_id)
    return {
        "run": (
            run.generation,
            run.best_fitness,
            run.evaluations_done,
            run.cache_hits,
            run.eval_seconds,
            run.updated_at,
        ),
        "champion": None if best is None else (best.generation, best.fitness),
        "state": state,
        "generations": [(g.generation, g.stats) for g in gens],
        "individuals": count(db, Individual, run_id=run_id),
    }


def test_commit_writes_every_part(db: Db) -> None:
    run_id = running_run(db)
    now = utcnow()
    assert commit(
        db,
        run_id,
        0,
        best=4.5,
        n_f=8,
        n_s=4,
        now=now,
        evaluations=12,
        cache_hits=3,
        eval_seconds=7.5,
        seconds=2.0,
    )
    with db.read() as session:
        [gen] = queries.generations_since(session=session, run_id=run_id)
        assert (gen.generation, gen.best_f, gen.mean_f, gen.worst_f, gen.tree_size_mean) == (
            0,
            4.5,
            6.5,
            8.5,
            7.5,
        )
        assert (gen.best_s, gen.mean_s, gen.worst_s) == (None, None, None)  # not in stats
        assert gen.stats == {"best_f": 4.5, "mean_f": 6.5, "worst_f": 8.5, "tree_size_mean": 7.5}
        assert (gen.evaluations, gen.cache_hits, gen.seconds, gen.created_at) == (12, 3, 2.0, now)
        everyone = queries.individuals_of(session=session, run_id=run_id, generation=0)
        f_only = queries.individuals_of(
            session=session, run_id=run_id, generation=0, population="f"
        )
        best = queries.get_champion(session=session, run_id=run_id)
        state = queries.latest_engine_state(session=session, run_id=run_id)
    assert [(i.population, i.idx) for i in everyone] == [("f", i) for i in range(8)] + [
        ("s", j) for j in range(4)
    ]
    assert [i.program for i in f_only] == [row["program"] for row in individuals(8, 4)[:8]]
    assert f_only[3].link == 3 and f_only[3].size == 6 and f_only[3].birth_generation == 0
    assert best is not None and (best.generation, best.fitness) == (0, 4.5)
    assert best.programs == champion(4.5)["programs"] and best.sync == champion(4.5)["sync"]
    assert best.result == champion(4.5)["result"] and best.function_set == "basic-v1"
    assert state == (0, {"generation": 1, "rng": [0, 2**63 - 1]})
    run = get_run(db, run_id)
    assert (run.generation, run.best_fitness, run.evaluations_done, run.cache_hits) == (
        1,
        4.5,
        12,
        3,
    )
    assert (run.eval_seconds, run.updated_at) == (7.5, now)


def test_counters_add_up_and_the_champion_only_improves(db: Db) -> None:
    run_id = running_run(db)
    commit(db, run_id, 0, best=4.0)
    commit(db, run_id, 1, best=5.0)  # a worse generation: the champion stays
    with db.read() as session:
        best = queries.get_champion(session=session, run_id=run_id)
    assert best is not None and (best.generation, best.fitness) == (0, 4.0)
    commit(db, run_id, 2, best=4.0)  # a tie keeps the earlier one
    commit(db, run_id, 3, best=3.0, champion=champion(3.0, generation=2))
    with db.read() as session:
        best = queries.get_champion(session=session, run_id=run_id)
        since = queries.generations_since(session=session, run_id=run_id, since=1)
        first_two = queries.generations_since(session=session, run_id=run_id, limit=2)
        state = queries.latest_engine_state(session=session, run_id=run_id)
    assert best is not None and (best.generation, best.fitness) == (2, 3.0)
    assert [g.generation for g in since] == [2, 3] and [g.generation for g in first_two] == [0, 1]
    assert state is not None and state[0] == 3
    run = get_run(db, run_id)
    assert (run.generation, run.best_fitness, run.evaluations_done, run.cache_hits) == (
        4,
        3.0,
        32,
        4,
    )
    assert run.eval_seconds == pytest.approx(10.0)
    assert count(db, EngineState, run_id=run_id) == 4


def test_a_generation_without_champion(db: Db) -> None:
    run_id = running_run(db)
    commit(db, run_id, 0, best=6.0, champion=None)
    assert count(db, Champion) == 0
    assert get_run(db, run_id).best_fitness == 6.0  # from the generation's best_f


def test_committing_again_changes_nothing(db: Db) -> None:
    run_id = running_run(db)
    commit(db, run_id, 0, best=4.0)
    commit(db, run_id, 1, best=3.5)
    before = _snapshot(db, run_id)
    # A retry after an unknown outcome, even with different content, is a no-op.
    assert commit(db, run_id, 0, best=1.0, evaluations=999) is False
    assert commit(db, run_id, 1, best=1.0, n_f=20) is False
    assert _snapshot(db, run_id) == before


def test_generations_commit_in_order(db: Db) -> None:
    run_id = running_run(db)
    with pytest.raises(GenerationOrderError):
        commit(db, run_id, 1)
    assert _snapshot(db, run_id)["generations"] == []
    assert commit(db, run_id, 0)


def test_a_lost_lease_writes_nothing(db: Db) -> None:
    run_id = running_run(db, owner="c")
    commit(db, run_id, 0, owner="c")
    before = _snapshot(db, run_id)
    with pytest.raises(LeaseLost) as caught:
        commit(db, run_id, 1, owner="intruder")
    assert caught.value.run_id == run_id and caught.value.owner == "intruder"
    assert _snapshot(db, run_id) == before


def test_a_failure_part_way_leaves_nothing_even_if_the_caller_commits(db: Db) -> None:
    run_id = running_run(db)
    commit(db, run_id, 0)
    before = _snapshot(db, run_id)
    clash = individuals(4, 2, generation=1)
    clash.append(dict(clash[0]))  # the same (population, idx) twice: the insert fails
    with db.write() as session:
        with pytest.raises(IntegrityError):
            queries.commit_generation(
                session=session,
                run_id=run_id,
                owner="coord-a",
                generation=1,
                stats={"best_f": 0.5},
                individuals=clash,
                champion=champion(0.5),
                engine_state={"g": 2},
                evaluations=6,
                cache_hits=0,
                eval_seconds=1.0,
                seconds=1.0,
            )
        # The caller's transaction survives the failed savepoint and commits.
        queries.renew_lease(session=session, run_id=run_id, owner="coord-a", lease_seconds=60)
    after = _snapshot(db, run_id)
    assert {k: v for k, v in after.items() if k != "run"} == {
        k: v for k, v in before.items() if k != "run"
    }
    assert after["run"][:5] == before["run"][:5]  # the renew touched only updated_at
    assert commit(db, run_id, 1)  # and the retry goes through


def test_old_engine_states_can_be_pruned(db: Db) -> None:
    run_id = running_run(db)
    for generation in range(5):
        commit(db, run_id, generation, keep_states=2)
    with db.read() as session:
        state = queries.latest_engine_state(session=session, run_id=run_id)
    assert state is not None and state[0] == 4
    assert count(db, EngineState, run_id=run_id) == 2
    assert count(db, Generation, run_id=run_id) == 5


def test_a_large_generation_is_a_handful_of_statements(db: Db) -> None:
    run_id = running_run(db)
    statements: list[str] = []

    @event.listens_for(db.engine, "before_cursor_execute")
    def _count(conn, cursor, statement, parameters, context, executemany):  # type: ignore[no-untyped-def]
        statements.append(statement)

    assert commit(db, run_id, 0, n_f=5000, n_s=40)
    assert count(db, Individual, run_id=run_id) == 5040
    assert len(statements) < 25, statements  # no statement per individual
    with db.read() as session:
        rows = queries.individuals_of(session=session, run_id=run_id, generation=0, population="s")
    assert [r.idx for r in rows] == list(range(40))


def test_numpy_like_scalars_are_accepted(db: Db) -> None:
    class Int:  # stands in for numpy.int64: int()-able, not an int
        def __init__(self, value: int) -> None:
            self.value = value

        def __int__(self) -> int:
            return self.value

    run_id = running_run(db)
    rows = individuals(2, 1)
    rows[0] = rows[0] | {"idx": Int(0), "size": Int(7), "link": Int(0)}
    assert commit(db, run_id, 0, individuals=rows)
    with db.read() as session:
        first = queries.individuals_of(session=session, run_id=run_id, generation=0)[0]
    assert (first.idx, first.size) == (0, 7)
    assert count(db, Run) == 1


def test_evolution_stats_names_fill_the_columns(db: Db) -> None:
    run_id = running_run(db)
    stats = {
        "f_best": 1.5,
        "f_mean": 2.5,
        "f_worst": 3.5,
        "s_best": 1.25,
        "s_mean": 2.0,
        "s_worst": 9.0,
        "size_mean": 11.0,
        "f_evaluated": 8,
        "s_orphans": 1,
    }
    commit(db, run_id, 0, stats=stats, champion=None)
    with db.read() as session:
        [gen] = queries.generations_since(session=session, run_id=run_id)
    assert (gen.best_f, gen.mean_f, gen.worst_f, gen.best_s, gen.mean_s, gen.worst_s) == (
        1.5,
        2.5,
        3.5,
        1.25,
        2.0,
        9.0,
    )
    assert gen.tree_size_mean == 11.0 and gen.stats == stats
    assert get_run(db, run_id).best_fitness == 1.5


def test_populations_are_f_or_s(db: Db) -> None:
    run_id = running_run(db)
    rows = individuals(2, 1)
    rows[0]["population"] = "programs"
    with pytest.raises(ValueError, match="population 'programs'"):
        commit(db, run_id, 0, individuals=rows)
    assert count(db, Generation) == 0
