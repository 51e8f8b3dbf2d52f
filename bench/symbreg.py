"""gaitlab's EA-f GP engine against DEAP's `gp` module on symbolic regression, no physics.

Run: .venv/bin/python bench/symbreg.py [--seeds 30] [--problems quartic sextic]
     [--profiles deap thesis] [--population 300] [--generations 40] [--jobs 1] [--json PATH]
     .venv/bin/python bench/symbreg.py --report SAVED.json ... [--json PATH]

gaitlab runs through its own ask/tell: evolution.engine.Coevolution with sync disabled
(the one-leg mode) and one segment; each PairRequest's LISP text is parsed back with
evolution.lisp (cached by text) and evaluated vectorised over the points with
evolution.targets.evaluate_tree; the error told is the mean absolute error. DEAP runs
algorithms.eaSimple with gp.genHalfAndHalf, gp.cxOnePoint, gp.mutUniform and gp.staticLimit
over the same function set (bench/symbreg_deap.py). Both are scored by
bench/symbreg_problems.score: mean absolute error, and Koza's hits (|error| < 0.01; a run
succeeds when some program it evaluated hits every point).

Profiles: "deap" is DEAP's examples/gp/symbreg.py operators (crossover 0.5, mutation 0.1,
tournament 3), "thesis" the thesis's (0.9, 0.005, 7; thesis 5.1.4-5.1.5). Both use
gaitlab's ramped half-and-half depths 2-5 (thesis 5.1.3) and Koza's depth limit 17.
gaitlab runs twice: "gaitlab-r1" (plain tournament, bloat_r = 1, no size limit to speak
of: like for like) and "gaitlab" (its defaults: proportional tournament r = 0.9,
2000 nodes). Per problem and profile, each gaitlab variant is tested against DEAP: success
with Fisher's exact test, final best error with Mann-Whitney U, one-sided (gaitlab worse)
and two-sided. It prints the table and writes every seed's numbers to --json.
"""

from __future__ import annotations

import argparse
import datetime
import json
import multiprocessing
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from scipy.stats import fisher_exact, mannwhitneyu  # noqa: E402

from bench.symbreg_deap import ERC_RANGE, DeapSettings, run_deap  # noqa: E402
from bench.symbreg_problems import PROBLEMS, Problem, Tracker, score  # noqa: E402
from evolution.config import EvolutionConfig  # noqa: E402
from evolution.engine import Coevolution  # noqa: E402
from evolution.lisp import parse_tree  # noqa: E402
from evolution.targets import evaluate_tree  # noqa: E402

__all__ = ["PROFILES", "Profile", "compare", "gaitlab_config", "one_run", "run_gaitlab"]


@dataclass(frozen=True)
class Profile:
    name: str
    crossover_p: float
    mutation_p: float
    tournament_size: int
    init_min_depth: int = 2  # thesis 5.1.3
    init_max_depth: int = 5
    max_depth: int = 17  # Koza's static limit


PROFILES = {
    "deap": Profile("deap", 0.5, 0.1, 3),  # DEAP's examples/gp/symbreg.py
    "thesis": Profile("thesis", 0.9, 0.005, 7),  # thesis 5.1.4, 5.1.5
}
VARIANTS = {"gaitlab-r1": (1.0, 100_000), "gaitlab": (0.9, 2000)}  # (bloat_r, max_size)
ENGINES = ("deap", *VARIANTS)


def gaitlab_config(
    profile: Profile, population: int, generations: int, bloat_r: float, max_size: int
) -> EvolutionConfig:
    """EA-f alone (sync disabled), one segment; generations counts the initial one too."""
    return EvolutionConfig.model_validate(
        {
            "generations": generations + 1,  # eaSimple's ngen breeds ngen after the first
            "sync": {"enabled": False},
            "programs": {
                "population": population,
                "segments": 1,
                "init_min_depth": profile.init_min_depth,
                "init_max_depth": profile.init_max_depth,
                "tournament_size": profile.tournament_size,
                "crossover_p": profile.crossover_p,
                "mutation_p": profile.mutation_p,
                "max_depth": profile.max_depth,
                "max_size": max_size,
                "bloat_r": bloat_r,
                "erc_low": ERC_RANGE[0],
                "erc_high": ERC_RANGE[1],
            },
        }
    )


def run_gaitlab(problem: Problem, config: EvolutionConfig, seed: int) -> Tracker:
    """One engine run through ask/tell; every told program is recorded."""
    engine = Coevolution(config, seed)
    tracker = Tracker(problem)
    cache: dict[str, tuple[Any, int]] = {}
    while not engine.finished:
        told = {}
        for request in engine.ask():
            (text,) = request.programs
            if text not in cache:
                tree = parse_tree(text, request.function_set)
                cache[text] = (score(evaluate_tree(tree, problem.points), problem), tree.size)
            s, size = cache[text]
            tracker.record(s, text, size, engine.generation)
            told[request.id] = s.error
        engine.tell(told)
    return tracker


