"""Fleet sizing: a discrete-event model (bench/fleetsim.py) of a run's wall time on W
workers from measured costs, checked against measured runs, then the thesis's run predicted.

Run: .venv/bin/python bench/fleetmodel.py [--measure FILE] [--predict FILE] [--seeds 5]
                                          [--cases 1x10,2x10,16x0.05] [--episode-mean S]
                                          [--runs 1,2,4,...]

`--measure FILE` drives each validation case through the real coordinator (bench/scale.py's
drive_once: SQLite, RQ, `gaitlab worker` processes on a private queue) twice in this
process, back to back on the same fleet: a calibration drive (fewer generations) gives the
model its inputs, then the validation drive is timed; both go to FILE as JSON.
The cases: `1x10` and `2x10`, 1 and 2 workers with 10-s episodes on the demo preset cut
to 5 generations (calibration: 3); `16x0.05`, 16 workers with 0.05-s episodes on
bench/scale.py's workload, 4 generations (calibration: 3). `--predict FILE` (the default
after `--measure`) reads them and prints the validation table and the predictions.

The model's inputs, from the calibration drive:
- the coordinator's seconds around each round (timed inside the real calls, wall and CPU):
  before the jobs go out (engine.ask, the cache's read and the ask's rows, the submit) and
  after the last result (engine.tell), each fitted as a + b·(requests asked); per poll (the
  read of Redis, the write of what it brought, the rest of the loop's turn) as
  a + b·(jobs it reported); per generation's commit, the mean;
- a worker's seconds: each evaluation's own (the job's per-item figure the database keeps),
  each job's around them and the worker's turn between two jobs (RQ's timestamps of each
  job, as bench/fleet.py reads them), drawn at random with their measured spread;
- the poll interval (GAITLAB_POLL_SECONDS, the settings' default) and dispatch.batch_size.
The rounds and their sizes come from driving evolution.engine.Coevolution with made-up
fitness: a function of the pair's cache key, so a pair asked again gets its fitness again
and cache hits (core.keys) and repeats within an ask fall where the engine's asks put them.
The validation uses the coordinator's wall seconds (the machine is shared: its CPU time
undercounts what a loaded core takes); the full-scale prediction its CPU seconds from the
16-worker calibration, and 10-s episodes as the 1-worker calibration measured them.
`--runs N,...`: then the thesis's run N times at once on each fleet (fleetsim.simulate_many:
every run its own coordinator, one FIFO queue), the share of the ideal of each N, up to the
first N that reaches 0.92; this part is a prediction from the same inputs, not validated
against a measured drive of several runs.
"""

from __future__ import annotations

import argparse
import datetime
import itertools
import json
import os
import subprocess
import sys
import tempfile
import time
import uuid
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.fleetsim import (  # noqa: E402
    Costs,
    Fleet,
    Linear,
    Round,
    Simulation,
    simulate,
    simulate_many,
)
from core.config import ExperimentConfig  # noqa: E402
from core.presets import build_preset  # noqa: E402

__all__ = ["costs_from", "fleet_from", "made_up_fitness", "replay_rounds"]

FLEETS = (64, 256, 1024)
GOAL = 0.92  # the share of the ideal that --runs looks for
SHRUNK_DEMO = {"generations": 5, "seed": 2026}  # 10-s episodes (sim.duration's default)


def case_configs(case: str) -> tuple[int, ExperimentConfig, ExperimentConfig]:
    """A case `WxE`: its workers, calibration config and validation config."""
    workers, episode = case.split("x")
    if float(episode) == 10:
        calibration = build_preset("demo", {**SHRUNK_DEMO, "generations": 3})
        return int(workers), calibration, build_preset("demo", SHRUNK_DEMO)
    from bench.scale import workload

    return int(workers), workload(3), workload(4)


# -- the rounds, as the engine asks them ----------------------------------------------------
def made_up_fitness(key: str) -> float:
    """A fitness that is a function of the pair (its cache key), as the physics' is."""
    return int(key[:12], 16) % 1_000_000 / 1e5


