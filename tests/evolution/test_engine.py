"""The co-evolution engine: ask/tell protocol, round structure, schedule, links and modes."""

from __future__ import annotations

import json
import re
from collections import Counter, defaultdict

import pytest

from evolution.config import EvolutionConfig
from evolution.engine import Coevolution
from evolution.exceptions import EngineError
from evolution.lisp import parse_tree
from tests.evolution.support import drive, hash_fitness, small_config

ID = re.compile(r"g(\d{4})\.(f\.\d{4}|r\.\d{4}\.c\d+|s\.\d{3}\.p\d+|i\.\d{3})\Z")


def kinds_by_generation(engine: Coevolution) -> dict[int, Counter[str]]:
    seen: dict[int, Counter[str]] = defaultdict(Counter)
    while not engine.finished:
        requests = engine.ask()
        for r in requests:
            match = ID.match(r.id)
            assert match, r.id
            seen[int(match.group(1))][match.group(2)[0]] += 1
        engine.tell({r.id: hash_fitness(r) for r in requests})
    return seen


def test_ask_is_idempotent_and_ids_are_unique_and_stable() -> None:
    engine = Coevolution(small_config(), seed=3)
    first = engine.ask()
    assert engine.ask() == first
    assert len({r.id for r in first}) == len(first) == 20
    assert [r.id for r in first][:2] == ["g0000.f.0000", "g0000.f.0001"]
    payload = first[0].to_payload()
    assert set(payload) == {"id", "programs", "function_set", "reversed", "phases"}
    assert len(payload["programs"]) == 3 and len(payload["phases"]) == 4
    json.dumps(payload, allow_nan=False)
    for text in payload["programs"]:
        parse_tree(text)


def test_tell_requires_exactly_the_outstanding_ids() -> None:
    engine = Coevolution(small_config(), seed=3)
    with pytest.raises(EngineError, match="call ask"):
        engine.tell({})
    requests = engine.ask()
    told = {r.id: 1.0 for r in requests}
    with pytest.raises(EngineError, match="1 missing"):
        engine.tell({k: v for k, v in list(told.items())[1:]})
    with pytest.raises(EngineError, match="1 unknown"):
        engine.tell({**told, "g0000.f.9999": 1.0})
    with pytest.raises(EngineError, match="not finite"):
        engine.tell({**told, requests[0].id: float("nan")})
    with pytest.raises(EngineError, match="not a number"):
        engine.tell({**told, requests[0].id: "1.0"})  # type: ignore[dict-item]
    assert engine.ask() == requests  # a refused tell changes nothing
    assert engine.tell(told) is None or engine.generation == 1


def test_finished_engine_asks_nothing() -> None:
    engine = Coevolution(small_config(generations=2), seed=1)
    reports = drive(engine)
    assert [r.generation for r in reports] == [0, 1]
    assert engine.finished and engine.generation == 2 and engine.ask() == []
    with pytest.raises(EngineError, match="finished"):
        engine.tell({})


def test_round_structure_and_schedule_of_the_thesis() -> None:
    config = EvolutionConfig.model_validate(
        {"generations": 26, "programs": {"population": 40}, "sync": {"random_partners": 3}}
    )
    seen = kinds_by_generation(Coevolution(config, seed=2))
    for g in range(26):
        kinds = seen[g]
        assert kinds["f"] == 40
        assert kinds["r"] == (40 * 5 if g == 20 else 0)  # every 20 generations, 5 candidates
        if g < 20 or g % 2:
            assert kinds["s"] == 0, g  # EA-s random for 20 generations, then every 2
        else:
            assert kinds["s"] == 30 * 5  # 30 newcomers × (best, worst, 3 random)


