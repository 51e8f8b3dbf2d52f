"""The reproduction's README and its comparison figures, drawn from results.json."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from gaitlab.app.report import new_figure
from gaitlab.app.reproduction.plan import PAPER
from gaitlab.app.reproduction.records import RunRecord, SyncRunRecord, Verdict, WalkMeasures

__all__ = ["render_readme"]

# The per-run figures come from gaitlab.app.report; these two compare runs with each other.


def _gaitlab_curve(record: RunRecord) -> tuple[list[float], list[float]]:
    """Best fitness so far against evaluations: the same axes as the baselines' curves."""
    xs: list[float] = []
    ys: list[float] = []
    best = math.inf
    for point in record.curve:
        values = [v for v in (point.champion, point.best_f, point.best_s) if v is not None]
        if values:
            best = min(best, *values)
        xs.append(float(point.evaluations_total or 0))
        ys.append(best)
    return xs, ys


def _baseline_figure(
    task: str, record: RunRecord, baselines: Mapping[str, Any], path: Path
) -> Path:
    """A gaitlab run's curve against random search, CMA-ES and the reference gait."""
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


def _sync_figure(records: Mapping[str, Sequence[RunRecord]], original: float, path: Path) -> Path:
    """Each sync run's best EA-s fitness against evaluations, and the original pair's."""
    fig = new_figure()
    ax = fig.subplots()
    colours = {"steady": "tab:blue", "generational": "tab:red"}
    for model, runs in records.items():
        for index, record in enumerate(runs):
            xs = [float(point.evaluations_total or 0) for point in record.curve]
            ys = [point.best_s for point in record.curve]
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


def _fmt(value: Any, digits: int = 3) -> str:
    """A measured value as the README, the evidence and the log show it ("n/a": unmeasured)."""
    # Only floats get digits: counts and run ids stay integers in the text.
    if value is None:
        return "n/a"
    if isinstance(value, float):
        if not math.isfinite(value):
            return "n/a"
        return f"{value:.{digits}f}"
    return str(value)


def _verdict(ok: bool | None) -> str:
    """A finding's or target's outcome, in bold."""
    return {True: "**confirmed**", False: "**not confirmed**", None: "**not measured**"}[ok]


def _rel(path: str | Path, out: Path) -> str:
    """A figure's link from the README in `out` (as given when it lies elsewhere)."""
    try:
        return Path(path).resolve().relative_to(out.resolve()).as_posix()
    except ValueError:
        return Path(path).as_posix()


def _minutes(seconds: float) -> str:
    """A wall time in seconds below a minute, in minutes from there."""
    return f"{seconds / 60:.1f} min" if seconds >= 60 else f"{seconds:.1f} s"


def _desk_sentence(results: Mapping[str, Any]) -> str:
    """Where the walls and the target are, so the distances in the table can be read."""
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
    """A baseline's mean body height in block heights (the posture band's unit)."""
    height = (baseline.get("measurements") or {}).get("mean_height")
    return None if height is None else float(height) / block


def _header(results: Mapping[str, Any]) -> list[str]:
    """Where the numbers come from, the scale against the thesis's, and how to rerun."""
    scale = results["scale"]
    return [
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
    ]


def _verdict_lines(verdicts: Sequence[Mapping[str, Any]]) -> list[str]:
    """One bullet per finding or target: the claim, its outcome, the evidence."""
    out = []
    for item in verdicts:
        v = Verdict.from_dict(item)
        out.append(f"- {v.claim}: {_verdict(v.ok)}. {v.evidence}.")
    return out


def _baseline_table(results: Mapping[str, Any], runs: Mapping[str, RunRecord]) -> list[str]:
    """gaitlab's run of each task with baselines, then each baseline on its budget."""
    block = float(results["block_size"])
    lines = [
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
        run = runs[task]
        m = _measures(run)
        lines.append(
            f"| {task} | gaitlab (run {run.run_id}) | {run.evaluations} | "
            f"{_fmt(run.best_fitness)} | {_fmt(m.distance)} | "
            f"{_fmt(m.height_blocks, 2)} | "
            f"{_minutes(run.wall_seconds)} |"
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
    return lines


def _experiment_sections(
    results: Mapping[str, Any], runs: Mapping[str, RunRecord], out: Path
) -> list[str]:
    """One section per run: its config, budget, measures and figures."""
    lines = ["## Experiments", ""]
    for key, run in runs.items():
        m = _measures(run)
        cfg = ", ".join(f"{k}={v}" for k, v in run.config.items())
        lines += [
            f"### {key}: {run.title}",
            "",
            f"- run {run.run_id} ({run.status}), config: {cfg}",
            f"- evaluations used: {run.evaluations} (pair evaluations asked by the engine; "
            f"cache hits {run.cache_hits}); generations {run.generations}; wall time "
            f"{_minutes(run.wall_seconds)}",
            f"- best fitness {_fmt(run.best_fitness)}; distance in "
            f"{results['duration']:g} s {_fmt(m.distance)} m; straight "
            f"{_fmt(m.distance_straight)} m; path {_fmt(m.path_length)} m; "
            f"mean height {_fmt(m.height_blocks, 2)} block heights",
            "",
        ]
        if run.figures is None:
            raise KeyError(f"run {key} has no figures: draw them before the README")
        for fig in run.figures:
            lines.append(f"![{Path(fig).stem}]({_rel(fig, out)})")
        lines.append("")
    return lines


def _sync_section(sync: Mapping[str, Any], runs: Mapping[str, RunRecord], out: Path) -> list[str]:
    """The sync runs of both EA-s models, one row per seed, and their figure."""
    lines = [
        "### sync: steady state vs generational EA-s",
        "",
        f"Fixed program: the crab-walk champion of this reproduction (run "
        f"{runs['crab-walk'].run_id}), original pair fitness "
        f"{_fmt(sync['original'])}. Seeds {sync['seeds']}.",
        "",
        "| model | seed | run | evaluations | final best EA-s | gap to original | wall |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for model, records in sync["runs"].items():
        for data in records:
            r = SyncRunRecord.from_dict(data)
            lines.append(
                f"| {model} | {r.run.config['seed']} | {r.run.run_id} | {r.run.evaluations} | "
                f"{_fmt(r.final_best_s)} | {_fmt(r.gap)} | "
                f"{_minutes(r.run.wall_seconds)} |"
            )
    lines += ["", f"![sync]({_rel(sync['figure'], out)})", ""]
    return lines


def _measures(run: RunRecord) -> WalkMeasures:
    # Measures are set by measure._measure_runs; a README without them would say "n/a" for
    # values that were measured, so a record without them is an error, as it always was.
    if run.measures is None:
        raise KeyError(f"run {run.run_id} has no measures: measure the runs before the README")
    return run.measures


def render_readme(results: Mapping[str, Any], out: Path) -> str:
    """docs/results/README.md from the measured results (results.json)."""
    runs = {key: RunRecord.from_dict(data) for key, data in results["runs"].items()}
    lines = _header(results)
    lines += ["## Thesis findings (SPEC section 7)", "", *_verdict_lines(results["findings"])]
    lines += ["", "## Targets of issue 8", "", *_verdict_lines(results["targets"]), ""]
    lines += _baseline_table(results, runs)
    lines += ["", *_experiment_sections(results, runs, out)]
    sync = results.get("sync")
    if sync:
        lines += _sync_section(sync, runs, out)
    return "\n".join(lines) + "\n"
