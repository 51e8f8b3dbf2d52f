"""Fleet throughput: coordinator + RQ + 1 and 2 workers against the bare physics loop.

Run: .venv/bin/python bench/fleet.py [--pairs 24] [--duration 10] [--no-demo]
                                     [--poll 0.2] [--batch-size 4]

One workload for every measurement: the first EA-f generation of a crab-walk run
(`--pairs` random programs, each with its linked sync). The bare loop evaluates those
pairs' target arrays serially in this process with only the PyBullet calls
(bench/sim.py's bare_episode). The fleet runs drive the same generation through the real
coordinator (SQLite, evaluation rows, cache), Redis, RQ and `gaitlab worker` processes,
each in a fresh database so nothing comes from the cache, with the default settings
(batch size 4, polling every 0.2 s). Ratios printed: per-worker
throughput against the bare loop (target ≥ 0.9), 2 workers against 1 (target ≥ 1.8 on 2
cores). Then the demo preset runs through 2 workers and its cache hit rate is printed.

Where a fleet run's time goes, from RQ's own timestamps of each job (enqueued, started,
ended) and the job's own measure of its evaluations: per worker, the share of the drive's
wall time in the evaluations themselves (targets + episode, the job function's per-item
seconds), in the job function around them (setup validation, pair parsing), in the work
horse around the function (RQ: the payload's decoding, the result's encoding and saving),
between jobs (the worker's dequeue, fork and bookkeeping), and idle (waiting for work: the
coordinator's poll and ask-to-ask turns, the generation's tail).
"""

from __future__ import annotations

import argparse
import datetime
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


def workload(pairs: int, duration: float, batch_size: int = 4) -> ExperimentConfig:
    return build_preset(
        "crab-walk",
        {
            "programs.population": pairs,
            "generations": 1,
            "sync.start_generation": 10,
            "coevolution.relink_every": 0,
            "sim.duration": duration,
            "dispatch.batch_size": batch_size,
            "seed": 2026,
        },
    )


def shares(parts: dict[str, float], bare: float) -> str:
    text = ", ".join(
        f"{k} {v * 100:.1f} %" for k, v in parts.items() if k not in ("jobs", "per evaluation")
    )
    return (
        f"{text}; {parts['per evaluation']:.3f} s per evaluation in the job "
        f"(bare loop {1 / bare:.3f} s)"
    )


def bare_rate(config: ExperimentConfig) -> float:
    requests = Coevolution(config.evolution, config.seed).ask()
    rows = [EvaluationSetup.from_config(config).targets(r.pair).tolist() for r in requests]
    start = time.perf_counter()
    for row in rows:
        bare_episode(row, config.robot, config.sim, config.arena)
    return len(rows) / (time.perf_counter() - start)


def job_times(redis_url: str, queue: str) -> list[dict[str, Any]]:
    """Each finished job of `queue`: its worker, RQ's timestamps and its own seconds."""
    from redis import Redis
    from rq import Queue
    from rq.registry import FinishedJobRegistry

    from dispatch.connection import JOB_SERIALIZER, fetch_jobs

    connection = Redis.from_url(redis_url)
    try:
        q = Queue(queue, connection=connection, serializer=JOB_SERIALIZER)
        ids = FinishedJobRegistry(queue=q).get_job_ids()
        jobs = []
        for job in fetch_jobs(connection, ids):
            if job is None or job.started_at is None or job.ended_at is None:
                continue
            result = job.return_value() or {}
            items = [r.get("seconds") or 0.0 for r in result.get("results", [])]
            jobs.append(
                {
                    "worker": job.worker_name,
                    "enqueued": job.enqueued_at,
                    "started": job.started_at,
                    "ended": job.ended_at,
                    "function": float(result.get("seconds") or sum(items)),
                    "items": float(sum(items)),
                    "evaluations": len(items),
                }
            )
        return jobs
    finally:
        connection.close()


def breakdown(jobs: list[dict[str, Any]], wall: float, workers: int) -> dict[str, float]:
    """Shares of the workers' wall time (workers x the drive's seconds): see the docstring."""
    total = wall * workers
    items = sum(j["items"] for j in jobs)
    function = sum(j["function"] for j in jobs)
    horse = sum((j["ended"] - j["started"]).total_seconds() for j in jobs)
    gaps = 0.0
    by_worker: dict[str, list[dict[str, Any]]] = {}
    for job in jobs:
        by_worker.setdefault(str(job["worker"]), []).append(job)
    for own in by_worker.values():
        own.sort(key=lambda j: j["started"])
        for before, after in zip(own, own[1:], strict=False):
            gap = (after["started"] - before["ended"]).total_seconds()
            gaps += gap if gap < 1.0 else 0.0  # longer: idle, waiting for the next ask
    return {
        "evaluations": items / total,
        "job function": (function - items) / total,
        "work horse": (horse - function) / total,
        "between jobs": gaps / total,
        "idle": 1.0 - (horse + gaps) / total,
        "jobs": float(len(jobs)),
        "per evaluation": items / max(1, sum(j["evaluations"] for j in jobs)),
    }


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
        result["breakdown"] = breakdown(job_times(REDIS_URL, queue), seconds, workers)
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
    parser.add_argument("--poll", type=float, default=None, help="GAITLAB_POLL_SECONDS")
    parser.add_argument("--batch-size", type=int, default=4, help="dispatch.batch_size")
    args = parser.parse_args()
    if args.poll is not None:
        os.environ["GAITLAB_POLL_SECONDS"] = str(args.poll)
    config = workload(args.pairs, args.duration, args.batch_size)
    with tempfile.TemporaryDirectory(prefix="gaitlab-bench-") as folder:
        tmp = Path(folder)
        bare = bare_rate(config)
        one, first = fleet_rate(config, 1, tmp)
        two, second = fleet_rate(config, 2, tmp)
        load = os.getloadavg()
        print(
            f"{datetime.date.today()} on {os.cpu_count()} cores, load average "
            f"{load[0]:.2f} {load[1]:.2f} {load[2]:.2f} at the end"
        )
        print(
            f"workload: {args.pairs} crab-walk pairs of {args.duration:g} s episodes, batch "
            f"size {args.batch_size}, polling every {load_settings().poll_seconds:g} s"
        )
        print(f"bare pybullet loop (1 core)   : {bare:6.3f} evaluations/s")
        print(
            f"coordinator + RQ + 1 worker   : {one:6.3f} evaluations/s   "
            f"ratio to bare {one / bare:.3f} (target >= 0.95)"
        )
        print(
            f"coordinator + RQ + 2 workers  : {two:6.3f} evaluations/s   "
            f"per worker {two / 2 / bare:.3f} of bare; 2 vs 1 workers {two / one:.3f} "
            f"(target >= 1.8 on {os.cpu_count()} cores)"
        )
        print(f"  where 1 worker's time went : {shares(first['breakdown'], bare)}")
        print(f"  where 2 workers' time went : {shares(second['breakdown'], bare)}")
        if not args.no_demo:
            print(demo_hit_rate(tmp))


if __name__ == "__main__":
    main()
