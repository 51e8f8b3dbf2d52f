"""Fleet throughput: coordinator + RQ + 1 and 2 workers against the bare physics loop.

Run: .venv/bin/python bench/fleet.py [--pairs 24] [--duration 10] [--rounds 3] [--no-demo]
                                     [--poll 0.2] [--batch-size 4] [--beside] [--pin]
                                     [--keep] [--split] [--layouts 6]

One workload for every measurement: the first EA-f generation of a crab-walk run
(`--pairs` random programs, each with its linked sync). The bare loop evaluates those
pairs' target arrays serially in this process with only the PyBullet calls
(bench/sim.py's bare_episode). The fleet runs drive the same generation through the real
coordinator (SQLite, evaluation rows, cache), Redis, RQ and `gaitlab worker` processes,
each in a fresh database so nothing comes from the cache, with the default settings
(batch size 4, polling every 0.2 s). This machine's speed drifts by several per cent within
a minute, so the bench runs `--rounds` rounds of the bare loop, one worker and two workers
(each round in another order) and prints the medians of each round's ratios: one worker
against the bare loop of its round (target ≥ 0.95), two workers against one (target ≥ 1.8
on 2 cores). Then the demo preset runs through 2 workers and its cache hit rate is printed.

Every round starts its processes afresh: the bare loop runs in a new Python process, and
each round gets new worker processes. The same episode costs one process more CPU than
another for the whole of their lives, and a work horse inherits its worker's share of
that: `--layouts N` measures it, N `gaitlab worker` processes and this one taking turns
on one episode. Six identical workers ran it at 0.971 to 1.059 of this process (2026-12-17,
`--layouts 6 --rounds 15`); the likely cause is where each address space was laid out
(ASLR). A bench that kept one worker and one bare process for all its rounds measured
those two processes' draw as much as the fleet. `--keep` keeps the old way (one bare
process, workers kept up across the rounds).

Where a fleet run's time goes, from RQ's own timestamps of each job (enqueued, started,
ended) and the job's own measure of its evaluations: per worker, the share of the drive's
wall time in the evaluations themselves (targets + episode, the job function's per-item
seconds), in the job function around them (setup validation, pair parsing), in the work
horse around the function (RQ: the payload's decoding, the result's encoding and saving),
between jobs (the worker's dequeue, fork and bookkeeping), and idle (waiting for work: the
coordinator's poll and ask-to-ask turns, the generation's tail).

Beside the one worker's episodes, the coordinator, Redis and the worker's parent use the
other core part of the time. Their CPU over a drive (this process's, Redis's `INFO cpu`,
the worker process's own, its work horses' not) gives a duty; with `--beside`, each round
also times the bare loop while a spinner keeps the other core busy for that share of
every 10 ms: whether a neighbour's load of that size slows the physics here. With `--pin`,
this process (the coordinator and the bare loop) runs on core 0 and the one worker, work
horses included, on core 1, so neither moves the other off its core. `--split` runs no
fleet: the same batches, batch by batch in turn, through the bare loop, the job function in
this process and the job function in a child forked per batch (as RQ's work horse runs
it), so the runner's own measuring and the fork's cost each get a ratio of their own.
"""
# Run as `bench/fleet.py --bare-once ...`, the bare loop's rate in a fresh process.

from __future__ import annotations

import argparse
import contextlib
import datetime
import json
import math
import os
import statistics
import sys
import tempfile
import time
import uuid
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.processes import WorkerFleet, wait_for  # noqa: E402
from bench.runs import create_run, drive, outcome  # noqa: E402
from bench.sim import bare_episode  # noqa: E402
from core.config import ExperimentConfig  # noqa: E402
from core.presets import build_preset  # noqa: E402
from core.records import EvaluationSetup  # noqa: E402
from core.settings import load_settings  # noqa: E402
from dispatch.backends import RQDispatcher  # noqa: E402
from evolution.engine import Coevolution  # noqa: E402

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


def _spin(duty: float, stop: Any) -> None:
    # Busy for `duty` of every 10 ms, asleep the rest: a neighbour's load on another core.
    period = 0.01
    while not stop.is_set():
        start = time.perf_counter()
        while time.perf_counter() - start < duty * period:
            pass
        time.sleep((1.0 - duty) * period)


