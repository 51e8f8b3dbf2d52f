"""The thesis reproduction (SPEC section 7): every preset through the real system, the
baselines on the same budgets, the figures, and docs/results/README.md from measured values.

Every gaitlab run is created in the database and driven by `scheduler.Coordinator` with a
`LocalDispatcher`, exactly as `gaitlab run` does, so `gaitlab report ID --local` redraws
its figures later. Baselines (gaitlab.app.baselines) get the evaluation count the matching
gaitlab run's engine used. The README is a template filled from what was measured; no
number in it is written by hand.
"""

from __future__ import annotations

import json
import math
import platform
import statistics
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from core.config import ExperimentConfig
from core.presets import build_preset
from gaitlab.app.report import new_figure, write_report

__all__ = [
    "SCALES",
    "CheckpointError",
    "Experiment",
    "Scale",
    "estimate",
    "experiments",
    "redraw",
    "reproduce",
]

PAPER = {"walk": (500, 200), "limb": (160, 140)}  # thesis 7: EA-f population x generations
NEARLY = 0.25  # sync "nearly recovers": a final gap of at most this share of the original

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
    return build_preset(preset, {**scale.common, **overrides, "seed": seed, "name": name})


def _placeholder_program(config: ExperimentConfig, seed: int) -> str:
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


# ---------------------------------------------------------------------------------------
# Driving runs through the coordinator


def _drive(
    sessions: Any,
    settings: Any,
    dispatcher: Any,
    preset: str,
    config: ExperimentConfig,
    *,
    on_created: Callable[[int], None] = lambda run_id: None,
) -> tuple[int, str, float]:
    from gaitlab.wiring.driving import create_run, drive_run, owner_id

    run_id = create_run(sessions, config, preset)
    on_created(run_id)
    started = time.monotonic()
    status = drive_run(sessions, settings, dispatcher, run_id, owner=owner_id("reproduce"))
    return run_id, status, time.monotonic() - started


def _path_length(points: Sequence[Sequence[float]]) -> float:
    return float(
        sum(
            math.hypot(b[1] - a[1], b[2] - a[2])
            for a, b in zip(points[:-1], points[1:], strict=True)
        )
    )


def _walk_measures(result: Mapping[str, Any], block: float) -> dict[str, Any]:
    points = result.get("trajectory") or []
    path = _path_length(points) if points else None
    straight = result.get("distance_straight")
    height = result.get("mean_height")
    return {
        "distance": result.get("distance"),
        "distance_straight": straight,
        "path_length": path,
        "straightness": (float(straight) / path) if path and straight is not None else None,
        "mean_height": height,
        "height_blocks": (float(height) / block) if height is not None else None,
        "terms": result.get("terms") or {},
        "status": result.get("status"),
    }


def _run_record(
    client: Any, run_id: int, status: str, wall: float, config: ExperimentConfig
) -> dict[str, Any]:
    run = client.run(run_id)
    generations = client.generations(run_id)
    last = generations[-1]["stats"] if generations else {}
    return {
        "run_id": run_id,
        "status": status,
        "wall_seconds": wall,
        "evaluations": int(last.get("evaluations_total") or 0),
        "evaluations_done": run.get("evaluations_done"),
        "cache_hits": run.get("cache_hits"),
        "generations": len(generations),
        "best_fitness": run.get("best_fitness"),
        "config": {
            "preset": run.get("preset"),
            "seed": config.seed,
            "programs.population": config.evolution.programs.population,
            "generations": config.evolution.generations,
            "sync.population": config.evolution.sync.population,
            "sync.enabled": config.evolution.sync.enabled,
            "sync.model": config.evolution.sync.model,
            "sim.duration": config.sim.duration,
            "task.posture_weight": config.task.posture_weight,
            "task.drift_weight": config.task.drift_weight,
        },
        "curve": [
            {
                "generation": g["generation"],
                "evaluations_total": g["stats"].get("evaluations_total"),
                "best_f": g.get("best_f"),
                "best_s": g.get("best_s"),
                "champion": g["stats"].get("champion"),
            }
            for g in generations
        ],
    }


def _champion_pair(sessions: Any, run_id: int) -> Any:
    from db import queries

    with sessions.begin() as session:
        champion = queries.get_champion(session=session, run_id=run_id)
        if champion is None:
            return None
        return {
            "programs": list(champion.programs),
            "function_set": champion.function_set,
            "sync": dict(champion.sync or {}),
            "fitness": float(champion.fitness),
            "result": dict(champion.result or {}),
        }


