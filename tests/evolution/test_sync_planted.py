"""EA-s alone (a fixed program, the sync experiment) finds a planted synchronisation, both
models and both representations, and does no worse with ten times the evaluations."""

from __future__ import annotations

import numpy as np
import pytest

from evolution.config import EvolutionConfig
from evolution.engine import Coevolution

PROGRAM = "(sin x)\n(cos x)\n(* 0.5 (sin x))"
Genome = tuple[tuple[bool, ...], tuple[float, ...]]


def sync_config(model: str, representation: str, budget: int) -> EvolutionConfig:
    """The sync preset's engine settings (one fixed program, EA-s breeding from generation
    0) at the small scale's 240-evaluation population of 16."""
    return EvolutionConfig.model_validate(
        {
            "generations": 100_000,
            "programs": {"population": 1},
            "fixed_program": PROGRAM,
            "max_evaluations": budget,
            "sync": {
                "population": 16,
                "offspring": 16,
                "model": model,
                "representation": representation,
                # Two bits a phase: the thesis's ten leave Hamming cliffs (0111... against
                # 1000...) that one bit flip cannot cross, so an exact hit is luck, not search.
                "phase_bits": 2,
                "start_generation": 0,
                "breed_every": 1,
            },
            "coevolution": {"relink_every": 1},
        }
    )


def distance(genome: Genome, planted: Genome) -> float:
    """Flag mismatches plus the summed circular phase distance: 0 only at the planted one."""
    flags = sum(a != b for a, b in zip(genome[0], planted[0], strict=True))
    gaps = (abs(a - b) % 1.0 for a, b in zip(genome[1], planted[1], strict=True))
    return float(flags + sum(min(d, 1.0 - d) for d in gaps))


def run(model: str, representation: str, budget: int, seed: int) -> tuple[float, float]:
    """(the last generation's best EA-s fitness, the champion's) on the seed's planted genome."""
    config = sync_config(model, representation, budget)
    codec = config.sync.codec()
    planted = codec.decode(codec.random(np.random.default_rng([7919, seed])))
    engine = Coevolution(config, seed)
    final = np.inf
    while not engine.finished:
        requests = engine.ask()
        report = engine.tell({r.id: distance((r.reversed, r.phases), planted) for r in requests})
        if report is not None:
            final = float(report.stats["s_best"])
    champion = engine.champion()
    assert champion is not None and engine.evaluations_used == budget
    return final, champion.fitness


# Seeds whose planted genome the 2400-evaluation run finds (bench/sync_planted.py measures
# the share over 30 seeds); the 240-evaluation run of each ends short of it.
@pytest.mark.parametrize(
    ("model", "representation", "seed"),
    [
        ("steady", "rational", 2),
        ("steady", "binary", 1),
        ("generational", "rational", 2),
        ("generational", "binary", 2),
    ],
)
def test_ea_s_reaches_the_planted_optimum_and_gains_with_budget(
    model: str, representation: str, seed: int
) -> None:
    small, _ = run(model, representation, 240, seed)
    large, champion = run(model, representation, 2400, seed)
    assert champion == 0.0 and large == 0.0
    assert large <= small
    assert small > 0.0  # the small budget is short of it: the budget is what finds it