def replay_rounds(config: ExperimentConfig, draws: bool = False) -> list[Round]:
    """Every ask of the run, with the evaluations the fleet gets (new cache keys only).
    The engine is told made_up_fitness, or with `draws` a fresh draw for every request
    (count_evaluations' fitness): then a copy of a pair does not inherit its original's
    luck, the engine breeds fewer copies, and fewer pairs come again."""
    from core.keys import cache_key
    from core.records import EvaluationSetup
    from evolution.engine import Coevolution

    setup_hash = EvaluationSetup.from_config(config).digest()
    engine = Coevolution(config.evolution, config.seed)
    seen: dict[str, float] = {}
    rng = np.random.default_rng(0)
    rounds = []
    while not engine.finished:
        requests = engine.ask()
        if not requests:
            break
        keys = {r.id: cache_key(setup_hash, r.to_payload()) for r in requests}
        new = {k for k in keys.values() if k not in seen}
        seen.update((k, made_up_fitness(k)) for k in new)
        if draws:
            report = engine.tell({r.id: float(rng.uniform(0, 10)) for r in requests})
        else:
            report = engine.tell({r.id: seen[keys[r.id]] for r in requests})
        kind = requests[0].id.split(".")[1]
        rounds.append(Round(kind, len(requests), len(new), report is not None))
    return rounds


# -- measuring a drive ----------------------------------------------------------------------
class Recorder:
    """Times (wall and CPU) of the coordinator's calls during a drive, as events."""

    def __init__(self) -> None:
        self.events: list[tuple[str, str, float, float, int]] = []  # name, edge, wall, cpu, n

    def mark(self, name: str, edge: str, n: int = 0) -> None:
        self.events.append((name, edge, time.perf_counter(), time.process_time(), n))

    def wrap(self, name: str, method: Callable[..., Any], size: Callable[..., int]) -> Any:
        def timed(*args: Any, **kwargs: Any) -> Any:
            self.mark(name, "in", size(*args, **kwargs))
            value = method(*args, **kwargs)
            self.mark(name, "out", len(value) if isinstance(value, list) else 0)
            return value

        return timed


@contextmanager
def recording(recorder: Recorder) -> Iterator[None]:
    from dispatch.backends import RQDispatcher
    from evolution.engine import Coevolution
    from scheduler.coordinator import Coordinator

    none: Callable[..., int] = lambda *a, **k: 0  # noqa: E731
    asked: Callable[..., int] = lambda self, fitness: len(fitness)  # noqa: E731
    patches = [
        (Coevolution, "ask", none),
        (Coevolution, "tell", asked),
        (Coordinator, "_evaluate", lambda self, ctx, engine, requests, tally: len(requests)),
        (Coordinator, "_commit", none),
        (RQDispatcher, "submit_many", lambda self, jobs: len(jobs)),
        (RQDispatcher, "collect", none),
        (RQDispatcher, "_collect", none),
    ]
    saved = [(cls, name, getattr(cls, name)) for cls, name, _ in patches]
    for cls, name, size in patches:
        setattr(cls, name, recorder.wrap(f"{cls.__name__}.{name}", getattr(cls, name), size))
    try:
        yield
    finally:
        for cls, name, method in saved:
            setattr(cls, name, method)


def parts(events: list[tuple[str, str, float, float, int]], clock: int) -> dict[str, list]:
    """(n, seconds) points of each part from a drive's events; clock 2 wall, 3 CPU."""
    out: dict[str, list] = {"ask": [], "tell": [], "poll": [], "commit": []}
    opened: dict[str, tuple[str, str, float, float, int]] = {}
    ask, submit, inner = 0.0, None, 0.0
    collects: list[tuple[float, float, float, int]] = []  # in, inner start, out, outcomes
    for event in events:
        name, edge, at = event[0], event[1], event[clock]
        if edge == "in":
            opened[name] = event
            if name == "Coordinator._evaluate":
                submit, collects = None, []
            continue
        begin = opened.pop(name)
        start, given, returned = begin[clock], begin[4], event[4]
        inside = "Coordinator._evaluate" in opened
        if name == "Coevolution.ask":
            ask = at - start
        elif name == "Coevolution.tell":
            out["tell"].append((given, at - start))
        elif name == "RQDispatcher.submit_many" and inside and submit is None:
            submit = at
        elif name == "RQDispatcher._collect":
            inner = start
        elif name == "RQDispatcher.collect" and inside:
            collects.append((start, inner, at, returned))
        elif name == "Coordinator._commit":
            out["commit"].append((0, at - start))
        elif name == "Coordinator._evaluate":
            submitted = submit if submit is not None else at
            out["ask"].append((given, ask + submitted - start))
            ends = [c[0] for c in collects[1:]] + [at]
            for (_, begun, _, k), nxt in zip(collects, ends, strict=True):
                out["poll"].append((k, nxt - begun))
    return out


def costs_from(points: dict[str, list], config: ExperimentConfig, poll_seconds: float) -> Costs:
    """The model's coordinator from a drive's (n, seconds) points."""
    commits = [s for _, s in points["commit"]]
    return Costs(
        ask=Linear.fit(points["ask"]),
        tell=Linear.fit(points["tell"]),
        poll=Linear.fit(points["poll"]),
        commit=float(np.mean(commits)) if commits else 0.0,
        poll_seconds=poll_seconds,
        batch_size=config.dispatch.batch_size,
    )


