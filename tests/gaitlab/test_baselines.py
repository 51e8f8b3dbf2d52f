"""Baselines: random programs, CMA-ES over a sine gait, the reference gait; tiny budgets."""

from __future__ import annotations

import json
import math
import subprocess
from collections.abc import Iterator

import numpy as np
import pytest

from core.config import ExperimentConfig
from core.presets import build_preset
from dispatch.backends import LocalDispatcher
from gaitlab.app.baselines import (
    SINE_BOUNDS,
    SINE_JOB_FUNCTION,
    cma_search,
    decode_sine,
    random_items,
    random_search,
    reference,
)
from sim.sinegait import sine_parameter_count, sine_targets
from tests.scheduler.fleet import GAITLAB, ROOT

TINY = {"sim.duration": 0.5, "dispatch.batch_size": 2}


@pytest.fixture(scope="module")
def config() -> ExperimentConfig:
    return build_preset("crab-walk", TINY)


@pytest.fixture(scope="module")
def programs_pool() -> Iterator[LocalDispatcher]:
    pool = LocalDispatcher(2)
    yield pool
    pool.close()


@pytest.fixture(scope="module")
def sine_pool() -> Iterator[LocalDispatcher]:
    pool = LocalDispatcher(2, job_function=SINE_JOB_FUNCTION)
    yield pool
    pool.close()


def test_sine_targets_follow_the_parameterisation() -> None:
    legs = (0, 2)
    n = sine_parameter_count(legs)
    assert n == 3 * 3 * 2 + 1
    params = [0.0] * n
    params[0:3] = [0.5, 0.1, 0.0]  # leg 0 segment 0: amplitude, offset, phase
    params[3:6] = [3.0, 0.0, 0.0]  # leg 0 segment 1: clipped to the hinge range
    params[-1] = 0.5
    out = sine_targets(params, legs, steps=100, dt=0.01)
    assert out.shape == (100, 12)
    t = np.arange(100) * 0.01
    np.testing.assert_allclose(out[:, 0], 0.1 + 0.5 * np.sin(2 * math.pi * t / 0.5))
    assert np.abs(out[:, 1]).max() == pytest.approx(math.pi / 2)
    assert not out[:, 3:6].any() and not out[:, 9:12].any()  # inactive legs 1 and 3
    with pytest.raises(ValueError, match="expected"):
        sine_targets(params[:-1], legs, steps=10, dt=0.01)


def test_decode_sine_stays_in_the_bounds() -> None:
    low = decode_sine([0.0] * 4)
    high = decode_sine([1.0] * 3 + [2.0])  # outside the box is clipped
    assert low == [SINE_BOUNDS[k][0] for k in ("amplitude", "offset", "phase", "period")]
    assert high == [SINE_BOUNDS[k][1] for k in ("amplitude", "offset", "phase", "period")]


def test_random_items_are_seeded_engine_style_pairs(config: ExperimentConfig) -> None:
    first = random_items(config, 5, seed=4)
    assert first == random_items(config, 5, seed=4)
    assert first != random_items(config, 5, seed=5)
    for item in first:
        assert len(item["programs"]) == 3 and item["function_set"] == "gaitlab-1"
        assert len(item["reversed"]) == 4 and all(0 <= p < 1 for p in item["phases"])
    one_leg = random_items(build_preset("one-leg", TINY), 2, seed=4)
    assert all(i["phases"] == [0.0] * 4 and i["reversed"] == [False] * 4 for i in one_leg)


def test_random_search_uses_the_fleet_evaluation(
    config: ExperimentConfig, programs_pool: LocalDispatcher
) -> None:
    from core.records import EvaluationSetup
    from evolution.records import Pair
    from worker.jobs import evaluate_pair

    result = random_search(config, 6, seed=2, dispatcher=programs_pool)
    assert result.evaluations == 6 and len(result.curve) == 6
    assert result.curve == sorted(result.curve, reverse=True)  # best so far, never worse
    assert result.best_fitness == result.curve[-1]
    # The best candidate scores the same through the fleet's own job function.
    setup = EvaluationSetup.from_config(config)
    again = evaluate_pair("x", Pair.from_payload(result.best), setup)
    assert again.fitness == result.best_fitness
    assert result.to_dict()["distance"] == result.measurements["distance"]
    assert "trajectory" not in result.to_dict()["measurements"]


def test_cma_spends_exactly_the_budget(
    config: ExperimentConfig, sine_pool: LocalDispatcher
) -> None:
    result = cma_search(config, 7, seed=3, dispatcher=sine_pool, popsize=4)  # 4 + 3 (partial)
    assert result.evaluations == 7
    assert result.best["generations"] == 2 and result.best["dims"] == 37
    assert len(result.best["params"]) == 37
    assert math.isfinite(result.best_fitness) and result.best_fitness == min(result.curve)


def test_reference_is_the_hand_written_gait(
    config: ExperimentConfig, sine_pool: LocalDispatcher
) -> None:
    from sim.reference import reference_targets
    from sim.runner import run_episode

    result = reference(config, dispatcher=sine_pool)
    direct = run_episode(
        reference_targets("crab", config.sim),
        robot=config.robot,
        task=config.task,
        sim=config.sim,
        arena=config.arena,
    )
    assert result.evaluations == 1
    assert result.best_fitness == direct.fitness
    assert result.measurements["distance"] == direct.distance


@pytest.mark.slow
def test_baseline_command_prints_json(gaitlab_env: dict[str, str]) -> None:
    done = subprocess.run(
        [
            GAITLAB,
            "baseline",
            "reference",
            "--task",
            "lizard-walk",
            "--set",
            "sim.duration=0.5",
            "--json",
        ],
        env={**gaitlab_env, "GAITLAB_LOCAL_WORKERS": "1"},
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    data = json.loads(done.stdout)
    assert data["method"] == "reference" and data["task"] == "lizard-walk"
    assert data["evaluations"] == 1 and data["best"] == {"reference": "lizard"}
    bad = subprocess.run(
        [GAITLAB, "baseline", "annealing"],
        env=gaitlab_env,
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert bad.returncode == 2 and "unknown baseline" in bad.stderr
