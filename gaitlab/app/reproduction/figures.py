"""The reproduction's figures, drawn from results.json and the figures' sources beside them
(figures/KEY/runs.json), so no database is needed to redraw them."""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from gaitlab.app.report import new_figure, plot_spread, write_report, write_seeds_figure
from gaitlab.app.reproduction.records import RunRecord
from gaitlab.app.reproduction.stats import finite, median
from gaitlab.app.reproduction.tips import draw_tips, is_limb

__all__ = ["read_sources", "write_sources"]

SOURCES = "runs.json"
COLOURS = {"gaitlab": "tab:blue", "random": "tab:orange", "cma": "tab:green"}


def _rel(path: Path, out: Path) -> str:
    return path.relative_to(out).as_posix()


def write_sources(out: Path, key: str, sources: Sequence[Mapping[str, Any]]) -> Path:
    """figures/KEY/runs.json: what every run's figures of experiment KEY are drawn from."""
    path = out / "figures" / key / SOURCES
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps({"experiment": key, "runs": list(sources)}, indent=1))
    tmp.replace(path)
    return path


def read_sources(out: Path, key: str) -> list[dict[str, Any]] | None:
    """The sources of experiment KEY's figures, None when they were never written."""
    path = out / "figures" / key / SOURCES
    if not path.exists():
        return None
    runs: list[dict[str, Any]] = json.loads(path.read_text())["runs"]
    return runs


def _champion_fitness(generation: Mapping[str, Any]) -> float:
    """The champion's fitness after a generation (its best pair, if no champion stat)."""
    for value in (generation["stats"].get("champion"), generation.get("best_f")):
        if value is not None:
            return float(value)
    return math.nan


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


def draw_experiment(
    out: Path,
    key: str,
    entry: dict[str, Any],
    sources: Sequence[dict[str, Any]],
    *,
    gif: Callable[[Mapping[str, Any], Path], Path] | None,
    tips: Callable[[Mapping[str, Any]], dict[str, Any] | None] | None = None,
) -> bool:
    """The first seed's run figures (and GIF), and with several seeds the seeds figure;
    the paths go into the records (relative to `out`). A task scored on leg tips gets its
    tips drawn, not the centre block: measured with `tips` into the source where it has
    none (True: a source changed, write the sources again)."""
    folder = out / "figures" / key
    first = sources[0]
    changed = False
    if is_limb(first) and first.get("tips") is None and tips is not None:
        first["tips"] = tips(first)
        changed = first["tips"] is not None
    limb = is_limb(first) and first.get("tips") is not None
    trajectory = None if limb else first["trajectory"]
    paths = write_report(first["run"], first["generations"], trajectory, folder)
    if limb:
        tips_path = folder / f"run-{first['run']['id']}-tips.png"
        paths.append(draw_tips(first["run"], first["tips"], tips_path))
    if gif is not None and first.get("champion"):
        paths.append(gif(first, folder / f"run-{first['run']['id']}-champion.gif"))
    entry["runs"][0]["figures"] = [_rel(p, out) for p in paths]
    if len(sources) > 1:
        curves = [
            (
                [float(g["generation"]) for g in s["generations"]],
                [_champion_fitness(g) for g in s["generations"]],
            )
            for s in sources
        ]
        trajectories = [(s.get("trajectory") or {}).get("points") or [] for s in sources]
        path = write_seeds_figure(
            f"{key}: {len(sources)} seeds", curves, trajectories, folder / "seeds.png"
        )
        entry["figures"] = [_rel(path, out)]
    return changed