def _gif(config: ExperimentConfig, pair: Mapping[str, Any], path: Path, fps: float) -> Path:
    from evolution.targets import pair_targets
    from sim.recording import record_episode, write_gif

    sync = pair["sync"]
    targets = pair_targets(
        pair["programs"],
        sync.get("reversed", [False] * 4),
        sync.get("phases", [0.0] * 4),
        steps=config.sim.steps,
        dt=config.sim.control_dt,
        period=config.evolution.gait.period,
        function_set=pair["function_set"],
    )
    episode = record_episode(
        targets, robot=config.robot, arena=config.arena, task=config.task, sim=config.sim
    )
    write_gif(episode, path, robot=config.robot, task=config.task, arena=config.arena, fps=fps)
    return path


# ---------------------------------------------------------------------------------------
# Extra figures (the per-run ones come from gaitlab.app.report)


def _gaitlab_curve(record: Mapping[str, Any]) -> tuple[list[float], list[float]]:
    xs, ys, best = [], [], math.inf
    for row in record["curve"]:
        values = [
            v for v in (row.get("champion"), row.get("best_f"), row.get("best_s")) if v is not None
        ]
        if values:
            best = min(best, *values)
        xs.append(float(row.get("evaluations_total") or 0))
        ys.append(best)
    return xs, ys


def _baseline_figure(
    task: str, record: Mapping[str, Any], baselines: Mapping[str, Any], path: Path
) -> Path:
    fig = new_figure()
    ax = fig.subplots()
    xs, ys = _gaitlab_curve(record)
    ax.plot(xs, ys, marker=".", drawstyle="steps-post", label="gaitlab (co-evolution)")
    for method in ("random", "cma"):
        curve = baselines[method]["curve"]
        ax.plot(range(1, len(curve) + 1), curve, label=f"{method} search")
    ax.axhline(
        baselines["reference"]["best_fitness"], color="black", ls=":", label="reference gait"
    )
    ax.set_xlabel("evaluations")
    ax.set_ylabel("best fitness so far (lower is better)")
    ax.set_title(f"{task}: gaitlab vs baselines on the same budget")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.savefig(path)
    return path


def _sync_figure(records: Mapping[str, list[dict[str, Any]]], original: float, path: Path) -> Path:
    fig = new_figure()
    ax = fig.subplots()
    colours = {"steady": "tab:blue", "generational": "tab:red"}
    for model, runs in records.items():
        for index, record in enumerate(runs):
            xs = [float(r.get("evaluations_total") or 0) for r in record["curve"]]
            ys = [r.get("best_s") for r in record["curve"]]
            ax.plot(
                xs,
                ys,
                color=colours.get(model, "gray"),
                alpha=0.6,
                marker=".",
                label=model if index == 0 else None,
            )
    ax.axhline(original, color="black", ls=":", label="original parameters")
    ax.set_xlabel("evaluations")
    ax.set_ylabel("best EA-s fitness in the population")
    ax.set_title("sync: steady state vs generational EA-s (one line per seed)")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.savefig(path)
    return path


# ---------------------------------------------------------------------------------------
# Findings and targets, from measured values only


def _fmt(value: Any, digits: int = 3) -> str:
    if value is None:
        return "n/a"
    if isinstance(value, float):
        if not math.isfinite(value):
            return "n/a"
        return f"{value:.{digits}f}"
    return str(value)


def _verdict(ok: bool | None) -> str:
    return {True: "**confirmed**", False: "**not confirmed**", None: "**not measured**"}[ok]


