"""Fleet throughput: coordinator + RQ + 1 and 2 workers against the bare physics loop.

Run: .venv/bin/python bench/fleet.py [--pairs 24] [--duration 10] [--no-demo]

One workload for every measurement: the first EA-f generation of a crab-walk run
(`--pairs` random programs, each with its linked sync). The bare loop evaluates those
pairs' target arrays serially in this process with only the PyBullet calls
(bench/sim.py's bare_episode). The fleet runs drive the same generation through the real
coordinator (SQLite, evaluation rows, cache), Redis, RQ and `gaitlab worker` processes,
each in a fresh database so nothing comes from the cache, with the default settings
(batch size 4, polling every 0.2 s). Ratios printed: per-worker
throughput against the bare loop (target ≥ 0.9), 2 workers against 1 (target ≥ 1.8 on 2
cores). Then the demo preset runs through 2 workers and its cache hit rate is printed.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
import uuid
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.sim import bare_episode  # noqa: E402
from core.config import ExperimentConfig  # noqa: E402
from core.presets import build_preset  # noqa: E402
from core.records import EvaluationSetup  # noqa: E402
from core.settings import load_settings  # noqa: E402
from dispatch.backends import RQDispatcher  # noqa: E402
from evolution.engine import Coevolution  # noqa: E402
from tests.scheduler.fleet import WorkerFleet, wait_for  # noqa: E402
from tests.scheduler.runs import create_run, drive, outcome  # noqa: E402

REDIS_URL = os.environ.get("REDIS_URL", "redis://127.0.0.1:6379/0")


def workload(pairs: int, duration: float) -> ExperimentConfig:
    return build_preset(
        "crab-walk",
        {
            "programs.population": pairs,
            "generations": 1,
            "sync.start_generation": 10,
            "coevolution.relink_every": 0,
            "sim.duration": duration,
            "seed": 2026,
        },
    )


def bare_rate(config: ExperimentConfig) -> float:
    requests = Coevolution(config.evolution, config.seed).ask()
    rows = [EvaluationSetup.from_config(config).targets(r.pair).tolist() for r in requests]
    start = time.perf_counter()
    for row in rows:
        bare_episode(row, config.robot, config.sim, config.arena)
    return len(rows) / (time.perf_counter() - start)


def fleet_rate(config: ExperimentConfig, workers: int, tmp: Path) -> tuple[float, dict[str, Any]]:
    queue = f"gaitlab-bench-{uuid.uuid4().hex[:8]}"
    env = {**os.environ, "REDIS_URL": REDIS_URL, "GAITLAB_QUEUE": queue, "PYTHONPATH": str(ROOT)}
    fleet = WorkerFleet(env, tmp)
    fleet.start(workers)
    try:
        from redis import Redis
        from rq import Queue, Worker

        connection = Redis.from_url(REDIS_URL)
        wait_for(
            lambda: len(Worker.all(queue=Queue(queue, connection=connection))) >= workers,
            60,
            "workers to register",
        )
        url = f"sqlite:///{tmp / f'fleet-{workers}.db'}"
        run_id = create_run(url, config)
        dispatcher = RQDispatcher(REDIS_URL, queue=queue)
        start = time.perf_counter()
        status = drive(url, run_id, dispatcher, load_settings(GAITLAB_HOME=tmp))
        seconds = time.perf_counter() - start
        result = outcome(url, run_id)
        assert status == "finished", result
        return result["evaluations"] / seconds, result
    finally:
        fleet.stop()


def demo_hit_rate(tmp: Path) -> str:
    config = build_preset("demo")
    queue = f"gaitlab-bench-{uuid.uuid4().hex[:8]}"
    env = {**os.environ, "REDIS_URL": REDIS_URL, "GAITLAB_QUEUE": queue, "PYTHONPATH": str(ROOT)}
    fleet = WorkerFleet(env, tmp)
    fleet.start(2)
    try:
        url = f"sqlite:///{tmp / 'demo.db'}"
        run_id = create_run(url, config)
        start = time.perf_counter()
        drive(url, run_id, RQDispatcher(REDIS_URL, queue=queue), load_settings(GAITLAB_HOME=tmp))
        seconds = time.perf_counter() - start
    finally:
        fleet.stop()
    from db import queries
    from gaitlab.wiring.database import open_database

    with open_database(url).begin() as session:
        run = queries.get_run(session=session, run_id=run_id)
        assert run is not None
        rate = run.cache_hits / max(run.evaluations_done, 1)
        return (
            f"demo: {run.evaluations_done} evaluations, {run.cache_hits} cache hits "
            f"({rate:.1%}), {seconds:.0f} s with 2 workers"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", type=int, default=24)
    parser.add_argument("--duration", type=float, default=10.0, help="episode seconds")
    parser.add_argument("--no-demo", action="store_true", help="skip the demo cache hit rate")
    args = parser.parse_args()
    config = workload(args.pairs, args.duration)
    with tempfile.TemporaryDirectory(prefix="gaitlab-bench-") as folder:
        tmp = Path(folder)
        bare = bare_rate(config)
        one, _ = fleet_rate(config, 1, tmp)
        two, _ = fleet_rate(config, 2, tmp)
        print(f"workload: {args.pairs} crab-walk pairs of {args.duration:g} s episodes")
        print(f"bare pybullet loop (1 core)   : {bare:6.3f} evaluations/s")
        print(
            f"coordinator + RQ + 1 worker   : {one:6.3f} evaluations/s   "
            f"ratio to bare {one / bare:.3f} (target >= 0.9)"
        )
        print(
            f"coordinator + RQ + 2 workers  : {two:6.3f} evaluations/s   "
            f"per worker {two / 2 / bare:.3f} of bare; 2 vs 1 workers {two / one:.3f} "
            f"(target >= 1.8 on {os.cpu_count()} cores)"
        )
        if not args.no_demo:
            print(demo_hit_rate(tmp))


if __name__ == "__main__":
    main()