def bare_rate(config: ExperimentConfig, beside: float = 0.0) -> float:
    """Evaluations per second of the bare loop; with `beside` > 0, while a spinner keeps
    another core busy for that share of the time."""
    import multiprocessing

    requests = Coevolution(config.evolution, config.seed).ask()
    rows = [EvaluationSetup.from_config(config).targets(r.pair).tolist() for r in requests]
    spinner = None
    stop = multiprocessing.Event()
    if beside > 0:
        spinner = multiprocessing.Process(target=_spin, args=(min(beside, 1.0), stop))
        spinner.start()
    try:
        start = time.perf_counter()
        for row in rows:
            bare_episode(row, config.robot, config.sim, config.arena)
        return len(rows) / (time.perf_counter() - start)
    finally:
        if spinner is not None:
            stop.set()
            spinner.join()


def fresh_bare_rate(args: argparse.Namespace, beside: float = 0.0) -> float:
    """bare_rate in a new Python process: an address-space layout of its own (see above)."""
    import subprocess

    command = [sys.executable, __file__, "--bare-once", "--pairs", str(args.pairs)]
    command += ["--duration", str(args.duration), "--batch-size", str(args.batch_size)]
    command += ["--beside-duty", str(beside)]
    done = subprocess.run(command, capture_output=True, text=True, check=True, cwd=ROOT)
    return float(done.stdout.split()[-1])


def layouts(count: int, rounds: int, tmp: Path) -> list[str]:
    """CPU seconds of one crab reference episode in `count` fresh `gaitlab worker`
    processes (one job each turn, timed inside the work horse) and in this process, all
    taking turns: how much a process's address-space layout alone moves the physics."""
    from redis import Redis
    from rq import Queue, Worker

    from dispatch.connection import JOB_SERIALIZER

    names = ["this process", *(f"worker {i + 1}" for i in range(count))]
    spent: dict[str, list[float]] = {name: [] for name in names}
    with contextlib.ExitStack() as stack:
        fleets = []
        for i in range(count):
            (tmp / f"layout-{i}").mkdir()
            fleets.append(stack.enter_context(Fleet(1, tmp / f"layout-{i}")))
        connection = Redis.from_url(REDIS_URL)
        stack.callback(connection.close)
        queues = [Queue(f.queue, connection=connection, serializer=JOB_SERIALIZER) for f in fleets]
        for round_ in range(rounds):
            order = names[round_ % len(names) :] + names[: round_ % len(names)]
            for name in order:
                if name == "this process":
                    spent[name].append(reference_episode_cpu())
                    continue
                job = queues[names.index(name) - 1].enqueue(
                    "bench.fleet.reference_episode_cpu", job_timeout=600
                )
                wait_for(lambda job=job: job.get_status(refresh=True) == "finished", 600, "a job")
                spent[name].append(float(job.return_value()))
        assert all(len(Worker.all(queue=q)) == 1 for q in queues)
    median = {name: statistics.median(values) for name, values in spent.items()}
    base = median["this process"]
    lines = [
        f"{name:<13}: {value:.4f} s CPU per episode (median of {rounds}), this process / it "
        f"{base / value:.3f}"
        for name, value in median.items()
    ]
    workers = [base / median[name] for name in names[1:]]
    lines.append(
        f"workers, this process / it: {min(workers):.3f} to {max(workers):.3f} "
        f"(spread {max(workers) / min(workers) - 1:.1%}); the same code, the same episode"
    )
    return lines


def reference_episode_cpu() -> float:
    """CPU seconds (time.process_time) of one crab-walk episode of the reference gait,
    through sim.runner.run_episode; also a job function for `--layouts`."""
    from sim.config import RobotConfig, SimConfig
    from sim.reference import reference_targets
    from sim.runner import run_episode
    from sim.tasks import task_by_name

    robot, sim = RobotConfig(kind="crab"), SimConfig()
    targets = reference_targets("crab", sim)
    start = time.process_time()
    run_episode(targets, robot=robot, task=task_by_name("crab-walk"), sim=sim)
    return time.process_time() - start


def redis_cpu(redis_url: str) -> float:
    """Redis's own CPU seconds so far (user + system, every thread)."""
    from redis import Redis

    connection = Redis.from_url(redis_url)
    try:
        info = connection.info("cpu")
        return float(info["used_cpu_user"]) + float(info["used_cpu_sys"])
    finally:
        connection.close()


def own_cpu(pids: list[int]) -> float:
    """CPU seconds of these processes themselves (their children's not)."""
    import psutil

    total = 0.0
    for pid in pids:
        times = psutil.Process(pid).cpu_times()
        total += times.user + times.system
    return total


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


