"""The reproduction's plan: scales, experiments, their configs and the evaluations they need."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from core.config import ExperimentConfig
from core.presets import build_preset

__all__ = [
    "PAPER",
    "SCALES",
    "Experiment",
    "Scale",
    "count_evaluations",
    "estimate",
    "experiments",
]

PAPER = {"walk": (500, 200), "limb": (160, 140)}  # thesis 7: EA-f population x generations

_WALK_SYNC = {
    "sync.start_generation": 2,
    "sync.breed_every": 2,
    "sync.random_partners": 1,
    "coevolution.relink_every": 5,
    "coevolution.relink_candidates": 2,
}


@dataclass(frozen=True)
class Scale:
    """How big every experiment of one reproduction is (the one place scales are defined)."""

    name: str
    description: str
    common: Mapping[str, Any]  # every run and baseline (episode length, batch size)
    walk: Mapping[str, Any]  # crab-walk, lizard-walk and their ablations
    limb: Mapping[str, Any]  # one-leg, two-legs
    sync: Mapping[str, Any]  # each sync run (steady and generational alike)
    sync_budget: int  # evaluations of each sync run (evolution.max_evaluations)
    gif_fps: float = 10.0
    # crab-walk-long: the headline experiment again with these overrides on top of `walk`
    # (more generations), judged against crab-walk's reference gait; empty leaves it out.
    long_walk: Mapping[str, Any] = field(default_factory=dict)


SCALES: dict[str, Scale] = {
    s.name: s
    for s in (
        Scale(
            "tiny",
            "test scale: half-second episodes, populations of 4-6, 2 generations",
            {"sim.duration": 0.5, "dispatch.batch_size": 2},
            {
                "programs.population": 6,
                "generations": 2,
                "sync.population": 4,
                "sync.start_generation": 1,
                "sync.breed_every": 1,
                "sync.offspring": 2,
                "sync.random_partners": 1,
                "coevolution.relink_every": 2,
                "coevolution.relink_candidates": 2,
            },
            {
                "programs.population": 4,
                "generations": 2,
                "sync.population": 4,
                "sync.start_generation": 1,
                "sync.offspring": 2,
                "sync.random_partners": 1,
                "coevolution.relink_every": 0,
            },
            {"generations": 4, "sync.population": 4, "sync.offspring": 4},
            sync_budget=8,
            gif_fps=4.0,
            long_walk={"generations": 3},
        ),
        Scale(
            "small",
            "2-core scale: 10 s episodes (as the thesis), EA-f 60 x 20 generations on the "
            "walks (crab-walk-long: 60 x 40), 40 x 12 on one-leg and two-legs, EA-s 16; "
            "sync 16 x 240 evaluations",
            {"dispatch.batch_size": 4},
            {
                "programs.population": 60,
                "generations": 20,
                "sync.population": 16,
                "sync.offspring": 8,
                **_WALK_SYNC,
            },
            {
                "programs.population": 40,
                "generations": 12,
                "sync.population": 12,
                "sync.offspring": 6,
                **_WALK_SYNC,
                "coevolution.relink_every": 0,
            },
            {"generations": 200, "sync.population": 16, "sync.offspring": 16},
            sync_budget=240,
            long_walk={"generations": 40},
        ),
        Scale(
            "paper",
            "thesis scale: EA-f 500 x 200 generations (160 x 140 on one-leg, two-legs), "
            "EA-s 40, sync 40 x 60 generations; weeks of CPU on 2 cores",
            {"dispatch.batch_size": 8},
            {},
            {},
            {"generations": 100_000},
            sync_budget=2400,
        ),
    )
}


@dataclass(frozen=True)
class Experiment:
    """One gaitlab run of the reproduction."""

    key: str
    preset: str
    title: str
    overrides: Mapping[str, Any] = field(default_factory=dict)
    baselines: bool = False
    gif: bool = True


def experiments(scale: Scale) -> list[Experiment]:
    """The co-evolution runs besides sync (which needs the crab-walk champion first)."""
    walk, limb = dict(scale.walk), dict(scale.limb)
    extra = []
    if scale.long_walk:
        extra.append(
            Experiment(
                "crab-walk-long",
                "crab-walk",
                f"crab-walk continued to {scale.long_walk.get('generations', '?')} "
                "generations (same seed: its first generations are crab-walk's, bit for bit, "
                "and their evaluations come from the cache)",
                {**walk, **scale.long_walk},
                False,  # the same desk and task: crab-walk's reference gait is its yardstick
            )
        )
    return [
        Experiment("one-leg", "one-leg", "one leg reaches a point", limb),
        Experiment("two-legs", "two-legs", "two leg tips touch above the body", limb),
        Experiment("crab-walk", "crab-walk", "crab walks sideways (0.8-1.2 band)", walk, True),
        Experiment(
            "crab-walk-no-posture",
            "crab-walk",
            "crab-walk without the posture penalty",
            {**walk, "task.posture_weight": 0.0},
        ),
        Experiment(
            "lizard-walk", "lizard-walk", "lizard walks forward (drift measure)", walk, True
        ),
        Experiment(
            "lizard-walk-no-drift",
            "lizard-walk",
            "lizard-walk without the drift measure",
            {**walk, "task.drift_weight": 0.0},
        ),
        *extra,
    ]


def _config(
    scale: Scale, preset: str, overrides: Mapping[str, Any], seed: int, name: str
) -> ExperimentConfig:
    """One run's config: the preset, the scale's common settings, then its own overrides."""
    return build_preset(preset, {**scale.common, **overrides, "seed": seed, "name": name})


def _placeholder_program(config: ExperimentConfig, seed: int) -> str:
    """A small random program in LISP text: a stand-in for the sync runs' fixed program.

    The sync runs fix the crab-walk champion, which exists only once crab-walk has run, so
    the estimate made before it counts their evaluations with this program instead.
    """
    import numpy as np

    from evolution.functions import get_function_set
    from evolution.lisp import format_tree
    from evolution.operators import random_program

    p = config.evolution.programs
    trees = random_program(
        np.random.default_rng(seed),
        get_function_set(p.function_set),
        p.segments,
        2,
        3,
        (p.erc_low, p.erc_high),
    )
    return "\n".join(format_tree(t) for t in trees)


def _sync_config(scale: Scale, program: str, model: str, seed: int) -> ExperimentConfig:
    """One sync run: `program` fixed, the EA-s `model` evolving on an evaluation budget."""
    overrides = {
        **scale.sync,
        "fixed_program": program,
        "sync.model": model,
        "max_evaluations": scale.sync_budget,
    }
    return _config(scale, "sync", overrides, seed, f"reproduce-sync-{model}-s{seed}")


def count_evaluations(config: ExperimentConfig) -> int:
    """The evaluations the engine asks for this config (a dry run with made-up fitness)."""
    import numpy as np

    from evolution.engine import Coevolution

    engine = Coevolution(config.evolution, config.seed)
    rng = np.random.default_rng(0)
    while not engine.finished:
        requests = engine.ask()
        if not requests:
            break
        engine.tell({r.id: float(rng.uniform(0, 10)) for r in requests})
    return int(engine.evaluations_used)


def estimate(
    scale: Scale, seeds: int, seed: int = 1, *, episode_seconds: float = 0.5, workers: int = 2
) -> dict[str, Any]:
    """Episodes and wall time of a reproduction, from the engine's exact evaluation counts
    and a measured cost per 10 s episode (`episode_seconds`) on `workers` cores."""
    rows: list[tuple[str, int]] = []
    for exp in experiments(scale):
        config = _config(scale, exp.preset, exp.overrides, seed, exp.key)
        n = count_evaluations(config)
        rows.append((exp.key, n))
        if exp.baselines:
            rows += [(f"{exp.key} random", n), (f"{exp.key} cma", n), (f"{exp.key} reference", 1)]
    base = _config(scale, "crab-walk", scale.walk, seed, "placeholder")
    program = _placeholder_program(base, seed)
    for model in ("steady", "generational"):
        n = count_evaluations(_sync_config(scale, program, model, seed))
        rows.append((f"sync {model} x{seeds}", n * seeds))
    duration = base.sim.duration
    episodes = sum(n for _, n in rows)
    seconds = episodes * episode_seconds * duration / 10.0 / max(workers, 1)
    return {
        "rows": rows,
        "episodes": episodes,
        "episode_seconds": episode_seconds,
        "duration": duration,
        "workers": workers,
        "seconds": seconds,
    }


def _scale_ratio(scale: Scale, configs: Mapping[str, ExperimentConfig]) -> str:
    """How this reproduction's budgets compare with the thesis's, for the README."""
    paper = PAPER["walk"][0] * PAPER["walk"][1]

    def share(key: str) -> str:
        e = configs[key].evolution
        pop, gen = e.programs.population, e.generations
        return f"EA-f {pop} x {gen} generations, {pop * gen / paper:.2%}"

    long = f" ({share('crab-walk-long')} on crab-walk-long)" if "crab-walk-long" in configs else ""
    return (
        f"{share('crab-walk')} of the thesis's {paper} individual-generations on the walks"
        f"{long}; sync {scale.sync_budget} evaluations per run (thesis: 40 x 60 = 2400)"
    )
