"""docs/results/README.md, filled from results.json (format 2) and the plan."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from gaitlab.app.reproduction import readings
from gaitlab.app.reproduction.against import against_lines
from gaitlab.app.reproduction.parts import MODELS, parts, thesis_differences
from gaitlab.app.reproduction.plan import PAPER, SCALES, Scale, _run_config, experiments
from gaitlab.app.reproduction.records import Verdict
from gaitlab.app.reproduction.results import part_status, sync_budgets
from gaitlab.app.reproduction.rules import rule_lines
from gaitlab.app.reproduction.stats import finite, spread
from gaitlab.app.reproduction.text import fmt, minutes, spread_text
from gaitlab.app.reproduction.verdicts import baseline_summary, compared_sizes
from gaitlab.app.reproduction.walks import walk_lines

__all__ = ["render_readme"]


def _cell(values: Sequence[Any], digits: int = 3) -> str:
    """A table cell: the value of one seed, or mean +- sd (min-max) of several."""
    s = spread(values)
    if s is None:
        return "n/a"
    if s.n == 1:
        return fmt(s.mean, digits)
    return (
        f"{fmt(s.mean, digits)} +- {fmt(s.sd, digits)} "
        f"({fmt(s.minimum, digits)}-{fmt(s.maximum, digits)})"
    )


def _range(values: Sequence[int]) -> str:
    """Evaluation budgets: the one value, or the lowest-highest."""
    kept = sorted(set(values))
    if not kept:
        return "n/a"
    return str(kept[0]) if len(kept) == 1 else f"{kept[0]}-{kept[-1]}"


def _verdict(ok: bool | None) -> str:
    return {True: "**confirmed**", False: "**not confirmed**", None: "**not judged**"}[ok]


def _base_command(results: Mapping[str, Any]) -> str:
    key = results["key"]
    command = (
        f"gaitlab reproduce --scale {key['scale']} --out {results.get('out', 'docs/results')} "
        f"--seeds {key['seeds']}"
    )
    return command + (f" --seed {key['seed']}" if key["seed"] != 1 else "")


def _scale_ratio(scale: Scale) -> str:
    """How this scale's walks compare with the thesis's 500 x 200."""
    paper = PAPER["walk"][0] * PAPER["walk"][1]
    exps = {e.key: e for e in experiments(scale)}
    shares = []
    for key in ("crab-walk", "crab-walk-long"):
        if key in exps:
            e = _run_config(scale, exps[key], 1).evolution
            pop, gen = e.programs.population, e.generations
            shares.append(f"{key} EA-f {pop} x {gen}, {pop * gen / paper:.2%}")
    return f"{'; '.join(shares)} of the thesis's {paper} individual-generations"


def _header(results: Mapping[str, Any], scale: Scale) -> list[str]:
    lines = [
        "# gaitlab: reproduction of the thesis experiments",
        "",
        f"Every number below was measured by `{_base_command(results)} --part NAME`, run "
        "part by part (the table of parts says which have run, when, and what the others "
        "will cost). This file is a template filled from `results.json`; the figures are "
        "drawn from it and from `figures/*/runs.json`, so neither needs the database. Both are "
        "written again as soon as a part finishes.",
        "",
    ]
    legacy = results.get("legacy")
    if legacy:
        redrawn = (
            f", redrawn from its database on {legacy['redrawn_at']}"
            if legacy.get("redrawn_at")
            else ""
        )
        lines += [
            "Results of parts not yet run under this plan come from an earlier reproduction "
            f"that ran every experiment once (one seed per walk, sync over "
            f"{results['key']['seeds']} seeds): `{legacy['command']}` on "
            f"{legacy['finished_at']} ({legacy['machine']}; "
            f"{minutes(float(legacy.get('wall_seconds') or 0))}{redrawn}). Its verdicts are "
            "judged here by today's criteria: the rank tests need "
            "5 seeds per group, so its one-seed walks are not judged where a test decides.",
            "",
        ]
    if results.get("redrawn_at"):
        lines += [f"Figures and this file were last redrawn on {results['redrawn_at']}.", ""]
    lines += [
        f"**Scale `{scale.name}`**: {scale.description}. The thesis ran EA-f "
        f"{PAPER['walk'][0]} x {PAPER['walk'][1]} generations on the walks "
        f"({PAPER['limb'][0]} x {PAPER['limb'][1]} on one-leg and two-legs); this scale uses "
        f"{_scale_ratio(scale)}. Each experiment below lists every setting that differs from "
        "the thesis, and the settings that are the project's reading where the thesis gives "
        "none.",
        "",
    ]
    return lines


def _parts_table(results: Mapping[str, Any], scale: Scale) -> list[str]:
    estimate = results.get("estimate") or {}
    planned = estimate.get("parts") or {}
    workers = estimate.get("workers", "?")
    lines = [
        "## Parts",
        "",
        f"Estimates: the engine's exact evaluation counts (cache hits counted as episodes) at "
        f"{fmt(estimate.get('episode_seconds'), 2)} s per 10 s episode, measured, on {workers} "
        "workers (`gaitlab reproduce --estimate` measures it again).",
        "",
        "| part | what | status | episodes (estimated) | estimated time | measured wall | "
        "finished |",
        "| --- | --- | --- | ---: | ---: | ---: | --- |",
    ]
    todo = []
    for part in parts(scale):
        status = part_status(results, part)
        done = results["parts"].get(part.name)
        plan = (done or {}).get("estimate") or planned.get(part.name) or {}
        if status["done"] and status["present"] < status["steps"]:
            text = (
                f"done with {status['present']} of the {status['steps']} runs the plan now "
                "asks for (recorded with fewer seeds)"
            )
        elif status["done"]:
            text = "done"
        elif status["present"]:
            text = (
                f"not run yet ({status['present']} of {status['steps']} runs from the "
                "earlier reproduction)"
            )
        else:
            text = "not run yet"
        if not status["done"]:
            todo.append(part.name)
        lines.append(
            f"| {part.name} | {part.summary} | {text} | {plan.get('episodes', 'n/a')} | "
            f"{minutes(plan['seconds']) if 'seconds' in plan else 'n/a'} | "
            f"{minutes(done['wall_seconds']) if done else ''} | "
            f"{done['finished_at'] if done else ''} |"
        )
    lines.append("")
    if todo:
        lines += [
            "The parts not done yet, in an order that keeps their dependencies first "
            "(baselines and sync need their walks; add `--resume` after an interruption):",
            "",
            "```",
            *[f"{_base_command(results)} --part {name}" for name in todo],
            "```",
            "",
        ]
    return lines


def _verdict_lines(verdicts: Sequence[Mapping[str, Any]]) -> list[str]:
    out = []
    for item in verdicts:
        v = Verdict.from_dict(item)
        out.append(f"- {v.claim}: {_verdict(v.ok)}. {v.evidence}.")
    return out


def _ablation_lines(results: Mapping[str, Any]) -> list[str]:
    ablation = results.get("ablation") or {}
    lines = [
        "## Ablation: the no-posture crab's body height over torso force, speed cap and "
        "posture weight",
        "",
        ablation.get("sentence", "The ablation has not run yet."),
        "",
        "| factor | level | experiment | seeds | body height (blocks) | distance (m, median) |",
        "| --- | --- | --- | ---: | ---: | ---: |",
    ]
    for factor in ablation.get("factors", []):
        for level in factor["levels"]:
            lines.append(
                f"| {factor['name']} ({factor['setting']}) | {level['label']} | {level['key']} "
                f"| {len(finite(level['heights']))} | {_cell(level['heights'], 2)} | "
                f"{fmt(level['distance'])} |"
            )
    notes = [f"{f['name']}: {f['note']}" for f in ablation.get("factors", []) if f["note"]]
    lines += ["", *([f"({'; '.join(notes)}.)", ""] if notes else [])]
    if ablation.get("figure"):
        lines += [f"![ablation]({ablation['figure']})", ""]
    return lines


def _blocks(outcome: Mapping[str, Any], block: float) -> float | None:
    height = (outcome.get("measurements") or {}).get("mean_height")
    return None if height is None else float(height) / block


def _baseline_lines(results: Mapping[str, Any], scale: Scale) -> list[str]:
    block = float(results.get("block_size") or 0.1254)
    desk = results.get("desk")
    lines = [
        "## gaitlab vs the baselines (same fitness, same evaluations)",
        "",
        f"Distance = distance covered along the course in the episode "
        f"({results.get('duration', 10.0):g} s). Fitness is what evolution minimised: the "
        "closest approach of the centre block to the target (moved on by the jump prevention) "
        "plus the lateral-drift and posture terms, so lower is better. Random search and "
        "CMA-ES get, seed by seed, the evaluations gaitlab's run of that seed used; cells "
        "are one seed's value or mean +- sd (min-max) over the seeds.",
    ]
    if desk:
        lines[-1] += (
            f" The desk is {2 * desk['half_size']:g} m wide with {desk['wall_height'] * 100:g} cm "
            f"walls at +-{desk['half_size']:g} m; the crab-walk target is at y = "
            f"{desk['target'][1]:g} m, beyond the left wall ('reference, no walls': the same "
            "gait on an open floor)."
        )
    lines += [
        "",
        "| task | method | seeds | evaluations | best fitness | distance (m) | body height "
        "(blocks) | wall time (sum) |",
        "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    figures: list[str] = []
    for exp in (e for e in experiments(scale) if e.baselines):
        runs = (results["experiments"].get(exp.key) or {}).get("runs") or []
        base = results["baselines"].get(exp.key) or {}
        if not runs and not base:
            lines.append(
                f"| {exp.key} | (part baselines-{exp.key.split('-')[0]} not run yet) | | | | | | |"
            )
            continue
        evals = [r["evaluations"] for r in runs]
        ids = ", ".join(str(r["run_id"]) for r in runs)
        lines.append(
            f"| {exp.key} | gaitlab (run{'s' if len(runs) > 1 else ''} {ids}) | {len(runs)} | "
            f"{_range(evals)} | "
            f"{_cell([r.get('best_fitness') for r in runs])} | "
            f"{_cell([(r.get('measures') or {}).get('distance') for r in runs])} | "
            f"{_cell([(r.get('measures') or {}).get('height_blocks') for r in runs], 2)} | "
            f"{minutes(sum(r['wall_seconds'] for r in runs))} |"
        )
        for method in ("random", "cma", "reference", "reference_open"):
            found = base.get(method)
            if not found:
                continue
            outcomes = found if isinstance(found, list) else [found]
            name = "reference, no walls" if method == "reference_open" else method
            lines.append(
                f"| {exp.key} | {name} | {len(outcomes)} | "
                f"{_range([b['evaluations'] for b in outcomes])} | "
                f"{_cell([b['best_fitness'] for b in outcomes])} | "
                f"{_cell([b['distance'] for b in outcomes])} | "
                f"{_cell([_blocks(b, block) for b in outcomes], 2)} | "
                f"{minutes(sum(b['seconds'] for b in outcomes))} |"
            )
        figures += base.get("figures") or []
    lines += ["", baseline_summary(results) + " (The rule, p and seeds: the targets above.)", ""]
    lines += [
        "The project's reading where the thesis is silent: "
        + "; ".join(readings.baseline_readings())
        + ".",
        "",
    ]
    for figure in figures:
        lines.append(f"![{Path(figure).stem}]({figure})")
    return [*lines, ""] if figures else lines


def _differences(scale: Scale, key: str, **kw: Any) -> str:
    diffs = thesis_differences(scale, key, **kw)
    if not diffs:
        return "none"
    return ", ".join(f"`{name}` {ours} (thesis {theirs})" for name, ours, theirs in diffs)


def _experiment_lines(results: Mapping[str, Any], scale: Scale) -> list[str]:
    lines = ["## Experiments", ""]
    known = {e.key: e for e in experiments(scale)}
    for key, exp in known.items():
        entry = results["experiments"].get(key)
        lines += [f"### {key}: {exp.title}", ""]
        lines.append(
            f"- part `{exp.part}`; "
            + (
                f"every seed ({results['seeds']})"
                if exp.repeated
                else f"seed {results['seeds'][0]}"
            )
            + f"; settings that differ from the thesis: {_differences(scale, key)}"
        )
        repeated = len(results["seeds"]) if exp.repeated else 1
        lines.append(
            "- the project's reading where the thesis is silent: "
            + "; ".join(readings.experiment_readings(scale, key, repeated))
        )
        if not entry:
            lines += ["- not run yet", ""]
            continue
        runs = entry["runs"]
        config = {k: v for k, v in runs[0]["config"].items() if k != "seed"}
        lines += [
            "- config of its runs: " + ", ".join(f"{k}={v}" for k, v in config.items()),
            "",
            "| seed | run | status | evaluations | cache hits | best fitness | distance (m) | "
            "straightness | turn (deg) | body height (blocks) | wall |",
            "| ---: | ---: | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
        ]
        for r in runs:
            m = r.get("measures") or {}
            lines.append(
                f"| {r['config']['seed']} | {r['run_id']} | {r['status']} | {r['evaluations']} | "
                f"{r['cache_hits']} | {fmt(r['best_fitness'])} | {fmt(m.get('distance'))} | "
                f"{fmt(m.get('straightness'), 2)} | {fmt(m.get('turn_degrees'), 1)} | "
                f"{fmt(m.get('height_blocks'), 2)} | {minutes(r['wall_seconds'])} |"
            )
        lines.append("")
        if len(runs) > 1:
            measures = [r.get("measures") or {} for r in runs]
            lines += [
                f"Over the seeds: best fitness {spread_text([r['best_fitness'] for r in runs])}; "
                f"distance {spread_text([m.get('distance') for m in measures], unit='m')}; body "
                f"height {spread_text([m.get('height_blocks') for m in measures], 2)} block "
                "heights.",
                "",
            ]
        for figure in [*(runs[0].get("figures") or []), *(entry.get("figures") or [])]:
            lines.append(f"![{Path(figure).stem}]({figure})")
        lines.append("")
    return lines


def _sync_lines(results: Mapping[str, Any], scale: Scale) -> list[str]:
    lines = ["### sync: steady state vs generational EA-s", ""]
    budgets = sync_budgets(results)
    lines += [
        "Fixed program: the crab-walk champion of this reproduction's first seed; EA-s "
        "alone evolves the legs' directions and phases. The gap is the run's final best EA-s "
        "fitness minus the original pair's; the flags differing and the phase distance "
        "(mean per leg, on the circle, in periods; random phases give 0.25) compare the "
        "run's champion, the best pair it evaluated, with the original pair's sync. How the "
        "gap changes with the budget:",
        "",
        "| budget (evaluations per run) | steady: gap | generational: gap | seeds |",
        "| ---: | ---: | ---: | ---: |",
    ]
    for budget in budgets:
        sync = results["sync"].get(str(budget)) or {}
        runs = sync.get("runs") or {}
        gaps = {m: [r.get("gap") for r in runs.get(m, [])] for m in MODELS}
        lines.append(
            f"| {budget} | {_cell(gaps['steady'])} | {_cell(gaps['generational'])} | "
            f"{len(finite(gaps['steady']))} |"
            if sync
            else f"| {budget} | not run yet | not run yet | |"
        )
    lines.append("")
    for budget in budgets:
        sync = results["sync"].get(str(budget)) or {}
        lines += [
            f"#### sync-{budget}: {budget} evaluations per run",
            "",
            "- settings that differ from the thesis: "
            + (
                _differences(scale, "", sync_budget=budget)
                if budget in [s.budget for s in scale.syncs]
                else "n/a"
            ),
        ]
        if not sync:
            lines += ["- not run yet", ""]
            continue
        setting = next((s for s in scale.syncs if s.budget == budget), None)
        population = (sync.get("runs") or {}).get("steady", [{}])[0].get("config", {})
        lines.append(
            "- the project's reading where the thesis is silent: "
            + "; ".join(
                readings.sync_readings(
                    budget,
                    int(population.get("sync.population") or 0),
                    len(sync.get("seeds") or []),
                )
            )
            + ("" if setting is not None else " (a budget of an earlier plan)")
        )
        original = sync.get("original_sync")
        lines += [
            f"- fixed program: the champion of run {sync.get('program_run', 'n/a')}; original "
            f"pair fitness {fmt(sync['original'])}"
            + (
                f", original sync {original.get('spec')}"
                if original and original.get("spec")
                else ""
            )
            + f"; seeds {sync['seeds']}",
            "",
            "| model | seed | run | evaluations | final best EA-s | gap to original | flags "
            "differing | phase distance | wall |",
            "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
        ]
        for model, records in (sync.get("runs") or {}).items():
            for r in records:
                lines.append(
                    f"| {model} | {r['config']['seed']} | {r['run_id']} | {r['evaluations']} | "
                    f"{fmt(r['final_best_s'])} | {fmt(r['gap'])} | "
                    f"{fmt(r.get('flag_mismatches'))} | {fmt(r.get('phase_distance'))} | "
                    f"{minutes(r['wall_seconds'])} |"
                )
        lines.append("")
        if sync.get("figure"):
            lines += [f"![sync-{budget}]({sync['figure']})", ""]
    return lines


def render_readme(
    results: Mapping[str, Any],
    out: Path | None = None,
    against: Mapping[str, Any] | None = None,
) -> str:
    """docs/results/README.md from the results (format 2; figure paths relative to it);
    with `against` (another reproduction's judged results), the two scales side by side."""
    scale = SCALES[results["scale"]["name"]]
    lines = _header(results, scale)
    lines += _parts_table(results, scale)
    planned = {
        s.part: s.seeds
        for s in scale.syncs
        if s.seeds > len((results["sync"].get(str(s.budget)) or {}).get("seeds") or [])
    }
    lines += rule_lines(compared_sizes(results), planned)
    lines += ["## Thesis findings (thesis 7.2)", "", *_verdict_lines(results["findings"])]
    lines += [
        "",
        "## Targets: the reference gait, random search, CMA-ES and sync",
        "",
        *_verdict_lines(results["targets"]),
        "",
    ]
    lines += against_lines(results, against)
    lines += walk_lines(results)
    lines += _ablation_lines(results)
    lines += _baseline_lines(results, scale)
    lines += _experiment_lines(results, scale)
    lines += _sync_lines(results, scale)
    return "\n".join(lines).rstrip("\n") + "\n"
