"""The reproduction in parts of a few hours: their steps, estimates and thesis settings."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any, Literal

from gaitlab.app.reproduction.plan import (
    SCALES,
    THESIS_SETTINGS,
    THESIS_SYNC,
    Experiment,
    Scale,
    SyncSetting,
    _config,
    _placeholder_program,
    _run_config,
    _sync_config,
    _thesis_config,
    count_evaluations,
    experiments,
    setting,
)

__all__ = [
    "BASELINE_METHODS",
    "MODELS",
    "Part",
    "baseline_methods",
    "Step",
    "estimate",
    "part_seeds",
    "parts",
    "resolve_parts",
    "seeds_of",
    "steps",
    "thesis_differences",
]

MODELS = ("steady", "generational")
# Each baseline: the method (gaitlab.app.baselines) and whether it runs once per seed.
BASELINE_METHODS: tuple[tuple[str, bool], ...] = (
    ("reference", False),  # deterministic: once, in the task's desk
    ("reference_open", False),  # the same gait without the walls
    ("random", True),
    ("cma", True),
)


@dataclass(frozen=True)
class Part:
    """A share of the reproduction run by `gaitlab reproduce --part NAME`."""

    name: str
    summary: str
    kind: Literal["runs", "baselines", "sync"]
    keys: tuple[str, ...] = ()  # runs: its experiments; baselines: the walks they match
    sync: SyncSetting | None = None
    needs: tuple[str, ...] = ()  # parts whose results it uses


@dataclass(frozen=True)
class Step:
    """One run or baseline of a part; `id` names it in the checkpoint."""

    id: str
    part: str
    kind: Literal["run", "baseline", "sync"]
    key: str  # the experiment, the baselines' task, or the sync model
    seed: int
    method: str = ""  # baselines


def parts(scale: Scale) -> list[Part]:
    """The scale's parts, in the order a whole reproduction runs them."""
    exps = experiments(scale)

    def runs(name: str, summary: str) -> Part:
        return Part(name, summary, "runs", tuple(e.key for e in exps if e.part == name))

    out = [
        runs("limbs", "one-leg and two-legs (the first seed)"),
        runs("walks-crab", "crab-walk with and without the posture penalty, every seed"),
        runs("walks-lizard", "lizard-walk with and without the drift measure, every seed"),
    ]
    if scale.long_walk:
        out.append(runs("long", "crab-walk continued (the first seed)"))
    methods = {m for m, _ in baseline_methods(scale)}
    searches = (
        " and ".join(n for m, n in (("random", "random search"), ("cma", "CMA-ES")) if m in methods)
        or "no search"
    )
    for exp in exps:
        if exp.baselines:
            task = exp.key.split("-")[0]
            out.append(
                Part(
                    f"baselines-{task}",
                    f"{searches} on {exp.key}'s budgets, every seed, and the reference gait",
                    "baselines",
                    (exp.key,),
                    needs=(exp.part,),
                )
            )
    for sync in scale.syncs:
        out.append(
            Part(
                sync.part,
                f"sync, steady state and generational, {sync.budget} evaluations per run, "
                + (f"{sync.seeds} seeds (or --seeds if more)" if sync.seeds else "every seed"),
                "sync",
                sync=sync,
                needs=("walks-crab",),
            )
        )
    out += [
        runs("ablation-motors", "crab-walk without the posture penalty: torso force, speed cap"),
        runs("ablation-posture", "crab-walk over posture weights"),
    ]
    if scale.only_parts:
        out = [p for p in out if p.name in scale.only_parts]
    return out


def baseline_methods(scale: Scale) -> tuple[tuple[str, bool], ...]:
    """The baselines (method, once per seed) that `scale`'s baseline parts run."""
    wanted = scale.baseline_methods
    return tuple(m for m in BASELINE_METHODS if not wanted or m[0] in wanted)


def _aliases(names: Iterable[str]) -> dict[str, tuple[str, ...]]:
    names = list(names)
    groups = {
        "walks": "walks-",
        "baselines": "baselines-",
        "sync": "sync-",
        "ablation": "ablation-",
    }
    out = {alias: tuple(n for n in names if n.startswith(p)) for alias, p in groups.items()}
    out["all"] = tuple(names)
    return out


def resolve_parts(scale: Scale, requested: Sequence[str] | None) -> list[Part]:
    """The parts named (or aliased: walks, baselines, sync, ablation, all), in plan order;
    all of them when none is named. ValueError names an unknown one."""
    plan = parts(scale)
    names = [p.name for p in plan]
    if not requested:
        return plan
    aliases = _aliases(names)
    wanted: set[str] = set()
    for item in requested:
        for name in (n.strip() for n in item.split(",")):
            if not name:
                continue
            if name in aliases:
                wanted.update(aliases[name])
            elif name in names:
                wanted.add(name)
            else:
                known = ", ".join([*names, *aliases])
                raise ValueError(f"unknown part {name!r} at scale {scale.name}; use {known}")
    return [p for p in plan if p.name in wanted]


def seeds_of(seed: int, seeds: int) -> list[int]:
    """The seeds of the repeated experiments: `seeds` of them from `seed` on."""
    return list(range(seed, seed + seeds))


def part_seeds(part: Part, seeds: Sequence[int]) -> list[int]:
    """The seeds of `part`'s repeated steps: the reproduction's, or more from the same first
    seed where the part's plan asks for more (a sync part's `seeds`)."""
    wanted = part.sync.seeds if part.sync is not None else 0
    return list(seeds) if wanted <= len(seeds) else seeds_of(seeds[0], wanted)


