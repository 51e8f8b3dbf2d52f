"""Coordinator-side cost of a generation against the evaluations it waits for.

Run: .venv/bin/python bench/evolution.py [--episode-seconds S] [--generations N]

For 500/40 and 5000/400 individuals, drives the engine with a null evaluator (fitness from
a CRC of the pair, so no time goes to evaluation) and times, per EA-f generation, what the
coordinator does besides waiting: every ask (breeding, linking, building requests), every
tell (fitness rules, re-linking, statistics), population_snapshot() and
json.dumps(state()). The schedule is compressed (EA-s breeds from generation 2, relinking
every 5) so the measured generations include those rounds; steady_batch is the thesis's 1,
the most rounds per generation. Target: below 1 % of a paper-scale generation's evaluation
time on 8 workers, 500 evaluations x episode cost / 8.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
import zlib
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from evolution.config import EvolutionConfig  # noqa: E402
from evolution.engine import Coevolution  # noqa: E402
from evolution.records import PairRequest  # noqa: E402

WORKERS = 8
PAPER_EVALUATIONS = 500


def null_fitness(request: PairRequest) -> float:
    body = "|".join(request.programs) + repr(request.reversed) + repr(request.phases)
    return (zlib.crc32(body.encode()) % 1_000_000) / 1000.0


def episode_seconds() -> tuple[float, str]:
    """The reference crab gait's episode in sim.runner, else 0.5 s (and why)."""
    try:
        from sim.config import ArenaConfig, RobotConfig, SimConfig
        from sim.reference import reference_targets
        from sim.runner import run_episode
        from sim.tasks import task_by_name
    except Exception as exc:  # noqa: BLE001 - any import failure means "not available"
        return 0.5, f"assumed 0.5 s: sim.runner not importable ({type(exc).__name__}: {exc})"
    sim = SimConfig()
    targets = reference_targets("crab", sim)
    task = task_by_name("crab-walk")
    times = []
    for _ in range(3):
        start = time.perf_counter()
        run_episode(
            targets, robot=RobotConfig(kind="crab"), task=task, sim=sim, arena=ArenaConfig()
        )
        times.append(time.perf_counter() - start)
    return statistics.median(times), "measured: sim.runner, reference crab gait, median of 3"


def bench(programs: int, sync: int, generations: int, seed: int) -> dict[str, float]:
    config = EvolutionConfig.model_validate(
        {
            "generations": generations,
            "programs": {"population": programs},
            "sync": {"population": sync, "start_generation": 2, "breed_every": 2},
            "coevolution": {"relink_every": 5},
        }
    )
    start = time.perf_counter()
    engine = Coevolution(config, seed)
    setup = time.perf_counter() - start
    per_generation: list[float] = []
    evaluations: list[int] = []
    persist: list[float] = []
    state_bytes: list[int] = []
    engine_time = 0.0
    while not engine.finished:
        t0 = time.perf_counter()
        requests = engine.ask()
        t1 = time.perf_counter()
        told = {r.id: null_fitness(r) for r in requests}
        t2 = time.perf_counter()
        report = engine.tell(told)
        t3 = time.perf_counter()
        engine_time += (t1 - t0) + (t3 - t2)
        if report is not None:
            t4 = time.perf_counter()
            engine.population_snapshot()
            text = json.dumps(engine.state())
            t5 = time.perf_counter()
            state_bytes.append(len(text.encode()))
            persist.append(t5 - t4)
            per_generation.append(engine_time + (t5 - t4))
            evaluations.append(report.evaluations)
            engine_time = 0.0
    return {
        "setup": setup,
        "mean": statistics.mean(per_generation),
        "max": max(per_generation),
        "persist": statistics.mean(persist),
        "evaluations": statistics.mean(evaluations),
        "state_first": float(state_bytes[0]),  # after generation 0: the ramped trees
        "state_last": float(state_bytes[-1]),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episode-seconds", type=float, default=None)
    parser.add_argument(
        "--generations", type=int, default=12, help="at 500/40; 5000/400 runs a third"
    )
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    if args.episode_seconds is None:
        episode, source = episode_seconds()
    else:
        episode, source = args.episode_seconds, "given by --episode-seconds"
    budget = PAPER_EVALUATIONS * episode / WORKERS
    print(f"episode cost {episode:.3f} s ({source})")
    print(
        f"paper-scale generation: {PAPER_EVALUATIONS} evaluations x {episode:.3f} s / "
        f"{WORKERS} workers = {budget:.2f} s; target < 1 % = {budget / 100 * 1000:.1f} ms"
    )
    for programs, sync, generations in (
        (500, 40, args.generations),
        (5000, 400, max(3, args.generations // 3)),
    ):
        r = bench(programs, sync, generations, args.seed)
        own = r["evaluations"] * episode / WORKERS  # this scale's own evaluation time
        print(
            f"{programs}/{sync}: coordinator {r['mean'] * 1000:.1f} ms per generation "
            f"(max {r['max'] * 1000:.1f} ms; snapshot + json.dumps(state) "
            f"{r['persist'] * 1000:.1f} ms; init {r['setup'] * 1000:.0f} ms), "
            f"{r['evaluations']:.0f} evaluations per generation, "
            f"state {r['state_first'] / 1e3:.0f} kB after generation 0, "
            f"{r['state_last'] / 1e3:.0f} kB at the end"
        )
        print(
            f"    ratio to the paper-scale evaluation time: {r['mean'] / budget * 100:.3f} % "
            f"(max {r['max'] / budget * 100:.3f} %); to its own {r['evaluations']:.0f} "
            f"evaluations / {WORKERS}: {r['mean'] / own * 100:.3f} %"
        )


if __name__ == "__main__":
    main()