def draw_baselines(
    out: Path, key: str, runs: Sequence[Mapping[str, Any]], baselines: dict[str, Any]
) -> None:
    """gaitlab's runs of `key` against random search, CMA-ES and the reference gait:
    best-so-far curves (median, min-max) and each seed's fitness and distance."""
    folder = out / "figures" / key
    folder.mkdir(parents=True, exist_ok=True)
    fig = new_figure()
    ax = fig.subplots()
    records = [RunRecord.from_dict(r) for r in runs]
    plot_spread(ax, [_gaitlab_curve(r) for r in records], label="gaitlab", color=COLOURS["gaitlab"])
    for method in ("random", "cma"):
        curves = [
            (list(range(1, len(b["curve"]) + 1)), b["curve"]) for b in baselines.get(method, [])
        ]
        plot_spread(ax, curves, label=f"{method} search", color=COLOURS[method])
    reference = baselines.get("reference")
    if reference:
        ax.axhline(reference["best_fitness"], color="black", ls=":", label="reference gait")
    ax.set_xlabel("evaluations")
    ax.set_ylabel("best fitness so far (lower is better)")
    ax.set_title(f"{key}: gaitlab vs baselines on the same budgets (band: min-max over seeds)")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    curves_path = folder / "baselines.png"
    fig.savefig(curves_path)

    fig = new_figure(10, 4.2)
    panels = fig.subplots(1, 2)
    values = {
        "gaitlab": (
            [r.get("best_fitness") for r in runs],
            [(r.get("measures") or {}).get("distance") for r in runs],
        ),
        **{
            m: (
                [b.get("best_fitness") for b in baselines.get(m, [])],
                [b.get("distance") for b in baselines.get(m, [])],
            )
            for m in ("random", "cma")
        },
    }
    for index, (ax, label) in enumerate(zip(panels, ("best fitness", "distance (m)"), strict=True)):
        for x, (method, pair) in enumerate(values.items()):
            ys = finite(pair[index])
            ax.plot([x] * len(ys), ys, "o", color=COLOURS[method], alpha=0.7)
            m = median(ys)
            if m is not None:
                ax.plot([x - 0.25, x + 0.25], [m, m], color="black", lw=2)
        if reference:
            value = reference["best_fitness"] if index == 0 else reference.get("distance")
            if value is not None:
                ax.axhline(value, color="black", ls=":", label="reference gait")
                ax.legend(loc="best", fontsize=8)
        ax.set_xticks(range(len(values)), list(values))
        ax.set_ylabel(label)
        ax.grid(alpha=0.3, axis="y")
    fig.suptitle(f"{key}: every seed (bar: median)")
    seeds_path = folder / "baselines-seeds.png"
    fig.savefig(seeds_path)
    baselines["figures"] = [_rel(curves_path, out), _rel(seeds_path, out)]


def draw_sync(out: Path, sync: dict[str, Any]) -> None:
    """Each sync run's best EA-s fitness against evaluations, per model (median, min-max),
    and the original pair's fitness."""
    fig = new_figure()
    ax = fig.subplots()
    colours = {"steady": "tab:blue", "generational": "tab:red"}
    for model, runs in (sync.get("runs") or {}).items():
        curves = []
        for data in runs:
            record = RunRecord.from_dict(data)
            xs = [float(p.evaluations_total or 0) for p in record.curve]
            ys = [math.nan if p.best_s is None else float(p.best_s) for p in record.curve]
            curves.append((xs, ys))
            ax.plot(xs, ys, color=colours.get(model, "gray"), alpha=0.25, lw=0.8)
        plot_spread(ax, curves, label=model, color=colours.get(model, "gray"))
    ax.axhline(sync["original"], color="black", ls=":", label="original parameters")
    ax.set_xlabel("evaluations")
    ax.set_ylabel("best EA-s fitness in the population")
    ax.set_title(f"sync, {sync['budget']} evaluations per run: steady state vs generational EA-s")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    path = out / "figures" / f"sync-{sync['budget']}.png"
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    sync["figure"] = _rel(path, out)


def draw_ablation(out: Path, ablation: dict[str, Any], band: tuple[float, float]) -> None:
    """The no-posture crab's body height at every level of every factor, seed by seed."""
    factors = ablation["factors"]
    fig = new_figure(4 * len(factors), 4.2)
    panels = fig.subplots(1, len(factors), squeeze=False)[0]
    for ax, factor in zip(panels, factors, strict=True):
        for x, level in enumerate(factor["levels"]):
            ys = finite(level["heights"])
            ax.plot([x] * len(ys), ys, "o", color="tab:blue", alpha=0.7)
            if level["median"] is not None:
                ax.plot([x - 0.25, x + 0.25], [level["median"]] * 2, color="black", lw=2)
        for edge in band:
            ax.axhline(edge, color="gray", ls="--", lw=0.8)
        ax.set_xticks(range(len(factor["levels"])), [lv["label"] for lv in factor["levels"]])
        ax.set_xlabel(factor["setting"])
        ax.set_ylabel("champion's mean body height (block heights)")
        ax.set_title(factor["name"], fontsize=10)
        ax.grid(alpha=0.3, axis="y")
    fig.suptitle(
        "ablation: the champions' body height, seed by seed (bar: median; dashed: the band)"
    )
    path = out / "figures" / "ablation.png"
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    ablation["figure"] = _rel(path, out)
