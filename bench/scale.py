"""Coordinator scale: its CPU per evaluation, the evaluations per second it sustains through
Redis and RQ, the database bytes per evaluation, and its predicted share of a generation.

Run: .venv/bin/python bench/scale.py [--generations 6] [--workers 16] [--no-postgres]
                                     [--no-vacuum] [--profile 25] [--episode-seconds S]
                                     [--cpython-gc]

The workload is the thesis's populations (crab-walk preset: EA-f 500, EA-s 40) with
near-free episodes (sim.duration 0.05 s, 5 control steps), on a compressed schedule so that
a few generations hold every kind of ask round: EA-s breeds from generation 2 every second
generation (30 steady-state rounds of 5 evaluations each), relinking every 3rd generation
(500 x 5 candidates). The coordinator runs in this process (as gaitlab.wiring.drive_run runs
it, with an RQDispatcher), `--workers` `gaitlab worker` processes serve a private queue on
REDIS_URL, and the run is driven once into a fresh SQLite file and once into a throwaway
PostgreSQL database (created on GAITLAB_BENCH_POSTGRES_URL, dropped at the end).

Printed, per database:
- coordinator CPU per evaluation: this process's CPU time (time.process_time: every thread
  of the coordinator, none of the workers') over the run, divided by the evaluations the
  engine was told (cache hits included); and the engine's own share of it, from replaying
  the same run's asks and tells alone with the fitnesses the run stored;
- evaluations per second: evaluations told / wall seconds of the drive (with near-free
  episodes this is what Redis, RQ and the workers' per-job costs allow on this machine);
- database bytes per evaluation: SQLite file growth after a TRUNCATE checkpoint (the WAL
  folded in), PostgreSQL growth of pg_total_relation_size over the tables (heap, TOAST and
  indexes) as written and after VACUUM FULL; with the tables that take it. A third drive
  (`--no-vacuum` skips it) runs on PostgreSQL with a plain VACUUM after every generation,
  as autovacuum would keep a long run's tables: the row version a result replaces is then
  space the next inserts reuse.

Polls of the fleet and the writes of their results come at a fixed pace (one per
GAITLAB_POLL_SECONDS at most), so on a fleet faster than this machine's they are shared by
more evaluations: the share is also given with them taken out, the bound a big fleet tends
to. Then the coordinator's predicted share of a generation on W workers with episodes of
`--episode-seconds` (default: measured here, a 10-s crab-walk episode, median of 3):
    share(W) = c·W / (c·W + t)     saturation W* = t / c
with c the coordinator CPU per evaluation and t a worker's seconds per evaluation: a
generation of E evaluations takes E·t/W on the fleet plus E·c in the coordinator when the
two do not overlap (Amdahl's serial part); when they do overlap, W* is where the
coordinator is busy all the time and more workers only wait. It asserts nothing.
`--profile N` runs the SQLite drive under cProfile and prints its top N entries (its CPU
figure is then cProfile's, inflated, and marked so); `--profile-out FILE` also keeps the
profile for pstats. Without them, the CPU by part (the store's transactions, the
dispatcher's calls, the engine's steps) comes from process_time around each call.
The garbage collector's share is counted apart (gc.callbacks: its collections, their CPU,
within the figures above); `--cpython-gc` drives with CPython's own thresholds instead of
the coordinator's (scheduler.collector), to compare the two.
"""

from __future__ import annotations

import argparse
import cProfile
import datetime
import gc
import io
import os
import pstats
import sqlite3
import sys
import tempfile
import time
import uuid
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.ledger import Ledger  # noqa: E402
from core.config import ExperimentConfig  # noqa: E402
from core.presets import build_preset  # noqa: E402

REDIS_URL = os.environ.get("REDIS_URL", "redis://127.0.0.1:6379/0")
POSTGRES_URL = os.environ.get(
    "GAITLAB_BENCH_POSTGRES_URL", "postgresql+psycopg://postgres@127.0.0.1:5432/test"
)
FLEETS = (64, 256, 1024)

