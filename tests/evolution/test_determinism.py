"""Same seed, same run: whatever the order of results and wherever the engine was restored."""

from __future__ import annotations

import json
from typing import Any

import numpy as np
import pytest

from evolution.config import EvolutionConfig
from evolution.engine import Coevolution
from tests.evolution.support import drive, hash_fitness, small_config

CONFIGS = {
    "rational": small_config(),
    "binary": small_config(sync__representation="binary"),
    "generational": small_config(sync__model="generational", coevolution__relink_every=2),
    "fixed": small_config(
        fixed_program="(sin x) (cos x) (* x 0.1)", sync__population=6, sync__steady_batch=2
    ),
}


def transcript(engine: Coevolution, order: Any = None) -> tuple[list[list[dict[str, Any]]], str]:
    asks: list[list[dict[str, Any]]] = []
    while not engine.finished:
        requests = engine.ask()
        asks.append([r.to_payload() for r in requests])
        ids = [r.id for r in requests]
        if order is not None:
            ids = order(ids)
        engine.tell({i: hash_fitness(next(r for r in requests if r.id == i)) for i in ids})
    return asks, json.dumps(engine.state(), sort_keys=True)


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_same_seed_same_run(name: str) -> None:
    a = transcript(Coevolution(CONFIGS[name], seed=21))
    b = transcript(Coevolution(CONFIGS[name], seed=21))
    assert a == b
    c = transcript(Coevolution(CONFIGS[name], seed=22))
    assert c[1] != a[1]


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_order_of_results_does_not_matter(name: str) -> None:
    rng = np.random.default_rng(0)
    straight = transcript(Coevolution(CONFIGS[name], seed=5))
    shuffled = transcript(
        Coevolution(CONFIGS[name], seed=5), order=lambda ids: list(rng.permutation(ids))
    )
    assert shuffled == straight


def through_json(engine: Coevolution) -> Coevolution:
    return Coevolution.restore(json.loads(json.dumps(engine.state(), allow_nan=False)))


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_restore_anywhere_continues_bit_for_bit(name: str) -> None:
    """Restored after every tell and between ask and tell (mid-round) of every round."""
    reference = transcript(Coevolution(CONFIGS[name], seed=8))
    engine = Coevolution(CONFIGS[name], seed=8)
    asks: list[list[dict[str, Any]]] = []
    step = 0
    while not engine.finished:
        if step % 2 == 0:
            engine = through_json(engine)  # at a round boundary (nothing asked yet)
        requests = engine.ask()
        if step % 3 == 0:
            engine = through_json(engine)  # mid-round: asked, not told
            assert [r.to_payload() for r in engine.ask()] == [r.to_payload() for r in requests]
        asks.append([r.to_payload() for r in requests])
        engine.tell({r.id: hash_fitness(r) for r in requests})
        step += 1
    assert (asks, json.dumps(engine.state(), sort_keys=True)) == reference


def test_restored_state_is_identical_state() -> None:
    engine = Coevolution(CONFIGS["rational"], seed=3)
    seen: set[str] = set()
    for _ in range(12):
        restored = through_json(engine)
        state = json.dumps(engine.state(), sort_keys=True)
        assert json.dumps(restored.state(), sort_keys=True) == state
        assert restored.population_snapshot() == engine.population_snapshot()
        assert restored.champion() == engine.champion()
        seen.add(state)
        used = engine.evaluations_used
        drive(engine, rounds=1)
        assert engine.evaluations_used > used  # each round moves the engine on
    assert len(seen) == 12  # twelve distinct states were compared, not one twelve times


def test_restore_rejects_foreign_states() -> None:
    from evolution.exceptions import EngineError

    with pytest.raises(EngineError, match="not a gaitlab-coevolution-1 state"):
        Coevolution.restore({"format": "something else"})


def test_state_carries_config_rng_populations_links_and_counters() -> None:
    engine = Coevolution(EvolutionConfig(), seed=1)
    state = engine.state()
    for key in ("config", "rng", "programs", "sync", "counters", "pending", "champion", "seed"):
        assert key in state
    assert len(state["programs"]) == 500 and len(state["sync"]) == 40
    assert all(isinstance(v, str) for v in state["rng"]["state"].values())