def _findings(results: Mapping[str, Any], band: tuple[float, float]) -> list[dict[str, Any]]:
    runs = results["runs"]
    out: list[dict[str, Any]] = []
    crab, flat = runs.get("crab-walk", {}), runs.get("crab-walk-no-posture", {})
    h_band = crab.get("measures", {}).get("height_blocks")
    h_flat = flat.get("measures", {}).get("height_blocks")
    ok = None
    if h_band is not None and h_flat is not None:
        ok = h_flat < band[0] and band[0] <= h_band <= band[1]
    out.append(
        {
            "finding": "crab-walk without the posture penalty drags its body; with the "
            f"{band[0]}-{band[1]} band it walks",
            "ok": ok,
            "evidence": f"mean centre-block height of the champion without the penalty "
            f"{_fmt(h_flat, 2)} block heights, with the band {_fmt(h_band, 2)} "
            f"(band {band[0]}-{band[1]}); distance without "
            f"{_fmt(flat.get('measures', {}).get('distance'))} m, with "
            f"{_fmt(crab.get('measures', {}).get('distance'))} m",
        }
    )
    s_band = crab.get("measures", {}).get("straightness")
    out.append(
        {
            "finding": "with the band the crab walks fairly straight with a slight turn",
            "ok": None
            if s_band is None
            else bool(s_band >= 0.8 and (crab["measures"]["distance"] or 0) > 0.2),
            "evidence": f"straightness (start-to-end displacement / path length) "
            f"{_fmt(s_band, 2)}, criterion >= 0.80 and a distance above 0.2 m",
        }
    )
    liz, circ = runs.get("lizard-walk", {}), runs.get("lizard-walk-no-drift", {})
    s_drift = liz.get("measures", {}).get("straightness")
    s_free = circ.get("measures", {}).get("straightness")
    p_drift = liz.get("measures", {}).get("path_length")
    p_free = circ.get("measures", {}).get("path_length")
    ok = None
    if None not in (s_drift, s_free, p_drift, p_free):
        ok = bool(s_free < 0.5 and s_free < s_drift and p_free >= p_drift)
    out.append(
        {
            "finding": "lizard-walk without a drift measure walks fast in circles",
            "ok": ok,
            "evidence": f"without drift: straightness {_fmt(s_free, 2)}, path "
            f"{_fmt(p_free, 2)} m; with drift: straightness {_fmt(s_drift, 2)}, "
            f"path {_fmt(p_drift, 2)} m (criterion: straightness < 0.5, lower than "
            "with drift, and a path at least as long)",
        }
    )
    sync = results.get("sync") or {}
    gaps = sync.get("gaps") or {}
    steady, gen = gaps.get("steady") or [], gaps.get("generational") or []
    original = sync.get("original")
    mean_steady = statistics.mean(steady) if steady else None
    mean_gen = statistics.mean(gen) if gen else None
    budget = (
        f"evaluations per run steady {sync.get('evaluations', {}).get('steady')}, "
        f"generational {sync.get('evaluations', {}).get('generational')}"
    )
    out.append(
        {
            "finding": "in sync, generational ends clearly worse than steady state",
            "ok": None if mean_steady is None or mean_gen is None else mean_steady < mean_gen,
            "evidence": f"final best EA-s fitness minus the original pair's fitness "
            f"({_fmt(original)}), mean over {len(steady)} seeds: steady {_fmt(mean_steady)}, "
            f"generational {_fmt(mean_gen)}; {budget}",
        }
    )
    # "Nearly recovers": the final best within NEARLY of the original pair's fitness.
    ok = None
    if mean_steady is not None and original is not None:
        ok = bool(mean_steady <= NEARLY * max(float(original), 1e-9))
    out.append(
        {
            "finding": "in sync, steady state nearly recovers the original parameters",
            "ok": ok,
            "evidence": f"steady state's mean gap {_fmt(mean_steady)} against the original "
            f"fitness {_fmt(original)} (criterion: a gap of at most {NEARLY:.0%} of it); "
            f"{budget}",
        }
    )
    return out


def _targets(results: Mapping[str, Any], band: tuple[float, float]) -> list[dict[str, Any]]:
    out = []
    for key in ("crab-walk", "crab-walk-long"):
        if key not in results["runs"]:
            continue
        crab = results["runs"][key]
        base = results["baselines"].get(key) or results["baselines"].get("crab-walk", {})
        ref = base.get("reference", {}).get("distance")
        ref_open = base.get("reference_open", {}).get("distance")
        dist = crab.get("measures", {}).get("distance")
        height = crab.get("measures", {}).get("height_blocks")
        ok = None
        if None not in (ref, dist, height):
            ok = bool(dist >= 2 * ref and band[0] <= height <= band[1])
        ratio = f"{dist / ref:.2f}x" if ref and dist is not None else "n/a"
        budget = f"{crab['config']['programs.population']} x {crab['config']['generations']}"
        out.append(
            {
                "target": f"{key} ({budget}) champion >= 2x the reference gait's distance, "
                "in the band",
                "ok": ok,
                "evidence": f"champion {_fmt(dist)} m ({ratio}) at {_fmt(height, 2)} block "
                f"heights; reference {_fmt(ref)} m in the same desk (2x = "
                f"{_fmt(2 * ref if ref else None)} m), {_fmt(ref_open)} m without walls",
            }
        )
        if key not in results["baselines"]:
            continue
        rnd = base.get("random", {}).get("best_fitness")
        fit = crab.get("best_fitness")
        out.append(
            {
                "target": f"{key} ({budget}): gaitlab beats random search on the same budget",
                "ok": None if None in (rnd, fit) else bool(fit < rnd),
                "evidence": f"gaitlab best fitness {_fmt(fit)}, random search {_fmt(rnd)} "
                f"({base.get('random', {}).get('evaluations')} evaluations each)",
            }
        )
    sync = results.get("sync") or {}
    gaps = sync.get("gaps") or {}
    steady, gen = gaps.get("steady") or [], gaps.get("generational") or []
    ok = None
    if steady and gen:
        ok = bool(len(steady) >= 5 and statistics.mean(steady) < statistics.mean(gen))
    wins = sum(1 for a, b in zip(steady, gen, strict=False) if a < b)
    out.append(
        {
            "target": "sync: steady state ends closer to the original than generational, "
            "over >= 5 seeds",
            "ok": ok,
            "evidence": f"{len(steady)} seeds; steady closer on {wins} of them; mean gap "
            f"steady {_fmt(statistics.mean(steady) if steady else None)}, "
            f"generational {_fmt(statistics.mean(gen) if gen else None)}",
        }
    )
    return out