# What the CPU breakdown times: the RunStore's transactions, the Dispatcher's calls, and
# the engine's steps (ask, tell, and what a generation's commit takes from it).
STORE_CALLS = (
    "claim", "load", "renew", "release", "serve_ask", "cached", "record_results",
    "cache_put", "commit_generation",
)  # fmt: skip
DISPATCH_CALLS = ("submit_many", "collect", "workers", "cancel", "running", "forget_all")
ENGINE_CALLS = ("ask", "tell", "population_snapshot", "state", "champion")

# The compressed schedule: every kind of ask round within a few generations.
WORKLOAD: dict[str, Any] = {
    "sim.duration": 0.05,
    "sync.start_generation": 2,
    "sync.breed_every": 2,
    "coevolution.relink_every": 3,
    "seed": 2026,
}


def workload(generations: int, batch_size: int | None = None) -> ExperimentConfig:
    """The crab-walk preset (500 x 40) on the compressed schedule, near-free episodes."""
    overrides: dict[str, Any] = {**WORKLOAD, "generations": generations}
    if batch_size is not None:
        overrides["dispatch.batch_size"] = batch_size
    return build_preset("crab-walk", overrides)


# -- the model: pure, tested in tests/bench ----------------------------------------------
def coordinator_share(per_evaluation: float, episode_seconds: float, workers: int) -> float:
    """The coordinator's share of a generation on `workers` when its work and the fleet's
    do not overlap: c·W / (c·W + t), per evaluation c on the coordinator, t on a worker."""
    serial = per_evaluation * workers
    return serial / (serial + episode_seconds)


def saturation(per_evaluation: float, episode_seconds: float) -> float:
    """Workers one coordinator keeps busy at most, t / c (then it works all the time)."""
    return episode_seconds / per_evaluation


def per_evaluation(total: float, evaluations: int) -> float:
    return total / evaluations if evaluations else float("nan")


# -- measurements --------------------------------------------------------------------------
@dataclass
class Polls:
    """The coordinator's polls of the fleet: how many, and their CPU (results decoded)."""

    count: int = 0
    cpu: float = 0.0
    writes: int = 0  # transactions writing results (one per poll that brought some)
    write_cpu: float = 0.0


@dataclass
class Collections:
    """The garbage collector's work while counting: collections by generation, their CPU."""

    counts: list[int] = field(default_factory=lambda: [0, 0, 0])
    cpu: float = 0.0
    threshold: tuple[int, ...] = ()  # gc.get_threshold() inside the drive
    _started: dict[int, float] = field(default_factory=dict)

    def _callback(self, phase: str, info: dict[str, int]) -> None:
        generation = info["generation"]
        if phase == "start":
            self._started[generation] = time.process_time()
        elif generation in self._started:
            self.counts[generation] += 1
            self.cpu += time.process_time() - self._started.pop(generation)

    def start(self) -> None:
        gc.callbacks.append(self._callback)

    def stop(self) -> None:
        gc.callbacks.remove(self._callback)


@dataclass
class Drive:
    """One drive of the workload into one database."""

    label: str
    status: str
    evaluations: int  # told to the engine, cache hits included
    cache_hits: int
    generations: int
    cpu: float  # s, this process
    wall: float  # s
    system: float = 0.0  # s of `cpu` in the kernel (socket and file calls)
    # (CPU s, evaluations) of each generation, as the coordinator reported it closed
    generation_cpu: list[tuple[float, int]] = field(default_factory=list)
    engine_cpu: float = 0.0  # s, the same asks and tells replayed alone
    grown: int = 0  # bytes of database written
    live: int | None = None  # bytes after VACUUM FULL (PostgreSQL)
    tables: dict[str, int] = field(default_factory=dict)  # bytes by table (with indexes)
    profile: str | None = None
    packing: str | None = None  # packing_cost's line
    polls: Polls = field(default_factory=Polls)
    ledger: Ledger = field(default_factory=Ledger)
    collections: Collections = field(default_factory=Collections)


