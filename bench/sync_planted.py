"""EA-s alone on a landscape with a known optimum: does each model find it, and gain with budget?

Run: .venv/bin/python bench/sync_planted.py [--seeds 30] [--budgets 240,2400] [--scale small]

Each seed plants an admissible sync genome (drawn by the representation's own codec: rational
phases p/q with q <= max_denominator, binary phases k/2**phase_bits) and scores a pair by
its distance to the planted one: the legs whose direction flag differs, plus the circular
phase distance min(|a-b|, 1-|a-b|) summed over the four legs (0 at the optimum, at most 6).
EA-f is fixed as in the sync experiment: the sync preset with a small fixed program and the
scale's sync settings (gaitlab.app.reproduction.plan SCALES, as the reproduction's sync parts
build their runs), and the real engine is driven ask/tell as the coordinator drives it, the
fitness of each PairRequest from its `reversed` and `phases`. Per cell (model, representation,
budget) it prints the share of seeds whose champion reached the optimum and the median and
IQR of the final gap (the last generation's best EA-s fitness, the reproduction's `best_s`),
the champion's median (the best pair evaluated) and the median share of evaluations that
were of a genome not evaluated before in the run (what a cache cannot serve), and the share
of seeds whose champion is trapped: not the optimum, and no single mutation step (one bit
flip; one flag or one phase changed) improves it; then per model
and representation a one-sided Mann-Whitney test that the gap falls with budget.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from core.config import ExperimentConfig  # noqa: E402
from core.presets import build_preset  # noqa: E402
from evolution.engine import Coevolution  # noqa: E402
from evolution.sync import (  # noqa: E402
    BinaryCodec,
    BinarySync,
    RationalCodec,
    RationalSync,
    SyncGenome,
    admissible_phases,
)
from gaitlab.app.reproduction.plan import SCALES, SyncSetting  # noqa: E402
from gaitlab.app.reproduction.stats import rank_test  # noqa: E402

# Any valid program will do: the planted fitness reads only the sync genome.
PROGRAM = "; function-set gaitlab-1\n(sin x)\n(cos x)\n(* 0.5 (sin x))"
MODELS = ("steady", "generational")
REPRESENTATIONS = ("rational", "binary")
Genome = tuple[tuple[bool, ...], tuple[float, ...]]  # (reversed, phases) as decoded
PLANT_STREAM = 7919  # the planted genome's seed stream, apart from the engine's


@dataclass(frozen=True)
class Outcome:
    """One run's end: the last generation's best EA-s fitness and the champion's."""

    final: float
    champion: float
    evaluations: int
    generations: int
    distinct: int  # different sync genomes among the evaluations (the rest a cache would serve)
    trapped: bool  # the champion is not the optimum and no one-mutation step improves it


def planted_fitness(genome: Genome, planted: Genome) -> float:
    """Flag mismatches plus the summed circular phase distance to the planted genome."""
    flags = sum(1 for a, b in zip(genome[0], planted[0], strict=True) if bool(a) != bool(b))
    gaps = (abs(a - b) % 1.0 for a, b in zip(genome[1], planted[1], strict=True))
    return float(flags + sum(min(d, 1.0 - d) for d in gaps))


def one_step(codec: RationalCodec | BinaryCodec, genome: SyncGenome) -> list[Genome]:
    """Every genome one mutation away: one bit flipped (binary); one flag flipped or one
    phase set to another admissible fraction (rational, mutate_rational's reach)."""
    if isinstance(genome, BinarySync):
        bits = genome.bits
        flipped = (
            bits[:i] + ("1" if bits[i] == "0" else "0") + bits[i + 1 :] for i in range(len(bits))
        )
        return [codec.decode(BinarySync(b)) for b in flipped]
    assert isinstance(genome, RationalSync) and isinstance(codec, RationalCodec)
    out: list[Genome] = []
    for leg, flag in enumerate(genome.reversed):
        flags = list(genome.reversed)
        flags[leg] = not flag
        out.append((tuple(flags), tuple(float(p) for p in genome.phases)))
    for leg, phase in enumerate(genome.phases):
        for value in admissible_phases(codec.max_denominator):
            if value != phase:
                phases = [float(p) for p in genome.phases]
                phases[leg] = float(value)
                out.append((genome.reversed, tuple(phases)))
    return out


def setting_for(scale: str, budget: int) -> SyncSetting:
    """The scale's sync setting of that budget, else its largest with the budget replaced."""
    syncs = SCALES[scale].syncs
    match = next((s for s in syncs if s.budget == budget), None)
    return match or SyncSetting(budget, syncs[-1].overrides)