def test_every_newcomer_meets_the_best_and_the_worst() -> None:
    engine = Coevolution(small_config(), seed=4)
    while not any(".s." in r.id for r in engine.ask()):
        drive(engine, rounds=1)
    requests = engine.ask()
    assert requests[0].id.startswith("g0002.s.000.")  # start_generation = 2
    rows = [r for r in engine.population_snapshot() if r["population"] == "f"]
    fitness = [r["fitness"] for r in rows]
    best = rows[fitness.index(min(fitness))]["programs"]
    worst = rows[fitness.index(max(fitness))]["programs"]
    for r in requests:
        if r.id.endswith(".p0"):
            assert list(r.programs) == best
        if r.id.endswith(".p1"):
            assert list(r.programs) == worst
    per_newcomer = Counter(r.id.split(".p")[0] for r in requests)
    assert list(per_newcomer.values()) == [4, 4]  # steady_batch 2; best, worst, 2 random


def invariants(engine: Coevolution, config: EvolutionConfig) -> None:
    snapshot = engine.population_snapshot()
    programs = [r for r in snapshot if r["population"] == "f"]
    sync = [r for r in snapshot if r["population"] == "s"]
    assert len(sync) == (config.sync.population if config.sync.enabled else 1)
    assert len(programs) == (1 if config.fixed_program else config.programs.population)
    assert all(r["link"] is not None for r in programs)  # exactly one live partner each
    assert sum(r["linked"] for r in sync) == len(programs)
    for r in programs:
        assert r["depth"] <= config.programs.max_depth
    columns = {
        "population",
        "idx",
        "program",
        "size",
        "depth",
        "fitness",
        "link",
        "birth_generation",
    }
    for r in snapshot:  # what db.generations stores
        assert columns <= r.keys() and isinstance(r["program"], str)
    json.dumps(snapshot, allow_nan=False)
    json.dumps(engine.state(), allow_nan=False)


@pytest.mark.parametrize(
    "overrides",
    [
        {},
        {"sync__representation": "binary"},
        {"sync__model": "generational"},
        {"coevolution__relink_candidates": "all"},
        {"sync__steady_batch": 4, "programs__elitism": 2},
    ],
)
def test_invariants_hold_after_every_round(overrides: dict[str, object]) -> None:
    config = small_config(**overrides)
    engine = Coevolution(config, seed=5)
    while not engine.finished:
        drive(engine, rounds=1)
        invariants(engine, config)


def test_relinking_keeps_the_best_pairing() -> None:
    engine = Coevolution(small_config(), seed=6)
    while not any(".r." in r.id for r in engine.ask()):
        drive(engine, rounds=1)
    before = {
        r["idx"]: r["fitness"] for r in engine.population_snapshot() if r["population"] == "f"
    }
    requests = engine.ask()
    told = {r.id: hash_fitness(r) for r in requests}
    engine.tell(told)
    after = [r for r in engine.population_snapshot() if r["population"] == "f"]
    for row in after:
        tried = [v for k, v in told.items() if f".r.{row['idx']:04d}." in k]
        assert row["fitness"] == min([before[row["idx"]], *tried])


def test_offspring_inherit_a_parents_link() -> None:
    config = small_config(programs__crossover_p=0.0, programs__mutation_p=0.0, generations=3)
    engine = Coevolution(config, seed=7)
    drive(engine, rounds=1)  # generation 0 done (no EA-s rounds before start_generation 2)
    parents = {
        tuple(r["programs"]): r["link_uid"]
        for r in engine.population_snapshot()
        if r["population"] == "f"
    }
    engine.ask()  # breeds generation 1
    for row in engine.population_snapshot():
        if row["population"] == "f":
            assert parents[tuple(row["programs"])] == row["link_uid"]


def test_sync_disabled_runs_every_leg_forward_in_phase() -> None:
    config = small_config(sync__enabled=False, generations=4)
    engine = Coevolution(config, seed=8)
    seen = []
    while not engine.finished:
        requests = engine.ask()
        seen += requests
        engine.tell({r.id: hash_fitness(r) for r in requests})
    assert all(".f." in r.id for r in seen)
    assert {(r.reversed, r.phases) for r in seen} == {((False,) * 4, (0.0,) * 4)}


FIXED = "(* 0.8 (sin x))\n(* 0.5 (cos x))\n(sin (+ x 0.5))"


