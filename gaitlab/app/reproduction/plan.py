"""The reproduction's plan: scales, experiments, the ablation and their configs."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from core.config import ExperimentConfig
from core.presets import build_preset
from evolution.config import EvolutionConfig
from sim.config import RobotConfig

__all__ = [
    "MAX_JOINT_VELOCITY",
    "PAPER",
    "RECORD_SETTINGS",
    "SCALES",
    "THESIS_SETTINGS",
    "Experiment",
    "Scale",
    "SyncSetting",
    "count_evaluations",
    "experiments",
    "setting",
]

PAPER = {"walk": (500, 200), "limb": (160, 140)}  # thesis 7: EA-f population x generations

# The servo speed cap "off": the largest max_joint_velocity RobotConfig accepts (rad/s).
MAX_JOINT_VELOCITY = float(
    next(m.le for m in RobotConfig.model_fields["max_joint_velocity"].metadata if hasattr(m, "le"))
)

_WALK_SYNC = {
    "sync.start_generation": 2,
    "sync.breed_every": 2,
    "sync.random_partners": 1,
    "coevolution.relink_every": 5,
    "coevolution.relink_candidates": 2,
}

# The sync experiment as the thesis ran it (7.2.4: 40 individuals; 40 x 60 evaluations): the
# sync preset's population, stopped by the budget, not by a generation count.
THESIS_SYNC: Mapping[str, Any] = {"generations": 100_000}


@dataclass(frozen=True)
class SyncSetting:
    """One budget of the sync experiment: its part is `sync-<budget>`."""

    budget: int  # evaluations of each sync run (evolution.max_evaluations)
    overrides: Mapping[str, Any]
    # Seeds per model at least (parts.part_seeds); 0: the reproduction's --seeds. Short
    # sync runs are cheap, and 10 vs 10 seeds lets the effect-size rule decide (rules.py).
    seeds: int = 0

    @property
    def part(self) -> str:
        return f"sync-{self.budget}"


@dataclass(frozen=True)
class Scale:
    """How big every experiment of one reproduction is (the one place scales are defined)."""

    name: str
    description: str
    common: Mapping[str, Any]  # every run and baseline (episode length, batch size)
    walk: Mapping[str, Any]  # crab-walk, lizard-walk and their ablations
    limb: Mapping[str, Any]  # one-leg, two-legs
    syncs: tuple[SyncSetting, ...]  # the sync experiment's budgets, each a part
    gif_fps: float = 10.0
    # crab-walk-long: the headline experiment again with these overrides on top of `walk`
    # (more generations), judged against crab-walk's reference gait; empty leaves it out.
    long_walk: Mapping[str, Any] = field(default_factory=dict)
    # The parts this scale has (empty: every part) and the baselines its baseline parts
    # run (empty: all of parts.BASELINE_METHODS), for a scale that repeats a few parts at
    # a larger budget.
    only_parts: tuple[str, ...] = ()
    baseline_methods: tuple[str, ...] = ()


# The thesis's co-evolution schedule (5.3.1, 5.3.2: EA-s breeds from EA-f generation 20,
# every 2 generations; the local search every 20) at the small scale's population sizes.
# The thesis breeds 30 EA-s newcomers of 40; with 16 gaitlab breeds 8, as at small scale,
# and keeps the config's defaults for the partners tried (3 random besides the best and the
# worst, 5 candidates in the local search): the thesis gives no number for either.
_MEDIUM_WALK = {
    "programs.population": 60,
    "generations": 100,
    "sync.population": 16,
    "sync.offspring": 8,
    "sync.start_generation": 20,
    "sync.breed_every": 2,
    "sync.random_partners": 3,
    "coevolution.relink_every": 20,
    "coevolution.relink_candidates": 5,
}

_TINY_SYNC = {"generations": 100, "sync.population": 4, "sync.offspring": 4}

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
            (SyncSetting(8, _TINY_SYNC), SyncSetting(16, _TINY_SYNC)),
            gif_fps=4.0,
            long_walk={"generations": 3},
        ),
        Scale(
            "small",
            "2-core scale: 10 s episodes (as the thesis), EA-f 60 x 20 generations on the "
            "walks (crab-walk-long: 60 x 40), 40 x 12 on one-leg and two-legs, EA-s 16; "
            "sync 16 x 240 evaluations and the thesis's 40 x 60 = 2400",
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
            (
                SyncSetting(
                    240, {"generations": 200, "sync.population": 16, "sync.offspring": 16}, 10
                ),
                # 10 seeds of 2400 would be a 3.3 h part: past a session (parts.estimate).
                SyncSetting(2400, THESIS_SYNC),
            ),
            long_walk={"generations": 40},
        ),
        Scale(
            "medium",
            "five times the small scale's generations on the crab: EA-f 60 x 100 on "
            "crab-walk and crab-walk-no-posture, EA-s 16, with the thesis's co-evolution "
            "schedule (EA-s random until generation 20, then 8 newcomers every 2 "
            "generations; the local search every 20); CMA-ES on crab-walk's budget",
            {"dispatch.batch_size": 4},
            _MEDIUM_WALK,
            {},
            (),
            only_parts=("walks-crab", "baselines-crab"),
            baseline_methods=("reference", "reference_open", "cma"),
        ),
        Scale(
            "paper",
            "thesis scale: EA-f 500 x 200 generations (160 x 140 on one-leg, two-legs), "
            "EA-s 40, sync 40 x 60 generations; weeks of CPU on 2 cores",
            {"dispatch.batch_size": 8},
            {},
            {},
            (SyncSetting(2400, THESIS_SYNC, 10),),
        ),
    )
}


@dataclass(frozen=True)
class Experiment:
    """One gaitlab experiment of the reproduction: a run per seed, or the first seed only."""

    key: str
    preset: str
    title: str
    overrides: Mapping[str, Any] = field(default_factory=dict)  # the scale's and its own
    part: str = ""
    repeated: bool = False  # over every seed (the walking findings and the ablation)
    gif: bool = True
    own: Mapping[str, Any] = field(default_factory=dict)  # what makes it this experiment
    baselines: bool = False  # its task's baselines (random search, CMA-ES, reference)


_FLAT = {"task.posture_weight": 0.0}
_CAP_OFF = {**_FLAT, "robot.max_joint_velocity": MAX_JOINT_VELOCITY}

# key, preset, part, title, own overrides (what makes it this experiment, at every scale).
# fmt: off
_TABLE: tuple[tuple[str, str, str, str, Mapping[str, Any]], ...] = (
    ("one-leg", "one-leg", "limbs", "one leg reaches a point", {}),
    ("two-legs", "two-legs", "limbs", "two leg tips touch above the body", {}),
    ("crab-walk", "crab-walk", "walks-crab", "crab walks sideways (0.8-1.2 band)", {}),
    ("crab-walk-no-posture", "crab-walk", "walks-crab",
     "crab-walk without the posture penalty", _FLAT),
    ("lizard-walk", "lizard-walk", "walks-lizard", "lizard walks forward (drift measure)", {}),
    ("lizard-walk-no-drift", "lizard-walk", "walks-lizard",
     "lizard-walk without the drift measure", {"task.drift_weight": 0.0}),
    ("crab-walk-no-posture-torso-200", "crab-walk", "ablation-motors",
     "ablation: crab-walk without the posture penalty, torso motor force 200 (not 50)",
     {**_FLAT, "robot.torso_motor_force": 200.0}),
    ("crab-walk-no-posture-no-speed-cap", "crab-walk", "ablation-motors",
     "ablation: crab-walk without the posture penalty, servo speed cap off (max_joint_velocity "
     f"{MAX_JOINT_VELOCITY:g} rad/s, the largest the config allows, not 10)", _CAP_OFF),
    ("crab-walk-posture-0.25", "crab-walk", "ablation-posture",
     "ablation: crab-walk with posture weight 0.25 (crab-walk: 1)", {"task.posture_weight": 0.25}),
    ("crab-walk-posture-4", "crab-walk", "ablation-posture",
     "ablation: crab-walk with posture weight 4 (crab-walk: 1)", {"task.posture_weight": 4.0}),
)
# fmt: on
_LIMBS = ("one-leg", "two-legs")  # the scale's `limb` settings, the first seed only
_WITH_BASELINES = ("crab-walk", "lizard-walk")


def experiments(scale: Scale) -> list[Experiment]:
    """Every gaitlab experiment besides sync (which needs the crab-walk champion first)."""
    out = []
    for key, preset, part, title, own in _TABLE:
        limb = key in _LIMBS
        base = scale.limb if limb else scale.walk
        out.append(
            Experiment(
                key,
                preset,
                title,
                {**base, **own},
                part,
                repeated=not limb,
                own=dict(own),
                baselines=key in _WITH_BASELINES,
            )
        )
        if key == "lizard-walk-no-drift" and scale.long_walk:
            out.append(
                Experiment(
                    "crab-walk-long",
                    "crab-walk",
                    f"crab-walk continued to {scale.long_walk.get('generations', '?')} "
                    "generations (same seed: its first generations are crab-walk's, bit for "
                    "bit, and their evaluations come from the cache)",
                    {**scale.walk, **scale.long_walk},
                    "long",
                )
            )
    return out


# What the README says of every run's config (the record's `config`), override names.
RECORD_SETTINGS = (
    "programs.population",
    "generations",
    "sync.population",
    "sync.enabled",
    "sync.model",
    "sim.duration",
    "task.posture_weight",
    "task.drift_weight",
    "sync.start_generation",
    "sync.breed_every",
    "sync.offspring",
    "sync.random_partners",
    "coevolution.relink_every",
    "coevolution.relink_candidates",
    "max_evaluations",
    "robot.torso_motor_force",
    "robot.max_joint_velocity",
)

# The settings a reproduction may shorten against the thesis (README: next to each experiment).
THESIS_SETTINGS = (
    "programs.population",
    "generations",
    "sync.population",
    "sync.start_generation",
    "sync.breed_every",
    "sync.offspring",
    "sync.random_partners",
    "coevolution.relink_every",
    "coevolution.relink_candidates",
    "max_evaluations",
    "sim.duration",
)


def setting(config: ExperimentConfig, path: str) -> Any:
    """A config value by its override name ("programs.population" is under evolution)."""
    parts = path.split(".")
    if parts[0] not in ExperimentConfig.model_fields and parts[0] in EvolutionConfig.model_fields:
        parts = ["evolution", *parts]
    node: Any = config
    for part in parts:
        node = getattr(node, part)
    return node


def _config(
    scale: Scale, preset: str, overrides: Mapping[str, Any], seed: int, name: str
) -> ExperimentConfig:
    """One run's config: the preset, the scale's common settings, then its own overrides."""
    return build_preset(preset, {**scale.common, **overrides, "seed": seed, "name": name})


def _run_config(scale: Scale, exp: Experiment, seed: int) -> ExperimentConfig:
    """The config of `exp`'s run with `seed`."""
    return _config(scale, exp.preset, exp.overrides, seed, f"reproduce-{exp.key}-s{seed}")


def _thesis_config(exp: Experiment, seed: int = 1) -> ExperimentConfig:
    """`exp` as the thesis ran it: the preset (paper scale) with only its own overrides."""
    return build_preset(exp.preset, {**exp.own, "seed": seed, "name": f"thesis-{exp.key}"})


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


def _sync_config(
    scale: Scale, program: str, model: str, seed: int, sync: SyncSetting
) -> ExperimentConfig:
    """One sync run: `program` fixed, the EA-s `model` evolving on `sync`'s budget."""
    overrides = {
        **sync.overrides,
        "fixed_program": program,
        "sync.model": model,
        "max_evaluations": sync.budget,
    }
    name = f"reproduce-sync{sync.budget}-{model}-s{seed}"
    return _config(scale, "sync", overrides, seed, name)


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