# ---------------------------------------------------------------------------------------
# The README


def _rel(path: str | Path, out: Path) -> str:
    try:
        return Path(path).resolve().relative_to(out.resolve()).as_posix()
    except ValueError:
        return Path(path).as_posix()


def _minutes(seconds: float) -> str:
    return f"{seconds / 60:.1f} min" if seconds >= 60 else f"{seconds:.1f} s"


def _desk_sentence(results: Mapping[str, Any]) -> str:
    desk = results.get("desk")
    if not desk:
        return ""
    return (
        f"The desk is {2 * desk['half_size']:g} m wide with {desk['wall_height'] * 100:g} cm "
        f"walls at +-{desk['half_size']:g} m; the crab-walk target is at "
        f"y = {desk['target'][1]:g} m, beyond the left wall, so a gait that cannot climb the "
        "wall stops at it (the 'reference, no walls' row is the same gait on an open floor)."
    )


def _blocks(baseline: Mapping[str, Any], block: float) -> float | None:
    height = (baseline.get("measurements") or {}).get("mean_height")
    return None if height is None else float(height) / block


def render_readme(results: Mapping[str, Any], out: Path) -> str:
    """docs/results/README.md from the measured results (results.json)."""
    block = float(results["block_size"])
    scale = results["scale"]
    lines = [
        "# gaitlab: reproduction of the thesis experiments",
        "",
        f"Generated by `{results['command']}` on {results['finished_at']} "
        f"({results['machine']}). Every number below was measured by that command; this "
        "file is a template filled from `results.json`, regenerated on every reproduction.",
        "",
        f"**Scale `{scale['name']}`**: {scale['description']}. "
        f"The thesis ran EA-f {PAPER['walk'][0]} x {PAPER['walk'][1]} generations on the "
        f"walks ({PAPER['limb'][0]} x {PAPER['limb'][1]} on one-leg and two-legs); this "
        f"reproduction used {results['scale_ratio']}.",
        "",
        f"Estimated before the run: {results['estimate']['episodes']} episodes at "
        f"{results['estimate']['episode_seconds']:.2f} s per 10 s episode (measured) on "
        f"{results['estimate']['workers']} workers = "
        f"{_minutes(results['estimate']['seconds'])} for the whole plan (estimated again "
        "when a reproduction is resumed with a changed plan). Measured wall time of the "
        f"whole reproduction, summed over its resumed parts: "
        f"{_minutes(results['wall_seconds'])}.",
        "",
        "Rerun the whole reproduction (results, figures and this file):",
        "",
        "```",
        results["command"],
        "```",
        "",
        "Redraw every figure and this file from the database: `gaitlab report "
        f"--reproduction {results.get('out', 'docs/results')}`; one run's fitness, tree-size, "
        "evaluations and trajectory figures: `gaitlab report RUN_ID --local --out DIR` (run "
        "ids below)."
        + (
            f" This file was last redrawn that way on {results['redrawn_at']}."
            if results.get("redrawn_at")
            else ""
        ),
        "",
        "## Thesis findings (SPEC section 7)",
        "",
    ]
    for item in results["findings"]:
        lines.append(f"- {item['finding']}: {_verdict(item['ok'])}. {item['evidence']}.")
    lines += ["", "## Targets of issue 8", ""]
    for item in results["targets"]:
        lines.append(f"- {item['target']}: {_verdict(item['ok'])}. {item['evidence']}.")
    lines += [
        "",
        "## gaitlab vs the baselines (same fitness, same evaluations)",
        "",
        f"Distance = distance covered along the course in the episode ({results['duration']:g} s). "
        "Fitness is what evolution minimised: the closest approach of the centre block to the "
        "target (moved on by the jump prevention) plus the lateral-drift and posture terms, "
        "so lower is better and a body outside the band pays for it. " + _desk_sentence(results),
        "",
        "| task | method | evaluations | best fitness | distance (m) | body height "
        "(blocks) | wall time |",
        "| --- | --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    for task, baselines in results["baselines"].items():
        run = results["runs"][task]
        lines.append(
            f"| {task} | gaitlab (run {run['run_id']}) | {run['evaluations']} | "
            f"{_fmt(run['best_fitness'])} | {_fmt(run['measures'].get('distance'))} | "
            f"{_fmt(run['measures'].get('height_blocks'), 2)} | "
            f"{_minutes(run['wall_seconds'])} |"
        )
        for method in ("random", "cma", "reference", "reference_open"):
            b = baselines.get(method)
            if b is None:
                continue
            name = "reference, no walls" if method == "reference_open" else method
            lines.append(
                f"| {task} | {name} | {b['evaluations']} | {_fmt(b['best_fitness'])} | "
                f"{_fmt(b['distance'])} | {_fmt(_blocks(b, block), 2)} | "
                f"{_minutes(b['seconds'])} |"
            )
    lines += ["", "## Experiments", ""]
    for key, run in results["runs"].items():
        m = run["measures"]
        cfg = ", ".join(f"{k}={v}" for k, v in run["config"].items())
        lines += [
            f"### {key}: {run['title']}",
            "",
            f"- run {run['run_id']} ({run['status']}), config: {cfg}",
            f"- evaluations used: {run['evaluations']} (pair evaluations asked by the engine; "
            f"cache hits {run['cache_hits']}); generations {run['generations']}; wall time "
            f"{_minutes(run['wall_seconds'])}",
            f"- best fitness {_fmt(run['best_fitness'])}; distance in "
            f"{results['duration']:g} s {_fmt(m.get('distance'))} m; straight "
            f"{_fmt(m.get('distance_straight'))} m; path {_fmt(m.get('path_length'))} m; "
            f"mean height {_fmt(m.get('height_blocks'), 2)} block heights",
            "",
        ]
        for fig in run["figures"]:
            lines.append(f"![{Path(fig).stem}]({_rel(fig, out)})")
        lines.append("")
    sync = results.get("sync")
    if sync:
        lines += [
            "### sync: steady state vs generational EA-s",
            "",
            f"Fixed program: the crab-walk champion of this reproduction (run "
            f"{results['runs']['crab-walk']['run_id']}), original pair fitness "
            f"{_fmt(sync['original'])}. Seeds {sync['seeds']}.",
            "",
            "| model | seed | run | evaluations | final best EA-s | gap to original | wall |",
            "| --- | ---: | ---: | ---: | ---: | ---: | ---: |",
        ]
        for model, runs in sync["runs"].items():
            for r in runs:
                lines.append(
                    f"| {model} | {r['config']['seed']} | {r['run_id']} | {r['evaluations']} | "
                    f"{_fmt(r['final_best_s'])} | {_fmt(r['gap'])} | "
                    f"{_minutes(r['wall_seconds'])} |"
                )
        lines += ["", f"![sync]({_rel(sync['figure'], out)})", ""]
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------------------------------
# The reproduction


def measure_episode_seconds() -> float:
    """Seconds of one 10 s crab reference episode here (in-process, one core)."""
    from core.presets import build_preset as _build
    from sim.reference import reference_targets
    from sim.runner import run_episode

    config = _build("crab-walk")
    targets = reference_targets("crab", config.sim)
    best = math.inf
    for _ in range(2):  # the faster of two: the other is warm-up or a neighbour's load
        started = time.perf_counter()
        run_episode(
            targets, robot=config.robot, task=config.task, sim=config.sim, arena=config.arena
        )
        best = min(best, time.perf_counter() - started)
    return best


CHECKPOINT = "checkpoint.json"


class CheckpointError(ValueError):
    """A checkpoint that this reproduction must not overwrite or cannot continue."""


def _save(path: Path, data: Mapping[str, Any]) -> None:
    """Write JSON atomically: a reproduction killed mid-write leaves the old file whole."""
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(data, indent=2, default=str))
    tmp.replace(path)