def fleet_from(sample: dict[str, Any], workers: int, by_kind: bool = True) -> Fleet:
    """The model's workers from a drive's sample; `by_kind`, its episodes by round kind
    (where the drive measured them) rather than all together."""
    kinds = sample.get("by_kind", {}) if by_kind else {}
    return Fleet(workers, sample["episodes"], sample["overheads"], sample["gaps"], kinds)


def worker_sample(url: str, jobs: list[dict[str, Any]]) -> dict[str, Any]:
    """Each evaluation's seconds (the database's), each job's own around them, and each
    worker's turns between two jobs it could have taken at once (under 1 s)."""
    from sqlalchemy import select

    from db.models import Evaluation
    from gaitlab.wiring.database import open_database

    sessions = open_database(url)
    by_kind: dict[str, list[float]] = {}
    with sessions.begin() as session:
        for request_id, seconds in session.execute(
            select(Evaluation.request_id, Evaluation.seconds).where(
                Evaluation.cached.is_(False), Evaluation.seconds.is_not(None)
            )
        ):
            by_kind.setdefault(str(request_id).split(".")[1], []).append(float(seconds))
    episodes = [s for kind in sorted(by_kind) for s in by_kind[kind]]
    sessions.kw["bind"].dispose()
    overheads = [(j["ended"] - j["started"]).total_seconds() - j["items"] for j in jobs]
    gaps: list[float] = []
    by_worker: dict[str, list[dict[str, Any]]] = {}
    for job in jobs:
        by_worker.setdefault(str(job["worker"]), []).append(job)
    for own in by_worker.values():
        own.sort(key=lambda j: j["started"])
        for before, after in zip(own, own[1:], strict=False):
            # From the later of the last job's end and the next one's enqueue: a worker
            # waiting for the next ask is the round's doing, not the worker's turn.
            gap = (after["started"] - max(before["ended"], after["enqueued"])).total_seconds()
            if 0 <= gap < 1.0:
                gaps.append(gap)
    return {"episodes": episodes, "overheads": overheads, "gaps": gaps, "by_kind": by_kind}


def measured_drive(label: str, config: ExperimentConfig, queue: str, tmp: Path) -> dict[str, Any]:
    """One drive into a fresh SQLite file, recorded: its wall time, parts and sample."""
    from bench.fleet import job_times
    from bench.scale import REDIS_URL, drive_once
    from db.migrate import upgrade

    url = f"sqlite:///{tmp / f'{label}-{uuid.uuid4().hex[:6]}.db'}"
    upgrade(url)
    recorder = Recorder()
    begun = datetime.datetime.now(datetime.UTC)
    with recording(recorder):
        drive = drive_once(label, url, config, queue, tmp)
    ended = datetime.datetime.now(datetime.UTC)
    jobs = [j for j in job_times(REDIS_URL, queue) if begun <= j["enqueued"] <= ended]
    return {
        "label": label,
        "status": drive.status,
        "wall": drive.wall,
        "evaluations": drive.evaluations,
        "cache_hits": drive.cache_hits,
        "wall_parts": parts(recorder.events, 2),
        "cpu_parts": parts(recorder.events, 3),
        "sample": worker_sample(url, jobs),
        "jobs": len(jobs),
    }


def uptime() -> str:
    return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()