def _run(
    engine: str, problem: Problem, profile: Profile, population: int, generations: int, seed: int
) -> Tracker:
    if engine == "deap":
        settings = DeapSettings(
            population,
            generations,
            profile.init_min_depth,
            profile.init_max_depth,
            profile.tournament_size,
            profile.crossover_p,
            profile.mutation_p,
            profile.max_depth,
        )
        return run_deap(problem, settings, seed)
    bloat_r, max_size = VARIANTS[engine]
    config = gaitlab_config(profile, population, generations, bloat_r, max_size)
    return run_gaitlab(problem, config, seed)


def one_run(task: tuple[str, str, str, int, int, int]) -> dict[str, Any]:
    """One seeded run of one engine, as the JSON row of its numbers."""
    engine, problem, profile, population, generations, seed = task
    start = time.process_time()
    tracker = _run(engine, PROBLEMS[problem], PROFILES[profile], population, generations, seed)
    return {
        "problem": problem,
        "profile": profile,
        "engine": engine,
        "seed": seed,
        "success": tracker.success,
        "first_success": tracker.first_success,
        "best_error": tracker.best_error,
        "max_hits": tracker.max_hits,
        "best_size": tracker.best_size,
        "best_program": tracker.best_program,
        "evaluations": tracker.evaluations,
        "cpu_s": time.process_time() - start,
    }


def compare(ours: list[dict[str, Any]], theirs: list[dict[str, Any]]) -> dict[str, float]:
    """p-values of gaitlab (ours) against DEAP (theirs): one-sided 'ours worse' and two-sided."""
    table = [
        [sum(r["success"] for r in ours), sum(not r["success"] for r in ours)],
        [sum(r["success"] for r in theirs), sum(not r["success"] for r in theirs)],
    ]
    a = [r["best_error"] for r in ours]
    b = [r["best_error"] for r in theirs]
    return {
        "fisher_worse": float(fisher_exact(table, alternative="less").pvalue),
        "fisher_two_sided": float(fisher_exact(table).pvalue),
        "mwu_worse": float(mannwhitneyu(a, b, alternative="greater").pvalue),
        "mwu_two_sided": float(mannwhitneyu(a, b, alternative="two-sided").pvalue),
    }


def _quartiles(values: list[float]) -> tuple[float, float, float]:
    if len(values) < 2:
        return values[0], values[0], values[0]
    q1, q2, q3 = statistics.quantiles(values, n=4, method="inclusive")
    return q1, q2, q3


def _machine() -> dict[str, str]:
    def out(*cmd: str) -> str:
        try:
            return subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT).stdout.strip()
        except OSError:
            return ""

    model = [ln for ln in out("lscpu").splitlines() if ln.startswith("Model name")]
    return {
        "commit": out("git", "rev-parse", "--short", "HEAD"),
        "cpu": model[0].split(":", 1)[1].strip() if model else "",
        "nproc": out("nproc"),
        "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC"),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=30, help="runs per problem and engine")
    parser.add_argument("--first-seed", type=int, default=1)
    parser.add_argument(
        "--problems", nargs="+", choices=sorted(PROBLEMS), default=["quartic", "sextic"]
    )
    parser.add_argument(
        "--profiles", nargs="+", choices=sorted(PROFILES), default=["deap", "thesis"]
    )
    parser.add_argument("--engines", nargs="+", choices=ENGINES, default=list(ENGINES))
    parser.add_argument("--population", type=int, default=300)
    parser.add_argument("--generations", type=int, default=40, help="bred after the initial one")
    parser.add_argument("--jobs", type=int, default=1, help="processes (runs are independent)")
    parser.add_argument("--json", type=Path, default=None, help="write every seed's numbers here")
    parser.add_argument(
        "--report",
        nargs="+",
        type=Path,
        default=None,
        help="run nothing: the table of the runs saved in these --json files",
    )
    args = parser.parse_args()
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    if args.report is not None:
        sources = [json.loads(path.read_text()) for path in args.report]
        runs = saved_runs(sources, args)
        report(runs, args, [{k: s[k] for k in ("command", "machine")} for s in sources])
        return
    tasks = [
        (engine, problem, profile, args.population, args.generations, seed)
        for problem in args.problems
        for profile in args.profiles
        for engine in args.engines
        for seed in seeds
    ]
    machine = _machine()  # when and at which commit the runs started
    runs: list[dict[str, Any]] = []
    # Every run is seeded on its own: the same numbers in any process, in any order.
    with multiprocessing.get_context("spawn").Pool(args.jobs) as pool:
        for row in pool.imap(one_run, tasks, chunksize=1):
            runs.append(row)
            if row["seed"] == seeds[-1]:  # a group done: its line, and the JSON so far
                print(f"  done {row['problem']}/{row['profile']}/{row['engine']}", flush=True)
                if args.json is not None:
                    write_json(runs, [], args, machine)
    report(runs, args, machine=machine)


