"""The whole co-evolution on the physics-free task: it learns, bloat control works, and the
synchronisation experiment recovers the phases."""

from __future__ import annotations

import numpy as np
import pytest

from evolution.config import EvolutionConfig
from evolution.records import PairRequest
from evolution.surrogate import (
    SURROGATE_PHASES,
    SURROGATE_PROGRAMS,
    SURROGATE_REVERSED,
    run_surrogate,
    surrogate_fitness,
)


def config(**programs: object) -> EvolutionConfig:
    return EvolutionConfig.model_validate(
        {
            "programs": {"population": 100, **programs},
            "sync": {
                "population": 10,
                "start_generation": 5,
                "offspring": 6,
                "steady_batch": 6,
                "random_partners": 2,
            },
            "coevolution": {"relink_every": 10, "relink_candidates": 3},
        }
    )


def test_the_target_pair_scores_zero_and_others_do_not() -> None:
    exact = PairRequest("t", SURROGATE_PROGRAMS, "gaitlab-1", SURROGATE_REVERSED, SURROGATE_PHASES)
    assert surrogate_fitness(exact) == 0.0
    shifted = PairRequest(
        "t", SURROGATE_PROGRAMS, "gaitlab-1", SURROGATE_REVERSED, (0.0, 0.5, 0.5, 0.25)
    )
    assert surrogate_fitness(shifted) > 0.05


@pytest.mark.slow
def test_coevolution_improves_clearly_over_thirty_generations() -> None:
    run = run_surrogate(config(), seed=3, generations=30)
    assert len(run.reports) == 30
    first, last = run.reports[0].stats["f_best"], run.best[-1]
    assert last < 0.5 * first, (first, last)
    assert all(
        b >= a for a, b in zip(run.best[1:], run.best, strict=False)
    )  # champion never worsens
    assert run.reports[-1].stats["s_best"] <= run.reports[0].stats["s_best"]


@pytest.mark.slow
def test_proportional_tournament_keeps_trees_smaller() -> None:
    sizes = {}
    for r in (1.0, 0.5):
        runs = [run_surrogate(config(bloat_r=r), seed=s, generations=20) for s in (1, 2)]
        sizes[r] = np.mean([run.reports[-1].stats["size_mean"] for run in runs])
    assert sizes[0.5] < 0.6 * sizes[1.0], sizes


@pytest.mark.slow
def test_sync_experiment_steady_state_recovers_the_synchronisation() -> None:
    fixed = "\n".join(SURROGATE_PROGRAMS)
    finals = {}
    for model in ("steady", "generational"):
        values = []
        for seed in range(4):
            cfg = EvolutionConfig.model_validate(
                {"fixed_program": fixed, "sync": {"model": model, "steady_batch": 8}}
            )
            run = run_surrogate(cfg, seed=seed, generations=25)
            assert run.engine.evaluations_used == 40 * 25  # equal budgets
            values.append(run.reports[-1].stats["s_best"])
        finals[model] = values
    # Thesis 7.2.4: steady state nearly recovers the original synchronisation (here one
    # run finds it exactly), generational ends worse on the same number of evaluations.
    assert min(finals["steady"]) == 0.0
    assert np.median(finals["steady"]) < 0.05
    assert np.median(finals["steady"]) < np.median(finals["generational"])