def _experiment(scale: Scale, key: str) -> Experiment:
    return next(e for e in experiments(scale) if e.key == key)


def steps(scale: Scale, part: Part, seeds: Sequence[int]) -> list[Step]:
    """The runs and baselines of `part`; a step's seed is the first seed unless it repeats."""
    first = seeds[0]
    out: list[Step] = []
    if part.kind == "runs":
        for key in part.keys:
            exp = _experiment(scale, key)
            for s in seeds if exp.repeated else [first]:
                out.append(Step(f"{key}:s{s}", part.name, "run", key, s))
    elif part.kind == "baselines":
        for key in part.keys:
            for method, repeated in baseline_methods(scale):
                for s in seeds if repeated else [first]:
                    step_id = f"{part.name}:{method}:s{s}"
                    out.append(Step(step_id, part.name, "baseline", key, s, method))
    else:
        for model in MODELS:
            for s in part_seeds(part, seeds):
                out.append(Step(f"{part.name}:{model}:s{s}", part.name, "sync", model, s))
    return out


def estimate(
    scale: Scale,
    seeds: int,
    seed: int = 1,
    *,
    episode_seconds: float = 0.5,
    workers: int = 2,
    only: Sequence[str] | None = None,
) -> dict[str, Any]:
    """Episodes and wall time of each part (or of the parts in `only`), from the engine's
    exact evaluation counts and a measured cost per 10 s episode on `workers` cores.

    Counts are per seed times the seeds (a run's count does not depend on its seed); the
    sync runs count with a placeholder program; a run's cache hits are counted as episodes."""
    exps = {e.key: e for e in experiments(scale)}
    counted: dict[str, int] = {}

    def count(key: str) -> int:
        if key not in counted:
            counted[key] = count_evaluations(_run_config(scale, exps[key], seed))
        return counted[key]

    base = _config(scale, "crab-walk", scale.walk, seed, "placeholder")
    duration = base.sim.duration
    cost = episode_seconds * duration / 10.0 / max(workers, 1)
    out: dict[str, Any] = {"parts": {}, "rows": []}
    for part in parts(scale):
        if only is not None and part.name not in only:
            continue
        rows: list[tuple[str, int]] = []
        if part.kind == "runs":
            for key in part.keys:
                n = seeds if exps[key].repeated else 1
                rows.append((f"{key} x{n}", count(key) * n))
        elif part.kind == "baselines":
            methods = [m for m, _ in baseline_methods(scale)]
            for key in part.keys:
                rows += [
                    (f"{key} {m} x{seeds}", count(key) * seeds)
                    for m in ("random", "cma")
                    if m in methods
                ]
                rows += [(f"{key} reference", 2)] if "reference" in methods else []
        elif part.sync is not None:
            program = _placeholder_program(base, seed)
            runs = len(part_seeds(part, seeds_of(seed, seeds)))
            for model in MODELS:
                n = count_evaluations(_sync_config(scale, program, model, seed, part.sync))
                rows.append((f"{part.name} {model} x{runs}", n * runs))
        episodes = sum(n for _, n in rows)
        out["parts"][part.name] = {
            "episodes": episodes,
            "seconds": episodes * cost,
            "rows": [list(r) for r in rows],
        }
        out["rows"] += [[f"{part.name}: {name}", n] for name, n in rows]
    out["episodes"] = sum(p["episodes"] for p in out["parts"].values())
    out.update(
        episode_seconds=episode_seconds,
        duration=duration,
        workers=workers,
        seconds=out["episodes"] * cost,
    )
    return out


def _shown(name: str, value: Any) -> str:
    if name == "coevolution.relink_every" and value == 0:
        return "off"
    if value is None:
        return "none"
    return f"{value:g}" if isinstance(value, float) else str(value)


def thesis_differences(
    scale: Scale, key: str, *, sync_budget: int | None = None
) -> list[tuple[str, str, str]]:
    """The settings of experiment `key` (or of the sync runs at `sync_budget`) that differ
    from the thesis's: (setting, this scale's value, the thesis's), as text."""
    if sync_budget is not None:
        sync = next(s for s in scale.syncs if s.budget == sync_budget)
        thesis_sync = SyncSetting(2400, THESIS_SYNC)  # thesis 7.2.4: 40 x 60 evaluations
        program = _placeholder_program(_config(scale, "crab-walk", scale.walk, 1, "x"), 1)
        ours = _sync_config(scale, program, "steady", 1, sync)
        theirs = _sync_config(SCALES["paper"], program, "steady", 1, thesis_sync)
    else:
        exp = _experiment(scale, key)
        ours, theirs = _run_config(scale, exp, 1), _thesis_config(exp)
    enabled = ours.evolution.sync.enabled or theirs.evolution.sync.enabled
    out = []
    for name in THESIS_SETTINGS:
        if not enabled and name.startswith(("sync.", "coevolution.")):
            continue  # no EA-s (one-leg): its schedule and relinking mean nothing
        if sync_budget is not None and name == "generations":
            continue  # a cap only: the sync runs end on their evaluation budget
        a, b = setting(ours, name), setting(theirs, name)
        if a != b:
            out.append((name, _shown(name, a), _shown(name, b)))
    return out