def _load_checkpoint(path: Path, key: Mapping[str, Any], resume: bool) -> dict[str, Any]:
    fresh: dict[str, Any] = {
        "key": dict(key),
        "runs": {},
        "baselines": {},
        "sync_runs": {"steady": [], "generational": []},
        "pending": None,
        "wall_seconds": 0.0,
    }
    if not path.exists():
        return fresh
    if not resume:
        raise CheckpointError(
            f"{path} holds an interrupted reproduction: add --resume to continue it, or "
            "delete the file to start over"
        )
    saved = json.loads(path.read_text())
    if saved.get("key") != dict(key):
        raise CheckpointError(
            f"{path} belongs to a reproduction with {saved.get('key')}, not {dict(key)}: "
            "rerun with the same --scale, --seed and --seeds, or without --resume"
        )
    return saved


def _check_kept(
    client: Any, record: Mapping[str, Any], config: ExperimentConfig, step: str, path: Path
) -> None:
    """A step kept from the checkpoint must have been run with today's config."""
    stored = ExperimentConfig.model_validate(client.run(record["run_id"])["config"])
    if stored != config:
        raise CheckpointError(
            f"{path}: step {step} (run {record['run_id']}) was run with another config "
            "than this version of the scale builds; rerun without --resume"
        )


def _drive_or_resume(
    sessions: Any,
    settings: Any,
    dispatcher: Any,
    preset: str,
    config: ExperimentConfig,
    state: dict[str, Any],
    step: str,
    save: Callable[[], None],
    log: Callable[[str], None],
) -> tuple[int, str, float]:
    """Drive a new run, or resume the run `step` was driving when the last process died
    (its engine state is in the database, so the resumed run is the same run, bit for bit)."""
    from gaitlab.wiring.driving import drive_run, owner_id

    pending = state.get("pending")
    if pending and pending.get("step") == step:
        run_id = int(pending["run_id"])
        log(f"[reproduce] {step}: resuming run {run_id}")
        started = time.monotonic()
        status = drive_run(
            sessions,
            settings,
            dispatcher,
            run_id,
            owner=owner_id("reproduce"),
            wait_for_lease=settings.lease_seconds + 5,  # the dead process's lease runs out
        )
        return run_id, status, time.monotonic() - started  # the time before the crash is lost

    def created(run_id: int) -> None:
        state["pending"] = {"step": step, "run_id": run_id}
        save()

    return _drive(sessions, settings, dispatcher, preset, config, on_created=created)