def sqlite_bytes(path: Path) -> tuple[int, dict[str, int]]:
    """The file's size once its WAL is checkpointed into it, and the bytes of each table
    with its indexes (SQLite's dbstat, where it is compiled in)."""
    with sqlite3.connect(path) as connection:
        connection.execute("PRAGMA wal_checkpoint(TRUNCATE)")
        tables: dict[str, int] = {}
        try:
            rows = connection.execute(
                "SELECT s.name, m.tbl_name, sum(s.pgsize) FROM dbstat s "
                "JOIN sqlite_schema m ON m.name = s.name GROUP BY s.name"
            ).fetchall()
        except sqlite3.OperationalError:  # no dbstat in this build
            rows = []
        for _, table, size in rows:
            tables[table] = tables.get(table, 0) + int(size)
    connection.close()
    return path.stat().st_size, tables


def packing_cost(path: Path, evaluations: int) -> str:
    """What db.packing costs the coordinator on this run's rows: each evaluation's pair and
    each individual's program packed again (as the ask and the generation's commit pack
    them), timed with process_time, with the bytes it saved."""
    from db.packing import pack_text, unpack_text

    with sqlite3.connect(path) as connection:
        pairs = [unpack_text(p) for (p,) in connection.execute("SELECT payload FROM evaluations")]
        programs = [
            unpack_text(p) for (p,) in connection.execute("SELECT program FROM individuals")
        ]
    connection.close()
    cost: dict[str, tuple[float, int, int]] = {}
    for name, texts in (("pair", pairs), ("program", programs)):
        start = time.process_time()
        packed = sum(len(pack_text(t)) for t in texts)
        cost[name] = (time.process_time() - start, sum(len(t.encode()) for t in texts), packed)
    (pair_cpu, pair_text, pair_packed), (program_cpu, program_text, program_packed) = (
        cost["pair"],
        cost["program"],
    )
    return (
        f"  packing (db.packing, within the CPU above): "
        f"{per_evaluation(pair_cpu, len(pairs)) * 1e6:.1f} us per pair "
        f"({per_evaluation(pair_text, len(pairs)):.0f} bytes of text to "
        f"{per_evaluation(pair_packed, len(pairs)):.0f}), "
        f"{per_evaluation(program_cpu, len(programs)) * 1e6:.1f} us per program "
        f"({per_evaluation(program_text, len(programs)):.0f} to "
        f"{per_evaluation(program_packed, len(programs)):.0f}): "
        f"{per_evaluation(pair_cpu + program_cpu, evaluations) * 1000:.3f} ms per evaluation"
    )


def postgres_bytes(url: str) -> dict[str, int]:
    """pg_total_relation_size of each gaitlab table (heap, TOAST and indexes)."""
    from sqlalchemy import create_engine, text

    from db.models import Base

    engine = create_engine(url)
    try:
        with engine.connect() as connection:
            return {
                t.name: int(
                    connection.execute(
                        text("SELECT pg_total_relation_size(CAST(:t AS regclass))"), {"t": t.name}
                    ).scalar_one()
                )
                for t in Base.metadata.sorted_tables
            }
    finally:
        engine.dispose()


def vacuum(url: str, full: bool = False) -> None:
    """VACUUM (or VACUUM FULL) every table of the database."""
    from sqlalchemy import create_engine, text

    engine = create_engine(url, isolation_level="AUTOCOMMIT")
    try:
        with engine.connect() as connection:
            connection.execute(text("VACUUM FULL" if full else "VACUUM"))
    finally:
        engine.dispose()