def one_worker_parts(bare: float, parts: dict[str, float]) -> tuple[float, float]:
    """One worker's ratio to the bare loop in two factors, from `bare` (the bare loop's
    evaluations per second) and the worker's `breakdown`: the share of the run its
    physics got (the rest is the fleet's own: queue, work horse, between jobs, idle) and
    the physics' speed in the worker against the bare loop's process (the bare loop's
    seconds per evaluation over the job's own per-item seconds, the runner's measuring
    included). Their product is the ratio when the jobs evaluated what the drive counts;
    only the first factor is the fleet's doing."""
    physics = (1.0 / bare) / parts["per evaluation"] if parts["per evaluation"] else math.nan
    return parts["evaluations"], physics


class Fleet:
    """`workers` real `gaitlab worker` processes on a queue of their own, kept up across the
    rounds; each drive goes into a fresh SQLite database, so nothing comes from the cache."""

    def __init__(self, workers: int, tmp: Path, cores: set[int] | None = None) -> None:
        self.workers, self.tmp, self.cores = workers, tmp, cores
        self.queue = f"gaitlab-bench-{uuid.uuid4().hex[:8]}"
        env = {
            **os.environ,
            "REDIS_URL": REDIS_URL,
            "GAITLAB_QUEUE": self.queue,
            "PYTHONPATH": str(ROOT),
        }
        self.fleet = WorkerFleet(env, tmp)

    def __enter__(self) -> Fleet:
        from redis import Redis
        from rq import Queue, Worker

        self.fleet.start(self.workers)
        if self.cores is not None:  # their work horses, forked later, inherit it
            import psutil

            for proc in self.fleet.procs:
                psutil.Process(proc.pid).cpu_affinity(sorted(self.cores))
        connection = Redis.from_url(REDIS_URL)
        try:
            wait_for(
                lambda: (
                    len(Worker.all(queue=Queue(self.queue, connection=connection))) >= self.workers
                ),
                60,
                "workers to register",
            )
        finally:
            connection.close()
        return self

    def __exit__(self, *exc: object) -> None:
        self.fleet.stop()

    def rate(self, config: ExperimentConfig) -> tuple[float, dict[str, Any]]:
        """Drive the workload once; its evaluations per second and what the run left."""
        url = f"sqlite:///{self.tmp / f'fleet-{self.workers}-{uuid.uuid4().hex[:8]}.db'}"
        run_id = create_run(url, config)
        dispatcher = RQDispatcher(REDIS_URL, queue=self.queue)
        pids = [proc.pid for proc in self.fleet.procs]
        begun = datetime.datetime.now(datetime.UTC)
        beside = time.process_time() + redis_cpu(REDIS_URL) + own_cpu(pids)
        start = time.perf_counter()
        status = drive(url, run_id, dispatcher, load_settings(GAITLAB_HOME=self.tmp))
        seconds = time.perf_counter() - start
        beside = time.process_time() + redis_cpu(REDIS_URL) + own_cpu(pids) - beside
        result = outcome(url, run_id)
        assert status == "finished", result
        jobs = [j for j in job_times(REDIS_URL, self.queue) if j["enqueued"] >= begun]
        result["breakdown"] = breakdown(jobs, seconds, self.workers)
        result["beside"] = beside / seconds
        return result["evaluations"] / seconds, result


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


def forked_json(call: Callable[[], Any]) -> Any:
    """`call()` in a child forked for it, as RQ's work horse runs a job, the parent
    waiting; its JSON answer, read back through a pipe."""
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: run, hand back the answer, leave at once
        os.close(read)
        code = 0
        try:
            os.write(write, json.dumps(call()).encode())
        except BaseException:  # noqa: BLE001 - the parent sees an empty answer
            code = 1
        finally:
            os._exit(code)
    os.close(write)
    data = b""
    while chunk := os.read(read, 1 << 16):
        data += chunk
    os.close(read)
    os.waitpid(pid, 0)
    if not data:
        raise RuntimeError("the forked job failed")
    return json.loads(data)


def _forked(call: Callable[[], list[float]]) -> list[float]:
    # The per-evaluation seconds of a job run in a forked child.
    return [float(x) for x in forked_json(call)]