def _measure_runs(
    results: dict[str, Any],
    sessions: Any,
    client: Any,
    configs: Mapping[str, ExperimentConfig],
) -> None:
    """Refresh every run record (curves, champion measures) from the database."""
    titles = {e.key: e.title for e in experiments(SCALES[results["scale"]["name"]])}
    for key, record in results["runs"].items():
        record["title"] = titles.get(key, record["title"])
        fresh = _run_record(
            client, record["run_id"], record["status"], record["wall_seconds"], configs[key]
        )
        pair = _champion_pair(sessions, record["run_id"])
        fresh["title"] = record["title"]
        fresh["measures"] = _walk_measures(
            pair["result"] if pair else {}, configs[key].robot.block_size
        )
        record.update(fresh)
    sync = results.get("sync")
    if sync:
        for runs in sync["runs"].values():
            for record in runs:
                fresh = _run_record(
                    client,
                    record["run_id"],
                    record["status"],
                    record["wall_seconds"],
                    ExperimentConfig.model_validate(client.run(record["run_id"])["config"]),
                )
                final = fresh["curve"][-1]["best_s"] if fresh["curve"] else None
                fresh["final_best_s"] = final
                fresh["gap"] = None if final is None else float(final) - sync["original"]
                record.update(fresh)
        sync["gaps"] = {
            m: [r["gap"] for r in rs if r["gap"] is not None] for m, rs in sync["runs"].items()
        }
        sync["evaluations"] = {
            m: sorted({r["evaluations"] for r in rs}) for m, rs in sync["runs"].items()
        }


def _draw(
    results: dict[str, Any],
    sessions: Any,
    client: Any,
    configs: Mapping[str, ExperimentConfig],
    out: Path,
    *,
    gif: bool,
    gif_fps: float,
    log: Callable[[str], None],
) -> None:
    """Every figure of the reproduction: per-run figures and GIFs from the database, the
    baseline comparisons and the sync figure from the records."""
    figures = out / "figures"
    gif_keys = {e.key for e in experiments(SCALES[results["scale"]["name"]]) if e.gif}
    for key, record in results["runs"].items():
        run_id = record["run_id"]
        paths = write_report(
            client.run(run_id),
            client.generations(run_id),
            client.trajectory(run_id),
            figures / key,
        )
        record["figures"] = [str(p) for p in paths]
        pair = _champion_pair(sessions, run_id)
        if gif and key in gif_keys and pair is not None:
            log(f"[reproduce] {key}: rendering the champion's GIF")
            path = figures / key / f"run-{run_id}-champion.gif"
            record["figures"].append(str(_gif(configs[key], pair, path, gif_fps)))
        if key in results["baselines"]:
            path = _baseline_figure(
                key, record, results["baselines"][key], figures / key / "baselines.png"
            )
            record["figures"].append(str(path))
    sync = results.get("sync")
    if sync:
        sync["figure"] = str(_sync_figure(sync["runs"], sync["original"], figures / "sync.png"))


