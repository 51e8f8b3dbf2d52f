"""Work horses from a cold and from a warmed worker: their episodes' time, faults, system time.

Run: .venv/bin/python bench/horses.py [--rounds 2] [--horses 8] [--duration 10]

RQ forks a work horse from its worker for every job. This bench does the same with plain
os.fork, in fresh Python processes that each play one worker: "cold" has imported
worker.jobs (pybullet) and nothing more, as `gaitlab worker --no-warm-up` leaves it;
"warm" has run worker.warmup.warm_up() first (a 0.05-s episode), as `gaitlab worker`
does; "warm-10s" has warmed up with a whole 10-s episode instead. Each forks
`--horses` horses in turn, each horse evaluating a batch of four crab-walk pairs of
`--duration`-s episodes through worker.jobs.evaluate_batch (the same pairs in every
process), and measures, per episode in the horse, the wall time, the minor page faults and
the system time (getrusage). The three kinds of process take turns, `--rounds` of each, so
the machine's drift lands on all; per process and as the mean over the rounds. It asserts
nothing.
"""
# Run as `bench/horses.py --worker KIND ...`: one worker's horses, as JSON on stdout.

from __future__ import annotations

import argparse
import datetime
import json
import os
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

BATCH = 4
KINDS = ("cold", "warm", "warm-10s")
WHOLE = 10.0  # s: the presets' episode


def _batches(horses: int, duration: float) -> tuple[dict[str, Any], list[list[dict[str, Any]]]]:
    from bench.fleet import workload
    from core.records import EvaluationSetup
    from evolution.engine import Coevolution

    config = workload(horses * BATCH, duration)
    setup = EvaluationSetup.from_config(config)
    requests = Coevolution(config.evolution, config.seed).ask()[: horses * BATCH]
    items = [{"id": r.id, **r.pair.to_payload()} for r in requests]
    return setup.to_payload(), [items[i : i + BATCH] for i in range(0, len(items), BATCH)]


def _horse(setup: dict[str, Any], batch: list[dict[str, Any]]) -> list[list[float]]:
    """In a forked child: each item alone, its wall s, minor faults and system s."""
    from worker.jobs import evaluate_batch

    out = []
    for item in batch:
        before, start = resource.getrusage(resource.RUSAGE_SELF), time.perf_counter()
        evaluate_batch({"setup": setup, "items": [item], "trajectories": "best"})
        wall, after = time.perf_counter() - start, resource.getrusage(resource.RUSAGE_SELF)
        out.append([wall, after.ru_minflt - before.ru_minflt, after.ru_stime - before.ru_stime])
    return out


def _fork(setup: dict[str, Any], batch: list[dict[str, Any]]) -> list[list[float]]:
    from bench.fleet import forked_json

    return [[float(x) for x in row] for row in forked_json(lambda: _horse(setup, batch))]


def worker(kind: str, horses: int, duration: float) -> None:
    import worker.jobs  # noqa: F401 - pybullet imported, as `gaitlab worker` does first

    setup, batches = _batches(horses, duration)
    if kind != "cold":
        from worker.warmup import WARM_UP_SECONDS, warm_up

        warm_up(WHOLE if kind == "warm-10s" else WARM_UP_SECONDS)
    episodes = [row for batch in batches for row in _fork(setup, batch)]
    print(json.dumps(episodes))


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__.splitlines()[0],
        epilog=__doc__.split("\n\n", 1)[1],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--rounds", type=int, default=2, help="processes of each kind (2)")
    parser.add_argument("--horses", type=int, default=8, help="horses per process (8)")
    parser.add_argument("--duration", type=float, default=10.0, help="episode seconds (10)")
    parser.add_argument("--worker", choices=KINDS, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        worker(args.worker, args.horses, args.duration)
        return
    load = os.getloadavg()
    print(
        f"{datetime.date.today()} on {os.cpu_count()} cores, load average {load[0]:.2f}; "
        f"{args.rounds} rounds of {args.horses} horses x {BATCH} crab episodes of "
        f"{args.duration:g} s per kind"
    )
    means: dict[str, list[list[float]]] = {kind: [] for kind in KINDS}
    for round_ in range(args.rounds):
        kinds = list(means)
        for kind in kinds[round_ % 3 :] + kinds[: round_ % 3]:
            done = subprocess.run(
                [sys.executable, __file__, "--worker", kind, "--horses", str(args.horses),
                 "--duration", str(args.duration)],
                check=True, capture_output=True, text=True,
            )  # fmt: skip
            episodes = json.loads(done.stdout.strip().splitlines()[-1])
            mean = [statistics.fmean(e[i] for e in episodes) for i in range(3)]
            means[kind].append(mean)
            print(
                f"  round {round_ + 1} {kind}: {mean[0]:.4f} s per episode, "
                f"{mean[1]:.0f} minor faults, {mean[2]:.4f} s system"
            )
    for kind, rows in means.items():
        wall, faults, system = (statistics.fmean(r[i] for r in rows) for i in range(3))
        print(
            f"{kind}: {wall:.4f} s per episode, {faults:.0f} minor faults, {system:.4f} s "
            f"system (mean of {len(rows)} processes)"
        )
    cold = statistics.fmean(r[0] for r in means["cold"])
    for kind in KINDS[1:]:
        ratio = statistics.fmean(r[0] for r in means[kind]) / cold
        print(f"{kind} / cold episode time: {ratio:.3f}")


if __name__ == "__main__":
    main()