@contextmanager
def throwaway_postgres(admin_url: str) -> Iterator[str]:
    """A fresh database on the server of `admin_url`, dropped on exit."""
    from sqlalchemy import create_engine, text
    from sqlalchemy.engine import make_url

    from db.engine import normalise_url

    admin = create_engine(normalise_url(admin_url), isolation_level="AUTOCOMMIT")
    name = f"gaitlab_scale_{os.getpid()}_{uuid.uuid4().hex[:6]}"
    with admin.connect() as connection:
        connection.execute(text(f'CREATE DATABASE "{name}"'))
    try:
        yield (
            make_url(normalise_url(admin_url))
            .set(database=name)
            .render_as_string(hide_password=False)
        )
    finally:
        with admin.connect() as connection:
            connection.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
        admin.dispose()


def told_fitness(url: str, run_id: int) -> dict[str, float]:
    from sqlalchemy import select

    from db.models import Evaluation
    from gaitlab.wiring.database import open_database

    with open_database(url).begin() as session:
        rows = session.execute(
            select(Evaluation.request_id, Evaluation.fitness).where(Evaluation.run_id == run_id)
        )
        return {str(r): float(f) for r, f in rows if f is not None}


def engine_cpu(config: ExperimentConfig, fitness: Mapping[str, float]) -> float:
    """CPU seconds of the engine alone on the same run: its asks, tells, snapshots, states."""
    from evolution.engine import Coevolution
    from scheduler.collector import fewer_collections

    start = time.process_time()
    with fewer_collections():  # as the coordinator drives it
        engine = Coevolution(config.evolution, config.seed)
        while not engine.finished:
            report = engine.tell({r.id: fitness[r.id] for r in engine.ask()})
            if report is not None:
                engine.population_snapshot()
                engine.state()
    return time.process_time() - start


def drive_once(
    label: str,
    url: str,
    config: ExperimentConfig,
    queue: str,
    home: Path,
    *,
    profile: int = 0,
    profile_out: Path | None = None,
    before: Callable[[], None] = lambda: None,
    between: Callable[[], None] = lambda: None,
) -> Drive:
    """Create the run, drive it here through RQ, and read what it left; `before` runs once
    the run is created, `between` after every generation."""
    from core.settings import load_settings
    from db import queries
    from db.store import SqlRunStore
    from dispatch.backends import RQDispatcher
    from evolution.engine import Coevolution
    from gaitlab.wiring.database import open_database
    from gaitlab.wiring.driving import create_run
    from scheduler.coordinator import Coordinator, ProgressEvent

    sessions = open_database(url)
    run_id = create_run(sessions, config, "crab-walk")
    before()
    settings = load_settings(GAITLAB_HOME=home)
    # CPU by part: the store's transactions, the dispatcher's calls, the engine's steps
    # (the wait before a poll is sleep: no CPU).
    ledger = Ledger()
    Timed = ledger.instrument(SqlRunStore, STORE_CALLS, "store")
    Counted = ledger.instrument(RQDispatcher, DISPATCH_CALLS, "dispatch")
    dispatcher = Counted(REDIS_URL, queue=queue)
    # CPU time, not wall time: sleeping and waiting on sockets are not the coordinator's cost.
    profiler = cProfile.Profile(time.process_time) if profile else None
    marks: list[tuple[float, int]] = []
    collections = Collections()

    def progress(event: ProgressEvent) -> None:
        collections.threshold = gc.get_threshold()
        if event.report is not None:
            marks.append((time.process_time(), int(event.report.evaluations)))
            between()

    collections.start()
    cpu, wall, system = time.process_time(), time.perf_counter(), os.times().system
    cpu_start = cpu
    engine_methods = {n: getattr(Coevolution, n) for n in ENGINE_CALLS}
    for name, method in engine_methods.items():
        setattr(Coevolution, name, ledger.wrap(f"engine.{name}", method))
    try:
        if profiler is not None:
            profiler.enable()
        # What gaitlab.wiring.drive_run does, with the store timed.
        coordinator = Coordinator(
            store=Timed(sessions),
            settings=settings,
            dispatcher=dispatcher,
            owner="bench-scale",
            on_progress=progress,
        )
        if coordinator.claim(run_id) != run_id:
            raise RuntimeError(f"run {run_id} could not be claimed")
        status = coordinator.drive(run_id)
    finally:
        if profiler is not None:
            profiler.disable()
        cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
        system = os.times().system - system
        collections.stop()
        measured = ledger.copy()
        for name, method in engine_methods.items():
            setattr(Coevolution, name, method)
        dispatcher.forget_all()
        dispatcher.close()
    with sessions.begin() as session:
        run = queries.get_run(session=session, run_id=run_id)
        if run is None:
            raise RuntimeError(f"run {run_id} vanished")
        drive = Drive(
            label,
            status,
            run.evaluations_done,
            run.cache_hits,
            run.generation,
            cpu,
            wall,
            system,
            polls=Polls(
                measured.calls.get("dispatch.collect", 0),
                measured.cpu.get("dispatch.collect", 0.0),
                measured.calls.get("store.record_results", 0),
                measured.cpu.get("store.record_results", 0.0),
            ),
            ledger=measured,
            collections=collections,
        )
    sessions.kw["bind"].dispose()
    starts = [cpu_start] + [t for t, _ in marks[:-1]]
    drive.generation_cpu = [(t - t0, n) for (t, n), t0 in zip(marks, starts, strict=True)]
    if profiler is not None:
        drive.profile = top_entries(profiler, profile)
        if profile_out is not None:
            profiler.dump_stats(profile_out)
    drive.engine_cpu = engine_cpu(config, told_fitness(url, run_id))
    return drive