def _finish(results: dict[str, Any], out: Path, configs: Mapping[str, ExperimentConfig]) -> None:
    crab = configs["crab-walk"]
    band = (crab.task.posture_low, crab.task.posture_high)
    results["band"] = list(band)
    results["block_size"] = crab.robot.block_size
    results["desk"] = {
        "half_size": crab.arena.half_size,
        "wall_height": crab.arena.wall_height,
        "target": list(crab.task.target),
    }
    results["duration"] = crab.sim.duration
    results["findings"] = _findings(results, band)
    results["targets"] = _targets(results, band)
    _save(out / "results.json", results)
    (out / "README.md").write_text(render_readme(results, out))


def _configs_of(results: Mapping[str, Any], client: Any) -> dict[str, ExperimentConfig]:
    return {
        key: ExperimentConfig.model_validate(client.run(record["run_id"])["config"])
        for key, record in results["runs"].items()
    }


def reproduce(
    scale_name: str = "tiny",
    out: Path = Path("docs/results"),
    *,
    seeds: int = 5,
    seed: int = 1,
    settings: Any = None,
    gif: bool = True,
    resume: bool = False,
    command: str | None = None,
    log: Callable[[str], None] = print,
) -> dict[str, Any]:
    """Run the whole reproduction; write out/results.json, out/README.md and the figures.

    After every run and baseline the progress is saved in out/checkpoint.json; with
    `resume`, the steps done there are kept and an interrupted run is resumed from its
    last generation in the database."""
    from api.app import create_app
    from core.settings import load_settings
    from dispatch.backends import LocalDispatcher
    from gaitlab.app.baselines import SINE_JOB_FUNCTION, run_baseline
    from gaitlab.app.client import GaitlabClient
    from gaitlab.wiring.database import open_database

    scale = SCALES[scale_name]
    settings = settings or load_settings()
    settings.home.mkdir(parents=True, exist_ok=True)
    out = Path(out)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    sessions = open_database(settings.database)
    workers = settings.local_workers or __import__("os").cpu_count() or 1
    started = time.monotonic()
    checkpoint = out / CHECKPOINT
    state = _load_checkpoint(
        checkpoint, {"scale": scale.name, "seed": seed, "seeds": seeds}, resume
    )
    elapsed = float(state.get("wall_seconds") or 0.0)

    def save() -> None:
        state["wall_seconds"] = elapsed + time.monotonic() - started
        _save(checkpoint, state)

    per_episode = measure_episode_seconds()
    plan = estimate(scale, seeds, seed, episode_seconds=per_episode, workers=workers)
    stored = state.get("estimate")
    if stored and [list(r) for r in stored["rows"]] == [list(r) for r in plan["rows"]]:
        plan = stored  # the estimate made before the first step, not after the crash
    state["estimate"] = plan
    done_steps = len(state["runs"]) + sum(len(v) for v in state["baselines"].values())
    done_steps += sum(len(v) for v in state["sync_runs"].values())
    log(
        f"[reproduce] scale {scale.name}: {plan['episodes']} episodes, estimated "
        f"{_minutes(plan['seconds'])} on {workers} workers ({per_episode:.2f} s per 10 s "
        "episode measured)" + (f"; resuming with {done_steps} steps done" if done_steps else "")
    )

    runs_pool = LocalDispatcher(settings.local_workers, max_attempts=3)
    sine_pool = LocalDispatcher(
        settings.local_workers, max_attempts=3, job_function=SINE_JOB_FUNCTION
    )
    client = GaitlabClient("local database", app=create_app(settings, sessions=sessions))
    configs: dict[str, ExperimentConfig] = {}
    results: dict[str, Any] = {"runs": state["runs"], "baselines": state["baselines"]}
    try:
        for exp in experiments(scale):
            config = _config(scale, exp.preset, exp.overrides, seed, f"reproduce-{exp.key}")
            configs[exp.key] = config
            if exp.key in state["runs"]:
                _check_kept(client, state["runs"][exp.key], config, exp.key, checkpoint)
            else:
                log(f"[reproduce] {exp.key}: running")
                run_id, status, wall = _drive_or_resume(
                    sessions, settings, runs_pool, exp.preset, config, state, exp.key, save, log
                )
                record = _run_record(client, run_id, status, wall, config)
                record["title"] = exp.title
                state["runs"][exp.key] = record
                state["pending"] = None
                save()
                log(
                    f"[reproduce] {exp.key}: run {run_id} {status}, {record['evaluations']} "
                    f"evaluations, best {_fmt(record['best_fitness'])}, {_minutes(wall)}"
                )
            if not exp.baselines:
                continue
            budget = max(state["runs"][exp.key]["evaluations"], 1)
            done = state["baselines"].setdefault(exp.key, {})
            open_floor = _config(
                scale,
                exp.preset,
                {**exp.overrides, "arena.wall_height": 0.0},
                seed,
                f"reproduce-{exp.key}-open",
            )
            for method, n, cfg, pool in (
                ("reference", 1, config, sine_pool),
                ("reference_open", 1, open_floor, sine_pool),
                ("random", budget, config, runs_pool),
                ("cma", budget, config, sine_pool),
            ):
                if method in done:
                    continue
                name = method.removesuffix("_open")
                outcome = run_baseline(name, cfg, n, seed, dispatcher=pool)
                done[method] = outcome.to_dict()
                save()
                log(
                    f"[reproduce] {exp.key} {method}: {outcome.evaluations} evaluations, "
                    f"best {_fmt(outcome.best_fitness)}, {_minutes(outcome.seconds)}"
                )
        # sync: the fixed program is this reproduction's crab-walk champion.
        pair = _champion_pair(sessions, state["runs"]["crab-walk"]["run_id"])
        if pair is not None:
            program = f"; function-set {pair['function_set']}\n" + "\n".join(pair["programs"])
            for model in ("steady", "generational"):
                for s in range(seed, seed + seeds):
                    config = _sync_config(scale, program, model, s)
                    step = f"sync-{model}-s{s}"
                    kept = [r for r in state["sync_runs"][model] if r["config"]["seed"] == s]
                    if kept:
                        _check_kept(client, kept[0], config, step, checkpoint)
                        continue
                    run_id, status, wall = _drive_or_resume(
                        sessions, settings, runs_pool, "sync", config, state, step, save, log
                    )
                    record = _run_record(client, run_id, status, wall, config)
                    state["sync_runs"][model].append(record)
                    state["pending"] = None
                    save()
                    final = record["curve"][-1]["best_s"] if record["curve"] else None
                    log(
                        f"[reproduce] sync {model} seed {s}: run {run_id}, "
                        f"{record['evaluations']} evaluations, final {_fmt(final)}"
                    )
            results["sync"] = {
                "original": pair["fitness"],
                "seeds": list(range(seed, seed + seeds)),
                "runs": state["sync_runs"],
            }
        else:
            results["sync"] = None
        results.update(
            scale={"name": scale.name, "description": scale.description},
            scale_ratio=_scale_ratio(scale, configs),
            estimate={k: v for k, v in plan.items() if k != "rows"} | {"rows": plan["rows"]},
            machine=f"{platform.machine()}, {workers} workers",
            command=command
            or f"gaitlab reproduce --scale {scale.name} --out {out} --seeds {seeds}",
            database=settings.database,
            out=str(out),
        )
        _measure_runs(results, sessions, client, configs)
        _draw(results, sessions, client, configs, out, gif=gif, gif_fps=scale.gif_fps, log=log)
    finally:
        client.close()
        runs_pool.close()
        sine_pool.close()
    results["wall_seconds"] = elapsed + time.monotonic() - started
    results["finished_at"] = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    _finish(results, out, configs)
    checkpoint.unlink(missing_ok=True)
    log(f"[reproduce] wrote {out / 'README.md'} in {_minutes(results['wall_seconds'])}")
    return results