def split(config: ExperimentConfig, rounds: int) -> list[str]:
    """Seconds per evaluation of the same batches three ways, batch by batch in turn (each
    round in another order): the bare loop; the job function (worker.jobs.evaluate_batch,
    its own per-item seconds) in this process; and the job function in a child forked for
    each batch, as RQ's work horse runs it. The gaps between them are the runner's own
    measuring and the fork's cost; what is left of the fleet's gap is the worker's."""
    from worker.jobs import evaluate_batch

    setup = EvaluationSetup.from_config(config)
    requests = Coevolution(config.evolution, config.seed).ask()
    rows = {r.id: setup.targets(r.pair).tolist() for r in requests}
    items = [{"id": r.id, **r.pair.to_payload()} for r in requests]
    size = config.dispatch.batch_size
    batches = [items[i : i + size] for i in range(0, len(items), size)]

    def job(batch: list[dict[str, Any]]) -> list[float]:
        payload = {"setup": setup.to_payload(), "items": batch, "trajectories": "best"}
        return [float(r["seconds"]) for r in evaluate_batch(payload)["results"]]

    def bare(batch: list[dict[str, Any]]) -> list[float]:
        seconds = []
        for item in batch:
            start = time.perf_counter()
            bare_episode(rows[item["id"]], config.robot, config.sim, config.arena)
            seconds.append(time.perf_counter() - start)
        return seconds

    ways: dict[str, Callable[[list[dict[str, Any]]], list[float]]] = {
        "bare loop": bare,
        "job in this process": job,
        "job in a forked child": lambda batch: _forked(lambda: job(batch)),
    }
    spent: dict[str, list[float]] = {name: [] for name in ways}
    names = list(ways)
    for round_ in range(rounds):
        order = names[round_ % 3 :] + names[: round_ % 3]
        for batch in batches:
            for name in order:
                spent[name].extend(ways[name](batch))
    mean = {name: statistics.fmean(values) for name, values in spent.items()}
    base = mean["bare loop"]
    return [
        f"{name:<22}: {value:.4f} s per evaluation, bare loop / this {base / value:.3f}"
        f" ({len(spent[name])} evaluations)"
        for name, value in mean.items()
    ]


class KindFleet(Fleet):
    """A Fleet of `gaitlab worker --kind KIND` processes (fork: a work horse per job;
    simple: every job in the worker's own process)."""

    def __init__(self, kind: str, workers: int, tmp: Path) -> None:
        super().__init__(workers, tmp)
        self.fleet.env["GAITLAB_WORKER_KIND"] = kind


