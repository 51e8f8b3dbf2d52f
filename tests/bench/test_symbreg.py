"""bench/symbreg.py's machinery on a tiny budget, and gaitlab's EA-f on a planted target."""

from __future__ import annotations

import random

import numpy as np
import pytest
from deap import gp

from bench.symbreg import PROFILES, compare, gaitlab_config, one_run, run_gaitlab
from bench.symbreg_deap import PSET, deap_to_lisp, deap_values
from bench.symbreg_problems import ERROR_CAP, PROBLEMS, Problem, score
from evolution.lisp import parse_tree
from evolution.targets import evaluate_tree

GRID = np.arange(-10, 10, dtype=np.float64) / 10.0


@pytest.mark.parametrize("engine", ["deap", "gaitlab-r1", "gaitlab"])
def test_a_tiny_run_of_each_engine_is_seeded_and_scored(engine: str) -> None:
    task = (engine, "quartic", "thesis", 20, 2, 5)
    first, again = one_run(task), one_run(task)
    first.pop("cpu_s"), again.pop("cpu_s")
    assert first == again
    # Generation 0 plus two bred: every program of three populations is scored (DEAP
    # evaluates only the changed ones after the first).
    assert 20 < first["evaluations"] <= 60 if engine == "deap" else first["evaluations"] == 60
    program = parse_tree(first["best_program"]) if engine != "deap" else None
    if program is not None:
        found = score(evaluate_tree(program, GRID), PROBLEMS["quartic"])
        assert found.error == first["best_error"]
    assert 0 <= first["max_hits"] <= 20 and first["success"] == (first["max_hits"] == 20)


def test_gaitlab_finds_a_planted_target_exactly() -> None:
    planted = Problem("planted", "x^2 + x", GRID, GRID**2 + GRID, "test")
    config = gaitlab_config(
        PROFILES["thesis"], population=50, generations=4, bloat_r=1.0, max_size=100_000
    )
    tracker = run_gaitlab(planted, config, seed=1)
    assert tracker.success and tracker.first_success is not None
    assert tracker.best_error < 1e-12
    found = evaluate_tree(parse_tree(tracker.best_program), GRID)
    np.testing.assert_allclose(found, GRID**2 + GRID, atol=1e-12)


def _same_score(text_tree: gp.PrimitiveTree, problem: Problem) -> None:
    ours = score(evaluate_tree(parse_tree(deap_to_lisp(text_tree)), problem.points), problem)
    theirs = score(deap_values(text_tree, problem.points), problem)
    assert ours == theirs, str(text_tree)


def test_the_two_fitness_functions_agree_on_the_same_programs() -> None:
    random.seed(7)
    for problem in PROBLEMS.values():
        for _ in range(50):
            _same_score(gp.PrimitiveTree(gp.genHalfAndHalf(PSET, 1, 5)), problem)


def test_protected_division_and_overflow_score_alike() -> None:
    problem = PROBLEMS["quartic"]
    # x / (x - x) is 1 in both (gaitlab-1's protected division), and a tiny divisor too.
    for text in ("pdiv(x, sub(x, x))", "pdiv(x, mul(x, 1e-07))", "pdiv(1.0, 0.5)"):
        _same_score(gp.PrimitiveTree.from_string(text, PSET), problem)
    assert score(np.ones(20), problem) == score(
        deap_values(gp.PrimitiveTree.from_string("pdiv(x, sub(x, x))", PSET), GRID), problem
    )
    # Values that overflow to inf and nan get the cap in both.
    huge = "mul(mul(mul(1e200, 1e200), x), x)"
    _same_score(gp.PrimitiveTree.from_string(huge, PSET), problem)
    assert score(np.full(20, np.inf), problem).error == ERROR_CAP
    assert score(np.full(20, np.nan), problem) == score(np.full(20, np.nan), problem)


def test_the_comparison_is_one_sided_against_gaitlab() -> None:
    good = [{"success": True, "best_error": 0.0}] * 10
    bad = [{"success": False, "best_error": 1.0}] * 10
    worse = compare(bad, good)
    assert worse["fisher_worse"] < 1e-4 and worse["mwu_worse"] < 1e-3
    better = compare(good, bad)
    assert better["fisher_worse"] == pytest.approx(1.0) and better["mwu_worse"] > 0.99
    assert better["fisher_two_sided"] == pytest.approx(worse["fisher_two_sided"])