def _scale_ratio(scale: Scale, configs: Mapping[str, ExperimentConfig]) -> str:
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


def redraw(
    out: Path = Path("docs/results"),
    *,
    settings: Any = None,
    gif: bool = True,
    log: Callable[[str], None] = print,
) -> dict[str, Any]:
    """Redraw every figure of a finished reproduction from the database, then refill
    results.json and README.md (the baselines, which are not runs, come from results.json)."""
    from api.app import create_app
    from core.settings import load_settings
    from gaitlab.app.client import ClientError, GaitlabClient
    from gaitlab.wiring.database import open_database

    out = Path(out)
    source = out / "results.json"
    if not source.exists():
        raise FileNotFoundError(
            f"{source} does not exist: run `gaitlab reproduce --out {out}` first"
        )
    results = json.loads(source.read_text())
    settings = settings or load_settings()
    sessions = open_database(settings.database)
    client = GaitlabClient("local database", app=create_app(settings, sessions=sessions))
    try:
        try:
            configs = _configs_of(results, client)
        except ClientError as error:
            raise LookupError(
                f"{source} names runs that are not in {settings.database} ({error}); set "
                "GAITLAB_HOME or GAITLAB_DATABASE_URL to the reproduction's database"
            ) from None
        _measure_runs(results, sessions, client, configs)
        scale = SCALES[results["scale"]["name"]]
        _draw(results, sessions, client, configs, out, gif=gif, gif_fps=scale.gif_fps, log=log)
    finally:
        client.close()
    results["redrawn_at"] = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    results["out"] = str(out)
    _finish(results, out, configs)
    log(f"[report] redrew the figures and wrote {out / 'README.md'}")
    return results
