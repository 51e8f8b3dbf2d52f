"""The champion's whole result: kept as it comes in, simulated again when the cache had only
a summary, and a run that fails loudly when the second simulation scores otherwise."""

from __future__ import annotations

from sqlalchemy import select, update

from core.keys import cache_key
from core.records import SUMMARY, EvaluationSetup
from db import queries
from db.models import CacheEntry, Evaluation
from evolution.records import Pair

from .bench import SEED, Bench, Reference, same_run
from .fleet import tiny_config
from .scripted import Fate, Job, ScriptedDispatcher


def _champion_result(bench: Bench, run_id: int) -> dict[str, object]:
    with bench.sessions.begin() as session:
        champion = queries.get_champion(session=session, run_id=run_id)
        assert champion is not None and champion.result is not None
        return dict(champion.result)


def _whole_in_cache(bench: Bench) -> set[str]:
    with bench.sessions.begin() as session:
        rows = session.execute(select(CacheEntry.key, CacheEntry.result))
        return {key for key, result in rows if result and "trajectory" in result}


def _strip_the_cache(bench: Bench) -> None:
    """The cache as another run (or an older gaitlab) leaves it: summaries only."""
    with bench.sessions.begin() as session:
        session.execute(update(CacheEntry).values(result=None))


def test_rows_and_cache_keep_summaries_and_the_champion_its_trajectory(
    bench: Bench, reference: Reference
) -> None:
    run_id = bench.new_run(tiny_config(SEED))
    dispatcher = ScriptedDispatcher()
    assert bench.drive(run_id, dispatcher) == "finished"
    same_run(bench, run_id, reference)
    assert not [j for j in dispatcher.jobs if "champion" in j.job_id]  # all at hand
    assert "trajectory" in _champion_result(bench, run_id)
    with bench.sessions.begin() as session:
        rows = session.scalars(select(Evaluation).where(Evaluation.run_id == run_id))
        assert all(r.result is None or set(r.result) <= set(SUMMARY) for r in rows)
    # Whole in the cache: only results that were the best of their generation so far.
    whole = _whole_in_cache(bench)
    config = tiny_config(SEED)
    setup = EvaluationSetup.from_config(config)
    with bench.sessions.begin() as session:
        champion = queries.get_champion(session=session, run_id=run_id)
        assert champion is not None
        assert cache_key(setup.digest(), Pair.from_champion(champion).to_payload()) in whole
        cached = session.scalar(select(CacheEntry.key).where(CacheEntry.key.notin_(whole)))
        assert cached is not None  # and the others are summaries
    evaluated = sum(len(j.request_ids) for j in dispatcher.jobs)
    assert 0 < len(whole) < evaluated / 4


def test_a_champion_the_cache_has_no_trajectory_of_is_simulated_again(
    bench: Bench, reference: Reference
) -> None:
    first = bench.new_run(tiny_config(SEED))
    assert bench.drive(first, ScriptedDispatcher()) == "finished"
    _strip_the_cache(bench)
    second = bench.new_run(tiny_config(SEED))
    dispatcher = ScriptedDispatcher()
    assert bench.drive(second, dispatcher) == "finished"

    # Everything came from the cache, but each new champion's pair went out once more,
    # alone, under a job id of its own; the run is the first one, bit for bit.
    assert dispatcher.jobs and all(len(j.request_ids) == 1 for j in dispatcher.jobs)
    assert all(j.job_id.split("-")[-4].endswith("_champion") for j in dispatcher.jobs)
    replayed = [j.request_ids[0] for j in dispatcher.jobs]
    assert len(replayed) == len(set(replayed))
    assert bench.summary(second)["champion"] == bench.summary(first)["champion"]
    assert bench.summary(second)["stats"] == reference.summary["stats"]
    assert _champion_result(bench, second) == _champion_result(bench, first)
    # The cache has the trajectories back: a third run sends nothing.
    third = bench.new_run(tiny_config(SEED))
    idle = ScriptedDispatcher(lambda job: "failed")
    assert bench.drive(third, idle) == "finished" and idle.jobs == []


def test_a_second_simulation_that_scores_otherwise_fails_the_run_loudly(bench: Bench) -> None:
    first = bench.new_run(tiny_config(SEED))
    assert bench.drive(first, ScriptedDispatcher()) == "finished"
    _strip_the_cache(bench)

    def script(job: Job) -> Fate:
        return "wrong" if "_champion" in job.job_id else "finished"

    second = bench.new_run(tiny_config(SEED))
    dispatcher = ScriptedDispatcher(script)
    assert bench.drive(second, dispatcher) == "failed"
    run = bench.run(second)
    assert run.reason is not None and "not deterministic" in run.reason
    assert bench.committed(second) == 0  # nothing committed on a result that moved
    assert not _champion_result_or_none(bench, second)


def _champion_result_or_none(bench: Bench, run_id: int) -> object:
    with bench.sessions.begin() as session:
        return queries.get_champion(session=session, run_id=run_id)
