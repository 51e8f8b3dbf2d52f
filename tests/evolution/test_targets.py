"""Target arrays: shape and column layout, the phase formula, protection, no non-finite."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from evolution.functions import DEFAULT_FUNCTION_SET, get_function_set
from evolution.lisp import format_tree, parse_tree
from evolution.operators import generate_half_and_half
from evolution.records import Pair
from evolution.targets import (
    JOINT_LIMIT,
    evaluate_tree,
    leg_phases,
    pair_targets,
    sanitize,
    tree_targets,
)

FORWARD = (False, False, False, False)


def pair(programs: list[str], reversed_: tuple[bool, ...], phases: tuple[float, ...]) -> Pair:
    return Pair(tuple(programs), DEFAULT_FUNCTION_SET, tuple(reversed_), tuple(phases))


ZERO = (0.0, 0.0, 0.0, 0.0)


def expected_phase(k: int, dt: float, period: float, reversed_: bool, shift: float) -> float:
    s = -1.0 if reversed_ else 1.0
    u = s * (k * dt) / period + shift
    return 2 * math.pi * (u - math.floor(u))


def test_shape_columns_and_the_phase_formula() -> None:
    reversed_ = (False, True, False, True)
    shifts = (0.0, 0.25, 0.5, 0.75)
    trees = [parse_tree("(* 0.1 x)"), parse_tree("(* -0.2 x)"), parse_tree("0.3")]
    out = pair_targets(
        pair([format_tree(t) for t in trees], reversed_, shifts), steps=1000, dt=0.01, period=1.0
    )
    assert out.shape == (1000, 12) and out.dtype == np.float64
    for leg in range(4):
        for k in (0, 1, 37, 99, 100, 999):
            x = expected_phase(k, 0.01, 1.0, reversed_[leg], shifts[leg])
            assert out[k, leg * 3 + 0] == pytest.approx(0.1 * x, abs=1e-12)
            assert out[k, leg * 3 + 1] == pytest.approx(-0.2 * x, abs=1e-12)
            assert out[k, leg * 3 + 2] == 0.3


def test_phases_lie_in_zero_two_pi_and_repeat_every_period() -> None:
    x = leg_phases(
        (False, True, False, True), (0.0, 0.5, 1 / 3, 0.9), steps=1000, dt=0.01, period=1.0
    )
    assert x.shape == (4, 1000)
    assert (x >= 0).all() and (x < 2 * math.pi).all()
    assert np.allclose(x[:, :100], x[:, 100:200], atol=1e-9)
    slow = leg_phases(FORWARD, ZERO, steps=400, dt=0.01, period=2.0)
    assert slow[0, 100] == pytest.approx(math.pi)


def test_reversed_leg_runs_the_cycle_backwards() -> None:
    x = leg_phases((False, True, False, False), ZERO, steps=3, dt=0.01, period=1.0)
    assert x[1, 1] == pytest.approx(2 * math.pi * 0.99)
    assert x[0, 1] == pytest.approx(2 * math.pi * 0.01)


def test_protected_division_and_sanitising() -> None:
    x = np.linspace(0, 2 * math.pi, 50)
    assert (evaluate_tree(parse_tree("(/ x 0.0)"), x) == 1.0).all()
    assert (evaluate_tree(parse_tree("(/ x 1e-7)"), x) == 1.0).all()
    assert (evaluate_tree(parse_tree("(/ 1.0 (- x x))"), x) == 1.0).all()
    assert evaluate_tree(parse_tree("(/ x 2e-6)"), x)[1] == pytest.approx(x[1] / 2e-6)
    raw = evaluate_tree(parse_tree("(sin (* 1e300 (* 1e300 x)))"), x)
    assert np.isnan(raw[1:]).all()
    clean = sanitize(np.array([np.nan, np.inf, -np.inf, 3.0, -3.0, 0.5]))
    assert clean.tolist() == [0.0, JOINT_LIMIT, -JOINT_LIMIT, JOINT_LIMIT, -JOINT_LIMIT, 0.5]


def test_nothing_non_finite_leaves() -> None:
    programs = [
        "(* 1e300 (* 1e300 x))",
        "(sin (* 1e300 (* 1e300 x)))",
        "(- 0.0 (* 1e300 (* 1e300 x)))",
    ]
    out = pair_targets(pair(programs, FORWARD, ZERO), steps=100, dt=0.01, period=1.0)  # x = 0 once
    assert np.isfinite(out).all()
    assert out[0, 0] == 0.0 and (out[1:, 0] == JOINT_LIMIT).all()
    assert (out[1:, 1] == 0.0).all()  # sin(inf) is nan, nan becomes 0
    assert (out[1:, 2] == -JOINT_LIMIT).all()


def test_inactive_legs_and_missing_segments_are_zero() -> None:
    out = pair_targets(
        pair(["(+ x 1.0)"], FORWARD, ZERO), steps=50, dt=0.01, period=1.0, active_legs=(1,)
    )
    assert (out[:, 3] != 0).any()
    active = {3}
    assert all((out[:, c] == 0).all() for c in range(12) if c not in active)


def test_constant_trees_broadcast() -> None:
    out = evaluate_tree(parse_tree("(sin 1.0)"), np.zeros(7))
    assert out.shape == (7,) and (out == math.sin(1.0)).all()
    assert evaluate_tree(parse_tree("x"), np.arange(3.0)).tolist() == [0.0, 1.0, 2.0]


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from(["gaitlab-1", "gaitlab-2"]))
def test_evaluating_on_distinct_phases_changes_nothing(seed: int, name: str) -> None:
    rng = np.random.default_rng(seed)
    fs = get_function_set(name)
    trees = [generate_half_and_half(rng, fs, 2, 6, (-1.0, 1.0)) for _ in range(3)]
    reversed_ = tuple(bool(b) for b in rng.random(4) < 0.5)
    shifts = tuple(float(s) for s in rng.integers(0, 11, 4) / 11)
    fast = tree_targets(trees, reversed_, shifts, steps=1000, dt=0.01, period=1.0)
    x = leg_phases(reversed_, shifts, steps=1000, dt=0.01, period=1.0)
    for leg in range(4):
        for j, tree in enumerate(trees):
            naive = sanitize(evaluate_tree(tree, x[leg]))
            assert np.array_equal(fast[:, leg * 3 + j], naive)


def test_pair_targets_validates_its_inputs() -> None:
    with pytest.raises(ValueError, match="4 values"):
        pair_targets(pair(["x", "x", "x"], (False,) * 3, ZERO), steps=10, dt=0.01, period=1.0)
    with pytest.raises(ValueError, match="at most 3"):
        pair_targets(pair(["x"] * 4, FORWARD, ZERO), steps=10, dt=0.01, period=1.0)
