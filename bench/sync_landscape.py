"""The physics landscape EA-s searches in the sync experiment, probed around known genomes.

Run: nice -n 10 .venv/bin/python bench/sync_landscape.py [--results docs/results/results.json]
     [--random 60] [--shifts 12] [--neighbours GENOME ...]

With the sync parts' fixed program (the crab-walk champion kept in results.json) and the
small scale's sync run config, it runs 10-s PyBullet episodes through the worker's own
evaluation (worker.jobs.evaluate_pair) and prints the crab-walk fitness of: the original
pair; the original with all four phases shifted by k/shifts (the same gait started at
another time); the original with legs mirrored or swapped; random admissible rational
genomes (the EA-s initial population's distribution); and every one-gene mutation
(evolution.sync.mutate_rational's neighbourhood: one flag flipped, or one phase set to
another admissible fraction) of each --neighbours genome, to tell whether steady state's
final champions are local optima of its mutation. Costs about half a second an episode.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from core.presets import build_preset  # noqa: E402
from core.records import EvaluationSetup  # noqa: E402
from evolution.engine import Coevolution  # noqa: E402
from evolution.records import Pair  # noqa: E402
from evolution.sync import admissible_phases, format_sync_spec, parse_sync_spec  # noqa: E402
from gaitlab.app.reproduction.plan import SCALES  # noqa: E402
from gaitlab.app.reproduction.stats import rank_test  # noqa: E402
from worker.jobs import evaluate_pair  # noqa: E402

Genome = tuple[tuple[bool, ...], tuple[float, ...]]
# Leg order FL, FR, BL, BR (body.legs): each variant permutes which leg gets which gene.
MIRRORS = {
    "left-right swapped": (1, 0, 3, 2),
    "front-back swapped": (2, 3, 0, 1),
    "diagonals swapped": (3, 2, 1, 0),
}


class Probe:
    """Evaluates sync genomes with the fixed program; counts episodes and their time."""

    def __init__(self, program: str, scale: str) -> None:
        sync = SCALES[scale].syncs[0]
        config = build_preset(
            "sync",
            {**SCALES[scale].common, **sync.overrides, "fixed_program": program, "seed": 1},
        )
        # The program as the engine sends it to the workers (its LISP text, its function set).
        first = Coevolution(config.evolution, config.seed).ask()[0]
        self.programs, self.function_set = first.programs, first.function_set
        self.setup = EvaluationSetup.from_config(config)
        self.episodes = 0
        self.seconds = 0.0

    def fitness(self, genome: Genome) -> float:
        start = time.process_time()
        pair = Pair(self.programs, self.function_set, genome[0], genome[1])
        result = evaluate_pair("probe", pair, self.setup)
        self.episodes += 1
        self.seconds += time.process_time() - start
        return float(result.fitness)


def shifted(genome: Genome, shift: float) -> Genome:
    return genome[0], tuple((p + shift) % 1.0 for p in genome[1])


def permuted(genome: Genome, order: Sequence[int]) -> Genome:
    return tuple(genome[0][i] for i in order), tuple(genome[1][i] for i in order)


def neighbours(genome: Genome, max_denominator: int) -> list[Genome]:
    """Every genome one mutate_rational step away (4 flag flips, 4 x 41 phase redraws)."""
    out: list[Genome] = []
    for leg in range(len(genome[0])):
        flags = list(genome[0])
        flags[leg] = not flags[leg]
        out.append((tuple(flags), genome[1]))
    for leg in range(len(genome[1])):
        for value in admissible_phases(max_denominator):
            if float(value) != genome[1][leg]:
                phases = list(genome[1])
                phases[leg] = float(value)
                out.append((genome[0], tuple(phases)))
    return out


def _summary(values: Sequence[float]) -> str:
    q1, med, q3 = np.percentile(values, [25, 50, 75])
    return (
        f"n {len(values)}, min {min(values):.3f}, q1 {q1:.3f}, median {med:.3f}, "
        f"q3 {q3:.3f}, max {max(values):.3f}"
    )


def run_summary(sync: dict[str, Any]) -> None:
    """The sync parts' runs as results.json keeps them: final fitness, budget spent on
    pairs already evaluated (cache hits), and the generation its best was first reached."""
    print("sync runs in results.json (final = the last generation's best EA-s fitness):")
    finals: dict[tuple[str, str], list[float]] = {}
    for budget, part in sync.items():
        for model, runs in part["runs"].items():
            values = [float(r["final_best_s"]) for r in runs]
            finals[model, budget] = values
            hits = [r["cache_hits"] / r["evaluations"] for r in runs]
            last = [_last_improvement([c["best_s"] for c in r["curve"]]) for r in runs]
            best = [float(r["best_fitness"]) for r in runs]
            print(
                f"  {budget:>5} {model:<13} final median {statistics.median(values):.3f} "
                f"({', '.join(f'{v:.3f}' for v in values)}); champion median "
                f"{statistics.median(best):.3f}; cache hits {min(hits):.0%}-{max(hits):.0%}; "
                f"best first reached at generation {last} of {len(runs[0]['curve'])}"
            )
    small, large = sorted(sync, key=int)[0], sorted(sync, key=int)[-1]
    for model in sorted({m for m, _ in finals}):
        test = rank_test(finals[model, large], finals[model, small], alternative="less")
        if test is not None:
            print(
                f"  {model}: final fitness lower at {large} than at {small}? Mann-Whitney "
                f"U = {test.u:g}, one-sided p = {test.p:.3f}, Cliff's delta {test.delta:+.2f}"
            )


def _last_improvement(curve: Sequence[float]) -> int:
    best = min(curve)
    return next(i for i, v in enumerate(curve) if v == best)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", default="docs/results/results.json")
    parser.add_argument("--budget", default="240", help="the sync part whose program to fix")
    parser.add_argument("--scale", default="small", choices=sorted(SCALES))
    parser.add_argument("--random", type=int, default=60, help="random rational genomes")
    parser.add_argument("--shifts", type=int, default=12, help="common shifts k/N, k=1..N-1")
    parser.add_argument("--seed", type=int, default=1, help="for the random genomes")
    parser.add_argument(
        "--neighbours", nargs="*", default=[], help="sync specs (+:1/2,...) to probe one-gene"
    )
    parser.add_argument("--summary-only", action="store_true", help="no episodes")
    args = parser.parse_args(argv)
    sync = json.loads(Path(args.results).read_text())["sync"]
    run_summary(sync)
    if args.summary_only:
        return 0
    part = sync[args.budget]
    probe = Probe(part["program"], args.scale)
    original: Genome = (
        tuple(part["original_sync"]["reversed"]),
        tuple(part["original_sync"]["phases"]),
    )
    base = probe.fitness(original)
    print(
        f"original {format_sync_spec(*original)}: {base:.4f} (results.json: {part['original']:.4f})"
    )

    print(f"\ncommon phase shift of all four legs (k/{args.shifts}):")
    shifts = []
    for k in range(1, args.shifts):
        value = probe.fitness(shifted(original, k / args.shifts))
        shifts.append(value)
        print(f"  +{k}/{args.shifts}: {value:.4f}")
    print(f"  {_summary(shifts)}")

    print("\nlegs mirrored or swapped (genes moved between legs), and every flag inverted:")
    for name, order in MIRRORS.items():
        print(f"  {name}: {probe.fitness(permuted(original, order)):.4f}")
    inverted = (tuple(not f for f in original[0]), original[1])
    print(f"  flags inverted: {probe.fitness(inverted):.4f}")

    codec = build_preset("sync").evolution.sync.codec()
    rng = np.random.default_rng(args.seed)
    randoms = [probe.fitness(codec.decode(codec.random(rng))) for _ in range(args.random)]
    print(f"\nrandom rational genomes (codec.random, seed {args.seed}): {_summary(randoms)}")

    max_denominator = build_preset("sync").evolution.sync.max_denominator
    for spec in args.neighbours:
        genome = parse_sync_spec(spec)
        centre = probe.fitness(genome)
        values = [probe.fitness(n) for n in neighbours(genome, max_denominator)]
        better = sum(v < centre for v in values)
        print(
            f"\none-gene neighbours of {spec} (fitness {centre:.4f}): {_summary(values)}; "
            f"better than it: {better} of {len(values)}"
        )
    print(
        f"\n{probe.episodes} episodes, {probe.seconds:.0f} s CPU "
        f"({statistics.fmean([probe.seconds / probe.episodes]):.2f} s each)"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