def saved_runs(sources: list[dict[str, Any]], args: Any) -> list[dict[str, Any]]:
    """The runs of earlier --json files that this selection asks for, each seed once."""
    wanted = set(range(args.first_seed, args.first_seed + args.seeds))
    found: dict[tuple[str, str, str, int], dict[str, Any]] = {}
    for source in sources:
        for row in source["runs"]:
            key = (row["problem"], row["profile"], row["engine"], row["seed"])
            chosen = (
                row["problem"] in args.problems
                and row["profile"] in args.profiles
                and row["engine"] in args.engines
            )
            if chosen and row["seed"] in wanted:
                found.setdefault(key, row)
    return list(found.values())


def report(
    runs: list[dict[str, Any]],
    args: Any,
    sources: list[dict[str, Any]] | None = None,
    machine: dict[str, str] | None = None,
) -> None:
    machine = machine or _machine()
    print(
        f"\n{args.seeds} seeds from {args.first_seed}, population {args.population}, "
        f"{args.generations} generations bred; {machine['date']}, commit {machine['commit']}, "
        f"{machine['cpu']}, nproc {machine['nproc']}"
    )
    header = (
        f"{'problem':8} {'profile':7} {'engine':11} {'success':>8} {'median err':>10} "
        f"{'IQR':>21} {'size':>5} {'cpu s':>5} {'Fisher worse':>12} {'2-sided':>8} "
        f"{'MWU worse':>10} {'2-sided':>8}"
    )
    print(header)
    comparisons: list[dict[str, Any]] = []
    for problem in args.problems:
        for profile in args.profiles:
            group = {
                e: [
                    r
                    for r in runs
                    if (r["problem"], r["profile"], r["engine"]) == (problem, profile, e)
                ]
                for e in args.engines
            }
            for engine, rows in group.items():
                if not rows:  # not run (or not saved) yet
                    continue
                errors = [r["best_error"] for r in rows]
                q1, q2, q3 = _quartiles(errors)
                p = ""
                if engine != "deap" and group.get("deap"):
                    c = compare(rows, group["deap"])
                    comparisons.append(
                        {"problem": problem, "profile": profile, "engine": engine, **c}
                    )
                    p = (
                        f"{c['fisher_worse']:12.3g} {c['fisher_two_sided']:8.3g} "
                        f"{c['mwu_worse']:10.3g} {c['mwu_two_sided']:8.3g}"
                    )
                wins = sum(r["success"] for r in rows)
                size = statistics.median(r["best_size"] for r in rows)
                cpu = statistics.median(r["cpu_s"] for r in rows)
                print(
                    f"{problem:8} {profile:7} {engine:11} {wins:>4}/{len(rows):<3} {q2:10.3g} "
                    f"[{q1:9.3g}, {q3:9.3g}] {size:5.0f} {cpu:5.1f} {p}"
                )
    worse = [c for c in comparisons if min(c["fisher_worse"], c["mwu_worse"]) < 0.05]
    print(
        "gaitlab significantly worse (one-sided p < 0.05) in: "
        + (", ".join(f"{c['problem']}/{c['profile']}/{c['engine']}" for c in worse) or "none")
    )
    if args.json is not None:
        write_json(runs, comparisons, args, machine, sources)
        print(f"wrote {args.json}")


def write_json(
    runs: list[dict[str, Any]],
    comparisons: list[dict[str, Any]],
    args: Any,
    machine: dict[str, str],
    sources: list[dict[str, Any]] | None = None,
) -> None:
    payload: dict[str, Any] = {
        "command": " ".join([Path(sys.argv[0]).as_posix(), *sys.argv[1:]]),
        "machine": machine,
        "settings": {
            "seeds": list(range(args.first_seed, args.first_seed + args.seeds)),
            "population": args.population,
            "generations_bred": args.generations,
            "profiles": {n: PROFILES[n].__dict__ for n in args.profiles},
            "gaitlab_variants": {
                n: {"bloat_r": r, "max_size": s} for n, (r, s) in VARIANTS.items()
            },
            "problems": {n: PROBLEMS[n].formula for n in args.problems},
        },
        "comparisons": comparisons,
        "runs": runs,
    }
    if sources is not None:  # --report: the commands and machines that ran them
        payload["runs_from"] = sources
    args.json.write_text(json.dumps(payload, indent=1) + "\n")


if __name__ == "__main__":
    main()