def measure(cases: list[str], path: Path) -> None:
    from bench.scale import worker_fleet

    # Cases measured before stay, so one can be measured again alone (--cases).
    record: dict[str, Any] = json.loads(path.read_text()) if path.exists() else {}
    record["date"] = datetime.datetime.now(datetime.UTC).isoformat()
    record["commit"] = subprocess.run(
        ["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True, text=True
    ).stdout.strip()
    record["machine"] = os.uname().nodename
    for case in cases:
        workers, calibration, validation = case_configs(case)
        queue = f"gaitlab-fleetmodel-{uuid.uuid4().hex[:8]}"
        with tempfile.TemporaryDirectory(prefix="gaitlab-fleetmodel-") as folder:
            tmp = Path(folder)
            with worker_fleet(workers, queue, tmp):
                before = uptime()
                print(f"{case}: {before}", flush=True)
                calibrated = measured_drive("calibration", calibration, queue, tmp)
                validated = measured_drive("validation", validation, queue, tmp)
                after = uptime()
                print(f"{case}: measured {validated['wall']:.1f} s; {after}", flush=True)
        record[case] = {"workers": workers, "before": before, "after": after}
        record[case]["date"], record[case]["commit"] = record["date"], record["commit"]
        record[case].update(calibration=calibrated, validation=validated)
        path.write_text(json.dumps(record))


# -- predicting -------------------------------------------------------------------------------
def predicted(
    rounds: list[Round], costs: Costs, fleet: Fleet, seeds: int
) -> tuple[float, Simulation]:
    """The mean wall time over `seeds` draws of the workers' seconds, and the first draw."""
    sims = [simulate(np.random.default_rng(seed), rounds, costs, fleet) for seed in range(seeds)]
    return float(np.mean([s.wall for s in sims])), sims[0]


def full_scale(overrides: dict[str, Any] | None = None) -> ExperimentConfig:
    """The thesis's crab-walk: 500 x 40, 200 generations, EA-s from generation 20 every 2
    with 30 newcomers, relinking every 20 (the preset's and the config's defaults)."""
    return build_preset("crab-walk", {"seed": 2026, **(overrides or {})})


def breakdown(sim: Simulation) -> list[str]:
    total = sim.wall * sim.workers
    lines = [
        f"    {'kind':4s} {'rounds':>6s} {'sent':>7s} {'wall s':>9s} {'busy':>6s} {'coord':>6s}"
        f" {'no job':>6s} {'tail':>6s} {'gaps':>6s} {'read':>6s}  (shares of W x wall)"
    ]
    for kind, p in sorted(sim.parts.items()):
        cells = (p.busy, p.coordinator, p.no_job, p.tail, p.between, p.detection)
        lines.append(
            f"    {kind:4s} {p.rounds:6d} {p.sent:7d} {p.wall:9.0f} "
            + " ".join(f"{c / total * 100:5.1f}%" for c in cells)
        )
    return lines


def side_by_side(
    rounds: list[Round], costs: Costs, sample: dict[str, Any], episode: float, runs: list[int]
) -> None:
    """The thesis's run `runs` times at once on each fleet: the share of the ideal."""
    for workers in FLEETS:
        fleet = fleet_from(sample, workers, by_kind=False)
        cells = []
        for count in runs:
            sim = simulate_many(np.random.default_rng(count), rounds, costs, fleet, count)
            share = sim.ideal(episode) / sim.wall
            cells.append(f"{count} runs {share:.3f} ({sim.wall / 3600:.2f} h)")
            if share >= GOAL:
                break
        print(f"    W {workers:5d}: " + ", ".join(cells))


def predict(
    path: Path, seeds: int, episode_mean: float | None = None, runs: list[int] | None = None
) -> None:
    from core.settings import load_settings

    record = json.loads(path.read_text())
    poll = load_settings().poll_seconds
    print(f"measured {record['date'][:16]} at {record['commit']} on {record['machine']}")
    print(
        f"{'W':>4s} {'episode':>8s} {'measured s':>11s} {'predicted s':>12s} {'error %':>8s}"
        f" {'own in s':>10s} {'error %':>8s}  (own in: from the validation drive's own inputs)"
    )
    rows = []
    for case in [k for k in record if "x" in k]:
        data = record[case]
        workers, _, validation = case_configs(case)
        calibration = data["calibration"]
        costs = costs_from(calibration["wall_parts"], validation, poll)
        fleet = fleet_from(calibration["sample"], workers)
        rounds = replay_rounds(validation)
        wall, _ = predicted(rounds, costs, fleet, seeds)
        measured = data["validation"]["wall"]
        # The validation drive's own inputs: what is left is the model's, not the drift.
        own = predicted(
            rounds,
            costs_from(data["validation"]["wall_parts"], validation, poll),
            fleet_from(data["validation"]["sample"], workers),
            seeds,
        )[0]
        rows.append((case, data, rounds, calibration))
        print(
            f"{workers:4d} {case.split('x')[1] + ' s':>8s} {measured:11.1f} {wall:12.1f} "
            f"{(wall - measured) / measured * 100:+8.1f} {own:10.1f} "
            f"{(own - measured) / measured * 100:+8.1f}"
        )
    for case, data, rounds, calibration in rows:
        v = data["validation"]
        sample = calibration["sample"]
        print(
            f"  {case}: load before {data['before'].split('load average:')[1].strip()}, after "
            f"{data['after'].split('load average:')[1].strip()}; validation {v['evaluations']} "
            f"evaluations, {v['cache_hits']} cache hits (the replay: "
            f"{sum(r.asked - r.sent for r in rounds)}); calibration: episode median "
            f"{np.median(sample['episodes']):.3f} s ({len(sample['episodes'])}), job overhead "
            f"{np.median(sample['overheads']) * 1000:.1f} ms, gap "
            f"{np.median(sample['gaps'] or [0]) * 1000:.1f} ms"
        )
        costs = costs_from(calibration["wall_parts"], case_configs(case)[2], poll)
        print(
            f"    coordinator (wall): ask {costs.ask.fixed * 1000:.1f} ms + "
            f"{costs.ask.each * 1000:.3f} ms/request, tell {costs.tell.fixed * 1000:.1f} + "
            f"{costs.tell.each * 1000:.3f}, poll {costs.poll.fixed * 1000:.1f} + "
            f"{costs.poll.each * 1000:.3f} ms/job, commit {costs.commit * 1000:.0f} ms"
        )
    if "16x0.05" not in record or "1x10" not in record:
        return
    cpu = costs_from(record["16x0.05"]["calibration"]["cpu_parts"], full_scale(), poll)
    sample = dict(record["1x10"]["calibration"]["sample"])
    episode = float(np.mean(sample["episodes"]))
    source = "the 1x10 calibration's"
    if episode_mean is not None:  # the measured spread, around another machine's mean
        sample["episodes"] = [e * episode_mean / episode for e in sample["episodes"]]
        episode, source = episode_mean, "--episode-mean, the 1x10 calibration's spread"
    print(
        f"full scale: crab-walk 500 x 40, 200 generations, EA-s from 20 every 2 (30), relink "
        f"every 20; episode mean {episode:.3f} s ({source}); coordinator CPU "
        f"(16x0.05 calibration): ask {cpu.ask.fixed * 1000:.1f} ms + "
        f"{cpu.ask.each * 1000:.3f} ms/request, tell {cpu.tell.fixed * 1000:.1f} + "
        f"{cpu.tell.each * 1000:.3f}, poll {cpu.poll.fixed * 1000:.1f} + "
        f"{cpu.poll.each * 1000:.3f} ms/job, commit {cpu.commit * 1000:.0f} ms"
    )
    variants: list[tuple[str, dict[str, Any]]] = [("as configured", {})]
    variants += [(f"sync.steady_batch {b}", {"sync.steady_batch": b}) for b in (5, 30)]
    variants += [("sync.model generational", {"sync.model": "generational"})]
    for (label, overrides), draws in itertools.product(variants, (False, True)):
        config = full_scale(overrides)
        rounds = replay_rounds(config, draws)
        sent = sum(r.sent for r in rounds)
        print(
            f"  {label}, fitness {'drawn per request' if draws else 'of the pair'}: "
            f"{len(rounds)} rounds, {sum(r.asked for r in rounds)} asked, {sent} sent"
        )
        for workers in FLEETS:
            fleet = fleet_from(sample, workers, by_kind=False)
            wall, sim = predicted(rounds, cpu, fleet, max(1, seeds // 2))
            ideal = sent * episode / workers
            print(
                f"    W {workers:5d}: {wall / 3600:7.2f} h, ideal {ideal / 3600:7.2f} h, "
                f"share of the ideal {ideal / wall:.3f}"
            )
            print("\n".join(breakdown(sim)))
    if runs:
        rounds = replay_rounds(full_scale(), True)
        print(
            "  several runs at once, as configured, fitness drawn per request: the share of "
            f"the ideal (every run's evaluations x t / W) up to the first at least {GOAL}"
        )
        side_by_side(rounds, cpu, sample, episode, runs)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__.splitlines()[0],
        epilog=__doc__.split("\n\n", 1)[1],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--measure", type=Path, default=None, metavar="FILE")
    parser.add_argument("--predict", type=Path, default=None, metavar="FILE")
    parser.add_argument("--cases", default="1x10,2x10,16x0.05", help="WxE, comma-separated")
    parser.add_argument("--seeds", type=int, default=5, help="draws of the workers' seconds")
    parser.add_argument(
        "--episode-mean",
        type=float,
        default=None,
        metavar="S",
        help="full scale: the 10-s episodes' measured spread scaled to this mean",
    )
    parser.add_argument(
        "--runs",
        default="",
        metavar="N,...",
        help="also the thesis's run N times at once on each fleet (e.g. 1,2,4,8,16,32,64,128)",
    )
    args = parser.parse_args()
    if args.measure is not None:
        measure(args.cases.split(","), args.measure)
    path = args.predict or args.measure
    if path is None:
        parser.error("--measure FILE or --predict FILE")
    runs = [int(n) for n in args.runs.split(",") if n.strip()]
    predict(path, args.seeds, args.episode_mean, runs)


if __name__ == "__main__":
    main()