def compare_kinds(args: argparse.Namespace, tmp: Path) -> list[str]:
    """`--kinds`: each round the bare loop (a fresh process) and one fresh worker of each
    kind, in an order that turns round by round, so a slow spell of the machine hits every
    kind alike. Per kind: its ratio to the bare loop of its round and that ratio factored
    (one_worker_parts); and simple / fork, round by round."""
    config = workload(args.pairs, args.duration, args.batch_size)
    kinds = ["fork", "simple"]
    names = ["bare", *kinds]
    rates: dict[str, list[float]] = {name: [] for name in names}
    runs: dict[str, list[dict[str, Any]]] = {kind: [] for kind in kinds}
    for round_ in range(args.rounds):
        for name in names[round_ % len(names) :] + names[: round_ % len(names)]:
            if name == "bare":
                rates[name].append(fresh_bare_rate(args))
                continue
            with KindFleet(name, 1, tmp) as fleet:
                rate, result = fleet.rate(config)
            rates[name].append(rate)
            runs[name].append(result)
    lines = []
    for kind in kinds:
        ratio = [r / b for r, b in zip(rates[kind], rates["bare"], strict=True)]
        factored = [
            one_worker_parts(b, run["breakdown"])
            for b, run in zip(rates["bare"], runs[kind], strict=True)
        ]
        got = [share for share, _ in factored]
        speed = [physics for _, physics in factored]
        lines.append(
            f"1 worker, {kind:<6}: {statistics.median(rates[kind]):6.3f} evaluations/s, ratio "
            f"to bare {statistics.median(ratio):.3f} {_each(ratio)} (target >= 0.95); the "
            f"physics' share {statistics.median(got):.3f} {_each(got)} x its speed against the "
            f"bare loop's process {statistics.median(speed):.3f} {_each(speed)} (target >= 0.97)"
        )
    versus = [s / f for s, f in zip(rates["simple"], rates["fork"], strict=True)]
    lines.append(f"simple / fork, round by round: {statistics.median(versus):.3f} {_each(versus)}")
    bare = rates["bare"]
    lines.append(
        f"bare loop: {statistics.median(bare):.3f} evaluations/s {_each(bare)}; "
        f"{1 / statistics.median(bare):.3f} s per evaluation"
    )
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", type=int, default=24)
    parser.add_argument("--duration", type=float, default=10.0, help="episode seconds")
    parser.add_argument("--rounds", type=int, default=3, help="of bare, 1 and 2 workers (3)")
    parser.add_argument("--no-demo", action="store_true", help="skip the demo cache hit rate")
    parser.add_argument("--poll", type=float, default=None, help="GAITLAB_POLL_SECONDS")
    parser.add_argument("--batch-size", type=int, default=4, help="dispatch.batch_size")
    parser.add_argument(
        "--beside",
        action="store_true",
        help="each round, also the bare loop beside a spinner at the fleet's own load",
    )
    parser.add_argument(
        "--pin",
        action="store_true",
        help="this process (the coordinator, the bare loop) on core 0, the one worker on core 1",
    )
    parser.add_argument(
        "--split",
        action="store_true",
        help="only the bare loop, the job in this process and the job in a forked child, "
        "batch by batch in turn (no workers): where one worker's gap is",
    )
    parser.add_argument(
        "--keep",
        action="store_true",
        help="the bare loop in this process and the workers kept up across the rounds, "
        "instead of fresh processes every round",
    )
    parser.add_argument(
        "--layouts",
        type=int,
        default=0,
        metavar="N",
        help="only: N fresh workers and this process taking turns on one episode, "
        "--rounds times (use 15 or more): the spread that the processes' layouts alone give",
    )
    parser.add_argument(
        "--kinds",
        action="store_true",
        help="only: the bare loop and one worker of each kind (`gaitlab worker --kind fork` "
        "and `--kind simple`), interleaved round by round, each in fresh processes",
    )
    parser.add_argument("--bare-once", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--beside-duty", type=float, default=0.0, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.bare_once:
        config = workload(args.pairs, args.duration, args.batch_size)
        print(bare_rate(config, beside=args.beside_duty))
        return
    if args.layouts:
        with tempfile.TemporaryDirectory(prefix="gaitlab-bench-") as folder:
            print(
                f"{datetime.date.today()}: {args.layouts} fresh workers and this process, "
                f"{args.rounds} turns each"
            )
            print("\n".join(layouts(args.layouts, args.rounds, Path(folder))))
        return
    if args.kinds:
        if args.poll is not None:
            os.environ["GAITLAB_POLL_SECONDS"] = str(args.poll)
        with tempfile.TemporaryDirectory(prefix="gaitlab-bench-") as folder:
            before = os.getloadavg()
            lines = compare_kinds(args, Path(folder))
            after = os.getloadavg()
        print(
            f"{datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC on {os.cpu_count()} "
            f"cores, load average {before[0]:.2f} {before[1]:.2f} {before[2]:.2f} before, "
            f"{after[0]:.2f} {after[1]:.2f} {after[2]:.2f} after"
        )
        print(
            f"workload: {args.pairs} crab-walk pairs of {args.duration:g} s episodes, batch "
            f"size {args.batch_size}, polling every {load_settings().poll_seconds:g} s; "
            f"{args.rounds} rounds, medians, fresh processes each round"
        )
        print("\n".join(lines))
        return
    if args.split:
        config = workload(args.pairs, args.duration, args.batch_size)
        print(
            f"{datetime.date.today()}: {args.pairs} crab-walk pairs of {args.duration:g} s "
            f"episodes, batches of {args.batch_size}, {args.rounds} rounds"
        )
        print("\n".join(split(config, args.rounds)))
        return
    if args.pin:
        os.sched_setaffinity(0, {0})
    if args.poll is not None:
        os.environ["GAITLAB_POLL_SECONDS"] = str(args.poll)
    config = workload(args.pairs, args.duration, args.batch_size)
    kinds = ["bare", "one", "two"] + (["beside"] if args.beside else [])
    rates: dict[str, list[float]] = {k: [] for k in kinds}
    runs: dict[str, list[dict[str, Any]]] = {"one": [], "two": []}
    with tempfile.TemporaryDirectory(prefix="gaitlab-bench-") as folder:
        tmp = Path(folder)
        with contextlib.ExitStack() as kept:
            fleets: dict[str, Fleet] = {}
            for round_ in range(args.rounds):
                with contextlib.ExitStack() as fresh:
                    if not fleets or not args.keep:
                        own = kept if args.keep else fresh
                        fleets = {
                            "one": own.enter_context(Fleet(1, tmp, {1} if args.pin else None)),
                            "two": own.enter_context(Fleet(2, tmp, {0, 1} if args.pin else None)),
                        }
                    # Each round in another order, so a slow spell hits every kind alike.
                    for kind in kinds[round_ % len(kinds) :] + kinds[: round_ % len(kinds)]:
                        if kind == "bare":
                            fast = bare_rate(config) if args.keep else fresh_bare_rate(args)
                            rates[kind].append(fast)
                        elif kind == "beside":
                            duty = runs["one"][-1]["beside"] if runs["one"] else 0.02
                            crowded = (
                                bare_rate(config, beside=duty)
                                if args.keep
                                else fresh_bare_rate(args, beside=duty)
                            )
                            rates[kind].append(crowded)
                        else:
                            rate, result = fleets[kind].rate(config)
                            rates[kind].append(rate)
                            runs[kind].append(result)
        load = os.getloadavg()
        bare, one, two = (statistics.median(rates[k]) for k in ("bare", "one", "two"))
        per_round = {
            "one": [o / b for o, b in zip(rates["one"], rates["bare"], strict=True)],
            "two": [t / o for t, o in zip(rates["two"], rates["one"], strict=True)],
        }
        print(
            f"{datetime.date.today()} on {os.cpu_count()} cores, load average "
            f"{load[0]:.2f} {load[1]:.2f} {load[2]:.2f} at the end"
        )
        print(
            f"workload: {args.pairs} crab-walk pairs of {args.duration:g} s episodes, batch "
            f"size {args.batch_size}, polling every {load_settings().poll_seconds:g} s; "
            f"{args.rounds} rounds, medians; "
            + ("processes kept across the rounds" if args.keep else "fresh processes each round")
        )
        print(f"bare pybullet loop (1 core)   : {bare:6.3f} evaluations/s   {_each(rates['bare'])}")
        print(
            f"coordinator + RQ + 1 worker   : {one:6.3f} evaluations/s   ratio to bare "
            f"{statistics.median(per_round['one']):.3f} (target >= 0.95; by round "
            f"{_each(per_round['one'])})"
        )
        print(
            f"coordinator + RQ + 2 workers  : {two:6.3f} evaluations/s   2 vs 1 workers "
            f"{statistics.median(per_round['two']):.3f} (target >= 1.8 on {os.cpu_count()} "
            f"cores; by round {_each(per_round['two'])})"
        )
        if args.beside:
            duty = statistics.median(r["beside"] for r in runs["one"])
            crowded = statistics.median(rates["beside"])
            print(
                f"{f'bare loop, {duty:.1%} beside':<30}: {crowded:6.3f} evaluations/s   "
                f"ratio to bare {crowded / bare:.3f} (a spinner on another core at the "
                "coordinator's, Redis's and the worker's own CPU share)"
            )
        parts = [
            one_worker_parts(b, run["breakdown"])
            for b, run in zip(rates["bare"], runs["one"], strict=True)
        ]
        got = [physics_share for physics_share, _ in parts]
        speed = [physics for _, physics in parts]
        print(
            f"  1 worker's ratio, factored   : the physics' share of its time "
            f"{statistics.median(got):.3f} (by round {_each(got)}; the rest is the fleet's "
            f"own: queue, work horse, between jobs, idle) x the physics' speed in the worker "
            f"against the bare loop's process {statistics.median(speed):.3f} (by round "
            f"{_each(speed)}); bare loop rounds {min(rates['bare']):.3f} to "
            f"{max(rates['bare']):.3f} evaluations/s"
        )
        first, second = runs["one"][-1], runs["two"][-1]
        print(f"  where 1 worker's time went : {shares(first['breakdown'], bare)}")
        print(f"  where 2 workers' time went : {shares(second['breakdown'], bare)}")
        print("  (the last round's; the evaluations' share is what the queue leaves the physics)")
        if not args.no_demo:
            print(demo_hit_rate(tmp))


def _each(values: list[float]) -> str:
    return "[" + ", ".join(f"{v:.3f}" for v in values) + "]"


if __name__ == "__main__":
    main()