def top_entries(profiler: cProfile.Profile, count: int) -> str:
    out = io.StringIO()
    stats = pstats.Stats(profiler, stream=out)
    stats.sort_stats("tottime").print_stats(count)
    stats.sort_stats("cumulative").print_stats(count)
    return out.getvalue()


@contextmanager
def worker_fleet(count: int, queue: str, logs: Path) -> Iterator[None]:
    from redis import Redis
    from rq import Queue, Worker

    from bench.processes import WorkerFleet, wait_for

    env = {**os.environ, "REDIS_URL": REDIS_URL, "GAITLAB_QUEUE": queue, "PYTHONPATH": str(ROOT)}
    fleet = WorkerFleet(env, logs)
    fleet.start(count)
    connection = Redis.from_url(REDIS_URL)
    try:
        wait_for(
            lambda: len(Worker.all(queue=Queue(queue, connection=connection))) >= count,
            30 + 10 * count,
            "workers to register",
            every=0.5,
        )
        yield
    finally:
        fleet.stop()
        connection.close()


def steady(drive: Drive) -> float:
    """CPU per evaluation after the first generation (start-up, first imports and
    statement compilation are in it), the figure a long run converges to."""
    later = drive.generation_cpu[1:]
    return per_evaluation(sum(t for t, _ in later), sum(n for _, n in later))


# The targets after the first generation: coordinator CPU per evaluation (ms) by database,
# and bytes per evaluation as written on both.
CPU_TARGETS = {"SQLite": 0.20, "PostgreSQL": 0.25}
BYTES_TARGET = 600