def sync_config(
    scale: str, budget: int, model: str, representation: str, seed: int
) -> ExperimentConfig:
    """The reproduction's sync run config (plan._sync_config) with the representation set."""
    sync = setting_for(scale, budget)
    overrides = {
        **SCALES[scale].common,
        **sync.overrides,
        "fixed_program": PROGRAM,
        "sync.model": model,
        "sync.representation": representation,
        "max_evaluations": sync.budget,
        "seed": seed,
        "name": f"planted-sync{budget}-{model}-{representation}-s{seed}",
    }
    return build_preset("sync", overrides)


def plant(config: ExperimentConfig, seed: int) -> Genome:
    """An admissible genome of the config's representation, drawn from the seed's own stream."""
    codec = config.evolution.sync.codec()
    return codec.decode(codec.random(np.random.default_rng([PLANT_STREAM, seed])))


def run_planted(config: ExperimentConfig, seed: int) -> Outcome:
    """Drive the engine to its end as the coordinator does, on the planted landscape."""
    planted = plant(config, seed)
    engine = Coevolution(config.evolution, config.seed)
    final = float("inf")
    generations = 0
    seen: set[Genome] = set()
    while not engine.finished:
        requests = engine.ask()
        seen.update((r.reversed, r.phases) for r in requests)
        report = engine.tell(
            {r.id: planted_fitness((r.reversed, r.phases), planted) for r in requests}
        )
        if report is not None:
            final = float(report.stats["s_best"])
            generations += 1
    champion = engine.champion()
    assert champion is not None
    codec = config.evolution.sync.codec()
    steps = one_step(codec, codec.from_json(champion.genome))
    trapped = (
        champion.fitness > 0 and min(planted_fitness(g, planted) for g in steps) >= champion.fitness
    )
    return Outcome(
        final, champion.fitness, engine.evaluations_used, generations, len(seen), trapped
    )


def _quartiles(values: Sequence[float]) -> tuple[float, float, float]:
    q1, med, q3 = np.percentile(values, [25, 50, 75])
    return float(med), float(q1), float(q3)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=30, help="seeds 1..N per cell")
    parser.add_argument("--budgets", default="240,2400", help="max_evaluations, comma-separated")
    parser.add_argument("--scale", default="small", choices=sorted(SCALES))
    parser.add_argument("--models", default=",".join(MODELS))
    parser.add_argument("--representations", default=",".join(REPRESENTATIONS))
    args = parser.parse_args(argv)
    budgets = [int(b) for b in args.budgets.split(",")]
    seeds = range(1, args.seeds + 1)
    print(
        f"planted sync, scale {args.scale}, seeds 1-{args.seeds}; fitness = flag mismatches + "
        "summed circular phase distance (0 = planted optimum)"
    )
    print(
        f"{'model':<13}{'repr':<10}{'budget':>7}{'pop':>5}{'evals':>7}{'gens':>6}"
        f"{'optimum':>9}{'gap median':>12}{'IQR':>17}{'champion':>10}{'distinct':>10}{'trapped':>9}"
    )
    finals: dict[tuple[str, str, int], list[float]] = {}
    for model in args.models.split(","):
        for representation in args.representations.split(","):
            for budget in budgets:
                outcomes = []
                for seed in seeds:
                    config = sync_config(args.scale, budget, model, representation, seed)
                    outcomes.append(run_planted(config, seed))
                gaps = [o.final for o in outcomes]
                finals[model, representation, budget] = gaps
                med, q1, q3 = _quartiles(gaps)
                reached = sum(o.champion == 0.0 for o in outcomes) / len(outcomes)
                champ = _quartiles([o.champion for o in outcomes])[0]
                trapped = sum(o.trapped for o in outcomes) / len(outcomes)
                distinct = float(np.median([o.distinct / o.evaluations for o in outcomes]))
                print(
                    f"{model:<13}{representation:<10}{budget:>7}"
                    f"{config.evolution.sync.population:>5}"
                    f"{int(np.median([o.evaluations for o in outcomes])):>7}"
                    f"{int(np.median([o.generations for o in outcomes])):>6}"
                    f"{reached:>9.0%}{med:>12.3f}{f'{q1:.3f}-{q3:.3f}':>17}{champ:>10.3f}"
                    f"{distinct:>10.0%}{trapped:>9.0%}"
                )
    print("\ngap falls with budget (Mann-Whitney, larger budget's gaps less, one-sided):")
    small, large = min(budgets), max(budgets)
    for model in args.models.split(","):
        for representation in args.representations.split(","):
            test = rank_test(
                finals[model, representation, large],
                finals[model, representation, small],
                alternative="less",
            )
            assert test is not None
            print(
                f"  {model:<13}{representation:<10}{small}->{large}: U = {test.u:g}, "
                f"p = {test.p:.3g}, Cliff's delta {test.delta:+.2f}"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