@pytest.mark.parametrize("model", ["steady", "generational"])
def test_fixed_program_spends_the_same_evaluations_in_both_models(model: str) -> None:
    config = small_config(
        fixed_program=FIXED,
        generations=5,
        sync__model=model,
        sync__population=8,
        sync__steady_batch=3,
    )
    engine = Coevolution(config, seed=9)
    seen = kinds_by_generation(engine)
    assert seen[0] == Counter({"i": 8})
    for g in range(1, 5):
        assert seen[g] == Counter({"s": 8}), (g, seen[g])  # one evaluation per newcomer
    assert engine.evaluations_used == 40
    programs = [r for r in engine.population_snapshot() if r["population"] == "f"]
    assert [row["programs"] for row in programs] == [
        ["(* 0.8 (sin x))", "(* 0.5 (cos x))", "(sin (+ x 0.5))"]
    ]


def test_evaluation_budget_stops_at_a_generation_end() -> None:
    config = small_config(
        fixed_program=FIXED, generations=100, max_evaluations=30, sync__population=8
    )
    engine = Coevolution(config, seed=9)
    drive(engine)
    assert engine.finished and engine.generation == 4 and engine.evaluations_used == 32


def test_generational_sync_replaces_the_whole_population() -> None:
    config = small_config(sync__model="generational", generations=4)
    engine = Coevolution(config, seed=10)
    uids = lambda: {r["uid"] for r in engine.population_snapshot() if r["population"] == "s"}  # noqa: E731
    drive(engine, rounds=1)
    drive(engine, rounds=1)
    old = uids()
    while engine.generation < 3:
        drive(engine, rounds=1)
    assert not old & uids()


def test_champion_is_the_best_pair_ever_told() -> None:
    engine = Coevolution(small_config(), seed=11)
    best = (float("inf"), "")
    while not engine.finished:
        requests = engine.ask()
        told = {r.id: hash_fitness(r) for r in requests}
        for rid, value in told.items():
            if value < best[0]:
                best = (value, rid)
        engine.tell(told)
    champion = engine.champion()
    assert champion is not None
    assert (champion.fitness, champion.request_id) == best
    assert champion.generation == int(best[1][1:5])
    assert set(champion.pair.to_payload()) == {"programs", "function_set", "reversed", "phases"}
    assert champion.sync_dict()["spec"].count(",") == 3
    assert hash_fitness(engine.champion()) == champion.fitness  # type: ignore[arg-type]


def test_generation_report_statistics() -> None:
    engine = Coevolution(small_config(), seed=12)
    reports = drive(engine)
    assert len(reports) == 8
    for report in reports:
        stats = report.stats
        json.dumps(report.to_dict(), allow_nan=False)
        for key in (
            "f_best",
            "f_mean",
            "f_worst",
            "s_best",
            "s_mean",
            "s_worst",
            "size_mean",
            "size_max",
            "depth_mean",
            "depth_max",
            "s_linked",
            "s_orphans",
            "evaluations",
            "evaluations_total",
        ):
            assert key in stats, key
        assert stats["f_best"] <= stats["f_mean"] <= stats["f_worst"]
        assert stats["s_linked"] + stats["s_orphans"] == 6
        assert stats["evaluations"] == report.evaluations
    assert reports[-1].evaluations_total == engine.evaluations_used
    assert sum(r.evaluations for r in reports) == engine.evaluations_used


def test_config_rejects_inconsistent_settings() -> None:
    with pytest.raises(ValueError, match="nothing to evolve"):
        small_config(fixed_program=FIXED, sync__enabled=False)
    with pytest.raises(ValueError, match="unknown function"):
        small_config(fixed_program="(exp x) x x")
    with pytest.raises(ValueError, match="unknown function set"):
        small_config(programs__function_set="nope")
    with pytest.raises(ValueError, match="init_max_depth"):
        small_config(programs__init_max_depth=9, programs__max_depth=6)
    with pytest.raises(ValueError):
        small_config(coevolution__relink_candidates=0)