def report(drive: Drive, episode: float) -> list[str]:
    n = drive.evaluations
    cpu_target = CPU_TARGETS["SQLite" if drive.label == "SQLite" else "PostgreSQL"]
    c = steady(drive) if len(drive.generation_cpu) > 1 else per_evaluation(drive.cpu, n)
    per_generation = ", ".join(
        f"{per_evaluation(t, k) * 1000:.3f}" for t, k in drive.generation_cpu
    )
    lines = [
        f"{drive.label}: run {drive.status}, {drive.generations} generations, {n} evaluations "
        f"({drive.cache_hits} from the cache), {drive.wall:.1f} s",
        f"  coordinator CPU        {drive.cpu:7.2f} s = {per_evaluation(drive.cpu, n) * 1000:.3f}"
        " ms per evaluation over the run"
        + (" (under cProfile)" if drive.profile else "")
        + f", {drive.system / drive.cpu * 100:.0f} % of it in the kernel; the engine alone "
        f"{per_evaluation(drive.engine_cpu, n) * 1000:.3f} ms",
        f"    by generation, ms per evaluation: {per_generation}; after the first: "
        f"{c * 1000:.3f} (target <= {cpu_target:.2f})",
        f"  throughput             {n / drive.wall:7.1f} evaluations/s through Redis and RQ; "
        f"{drive.polls.count} polls ({per_evaluation(drive.polls.count, n - drive.cache_hits):.2f}"
        f" per evaluation sent), {per_evaluation(drive.polls.cpu, drive.polls.count) * 1000:.2f}"
        f" ms of CPU each; {drive.polls.writes} result writes, "
        f"{per_evaluation(drive.polls.write_cpu, drive.polls.writes) * 1000:.2f} ms each",
        f"  database               {per_evaluation(drive.grown, n):7.0f} bytes per evaluation"
        + (
            ""
            if drive.live is None
            else f" as written, {per_evaluation(drive.live, n):.0f} after VACUUM FULL"
        )
        + f" (target <= {BYTES_TARGET} as written)",
    ]
    if drive.packing:
        lines.append(drive.packing)
    gcs = drive.collections
    lines.append(
        f"  garbage collection     {per_evaluation(gcs.cpu, n) * 1000:7.3f} ms per evaluation "
        f"(within the CPU above): {gcs.counts[0]} young, {gcs.counts[1]} middle and "
        f"{gcs.counts[2]} full collections, thresholds {gcs.threshold or gc.get_threshold()}"
    )
    if drive.ledger.cpu:
        lines.append("    CPU by part over the run:")
        lines.extend(f"      {line}" for line in drive.ledger.lines(n, drive.cpu))
    if drive.tables:
        parts = sorted(drive.tables.items(), key=lambda kv: -kv[1])
        lines.append(
            "    by table: "
            + ", ".join(f"{t} {per_evaluation(b, n):.0f}" for t, b in parts if b > 0)
        )
    if not drive.profile:
        # Polls and result writes come at a fixed pace (GAITLAB_POLL_SECONDS), so a fleet
        # faster than this machine's shares each among more evaluations: without them is
        # the bound a large fleet tends to.
        floor = c - per_evaluation(drive.polls.cpu + drive.polls.write_cpu, n)
        for label, value in (("as measured", c), ("polling amortised away", floor)):
            shares = ", ".join(
                f"{w}: {coordinator_share(value, episode, w) * 100:.1f} %" for w in FLEETS
            )
            lines.append(
                f"  predicted share of a generation ({label}, c = {value * 1000:.3f} ms, "
                f"t = {episode:.3f} s): {shares}; saturation at "
                f"{saturation(value, episode):.0f} workers"
            )
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__.splitlines()[0],
        epilog=__doc__.split("\n\n", 1)[1],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--generations", type=int, default=6, help="EA-f generations (6)")
    parser.add_argument("--workers", type=int, default=16, help="RQ worker processes (16)")
    parser.add_argument("--batch-size", type=int, default=None, help="dispatch.batch_size")
    parser.add_argument("--no-postgres", action="store_true", help="SQLite only")
    parser.add_argument(
        "--no-vacuum",
        action="store_true",
        help="skip the PostgreSQL drive with a VACUUM after every generation",
    )
    parser.add_argument("--profile", type=int, default=0, metavar="N", help="cProfile top N")
    parser.add_argument(
        "--profile-out", type=Path, default=None, metavar="FILE", help="and its pstats file"
    )
    parser.add_argument(
        "--episode-seconds", type=float, default=None, help="a worker's s per evaluation"
    )
    parser.add_argument(
        "--cpython-gc",
        action="store_true",
        help="drive with CPython's collector thresholds (the coordinator's before "
        "scheduler.collector), to compare",
    )
    args = parser.parse_args()
    if args.cpython_gc:
        import scheduler.collector

        scheduler.collector.YOUNG_THRESHOLD = 0  # fewer_collections keeps the process's
    config = workload(args.generations, args.batch_size)
    if args.episode_seconds is None:
        from bench.evolution import episode_seconds

        episode, source = episode_seconds()
    else:
        episode, source = args.episode_seconds, "given by --episode-seconds"
    queue = f"gaitlab-scale-{uuid.uuid4().hex[:8]}"
    load = os.getloadavg()
    print(
        f"{datetime.date.today()} on {os.cpu_count()} cores, load average "
        f"{load[0]:.2f} {load[1]:.2f} {load[2]:.2f}; episode cost {episode:.3f} s ({source})"
    )
    print(
        f"workload: crab-walk 500 x 40, {args.generations} generations, sim.duration 0.05, "
        f"batch size {config.dispatch.batch_size}, {args.workers} RQ workers"
    )
    drives: list[Drive] = []
    with tempfile.TemporaryDirectory(prefix="gaitlab-scale-") as folder:
        tmp = Path(folder)
        with worker_fleet(args.workers, queue, tmp):
            from db.migrate import upgrade

            path = tmp / "scale.db"
            url = f"sqlite:///{path}"
            upgrade(url)
            empty: dict[str, int] = {}

            def measure_empty() -> None:
                empty["size"], empty_tables = sqlite_bytes(path)
                empty.update({f"t:{k}": v for k, v in empty_tables.items()})

            drive = drive_once(
                "SQLite",
                url,
                config,
                queue,
                tmp,
                profile=args.profile,
                profile_out=args.profile_out,
                before=measure_empty,
            )
            size, tables = sqlite_bytes(path)
            drive.grown = size - empty["size"]
            drive.tables = {t: b - empty.get(f"t:{t}", 0) for t, b in tables.items()}
            drive.packing = packing_cost(path, drive.evaluations)
            drives.append(drive)
            if not args.no_postgres:
                with throwaway_postgres(POSTGRES_URL) as pg_url:
                    upgrade(pg_url)
                    start: dict[str, int] = {}
                    drive = drive_once(
                        "PostgreSQL",
                        pg_url,
                        config,
                        queue,
                        tmp,
                        before=lambda: start.update(postgres_bytes(pg_url)),
                    )
                    grown = postgres_bytes(pg_url)
                    drive.tables = {t: grown[t] - start.get(t, 0) for t in grown}
                    drive.grown = sum(drive.tables.values())
                    vacuum(pg_url, full=True)
                    drive.live = sum(postgres_bytes(pg_url).values()) - sum(start.values())
                    drives.append(drive)
                if not args.no_postgres and not args.no_vacuum:
                    # What autovacuum (on by default; off on some servers) does for a long
                    # run: the row versions results replace become free space that later
                    # inserts fill. Its CPU is the server's; the drive's wall time has it.
                    with throwaway_postgres(POSTGRES_URL) as pg_url:
                        upgrade(pg_url)
                        start = {}
                        drive = drive_once(
                            "PostgreSQL, VACUUM after every generation",
                            pg_url,
                            config,
                            queue,
                            tmp,
                            before=lambda: start.update(postgres_bytes(pg_url)),
                            between=lambda: vacuum(pg_url),
                        )
                        grown = postgres_bytes(pg_url)
                        drive.tables = {t: grown[t] - start.get(t, 0) for t in grown}
                        drive.grown = sum(drive.tables.values())
                        drives.append(drive)
    for drive in drives:
        print("\n".join(report(drive, episode)))
        if drive.profile:
            print(drive.profile)
    print(
        "share(W) = c*W / (c*W + t): c coordinator CPU per evaluation, t a worker's seconds "
        "per evaluation, W workers; saturation W* = t / c"
    )


if __name__ == "__main__":
    main()
