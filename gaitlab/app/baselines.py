"""Baselines for a gaitlab run, on the same evaluation path and the same fitness.

- `random_search`: random EA-f individuals (ramped half-and-half, as the engine draws its
  initial population) each with a random EA-s individual (the engine's codec), evaluated
  by `worker.jobs.evaluate_batch`, the fleet's job function;
- `cma_search`: CMA-ES (the `cma` package) over a bounded SineGait-like parameterisation,
  per active joint amplitude, offset and phase, plus one shared period, evaluated by
  `worker.baseline.evaluate_sine_batch`;
- `reference`: the hand-written gait of `sim.reference`, evaluated once.

Every evaluation goes through a `dispatch.backends.LocalDispatcher` process pool, so the
baselines use the cores as the fleet does. Each returns a `BaselineResult`: the best
fitness (lower is better), that evaluation's measurements, and the evaluations used.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from core.config import ExperimentConfig
from core.records import BatchResult, EvaluationResult, EvaluationSetup
from dispatch.backends import Dispatcher, LocalDispatcher
from dispatch.functions import EVALUATE_BATCH, EVALUATE_SINE_BATCH
from evolution.records import Pair

__all__ = [
    "BASELINES",
    "SINE_BOUNDS",
    "SINE_JOB_FUNCTION",
    "BaselineResult",
    "cma_search",
    "decode_sine",
    "evaluate_items",
    "random_items",
    "random_search",
    "reference",
    "run_baseline",
]

SINE_JOB_FUNCTION = EVALUATE_SINE_BATCH

# Physical bounds of one joint's (amplitude, offset, phase) and of the shared period (s).
SINE_BOUNDS: dict[str, tuple[float, float]] = {
    "amplitude": (0.0, math.pi / 2),
    "offset": (-math.pi / 2, math.pi / 2),
    "phase": (0.0, 2 * math.pi),
    "period": (0.25, 2.0),
}


@dataclass
class BaselineResult:
    """The outcome of one baseline on one task."""

    method: str
    task: str
    seed: int
    evaluations: int
    best_fitness: float
    measurements: dict[str, Any]
    best: dict[str, Any]  # the best candidate: programs + sync, or sine parameters
    curve: list[float] = field(default_factory=list)  # best-so-far after each evaluation
    seconds: float = 0.0

    def to_dict(self, *, trajectory: bool = False) -> dict[str, Any]:
        measurements = dict(self.measurements)
        if not trajectory:
            measurements.pop("trajectory", None)
            measurements.pop("tip_trajectory", None)
        return {
            "method": self.method,
            "task": self.task,
            "seed": self.seed,
            "evaluations": self.evaluations,
            "best_fitness": self.best_fitness,
            "distance": measurements.get("distance"),
            "measurements": measurements,
            "best": self.best,
            "curve": list(self.curve),
            "seconds": self.seconds,
        }


def _pool(config: ExperimentConfig, job_function: str, workers: int) -> LocalDispatcher:
    return LocalDispatcher(
        workers, max_attempts=config.dispatch.max_attempts, job_function=job_function
    )


def evaluate_items(
    dispatcher: Dispatcher,
    setup: EvaluationSetup,
    items: Sequence[dict[str, Any]],
    *,
    batch_size: int,
    tag: str = "baseline",
) -> dict[str, EvaluationResult]:
    """Submit `items` in batches, wait for all of them; results by item id."""
    payload = setup.to_payload()
    for start in range(0, len(items), batch_size):
        chunk = list(items[start : start + batch_size])
        dispatcher.submit(f"{tag}:{start}", {"setup": payload, "items": chunk})
    results: dict[str, EvaluationResult] = {}
    while dispatcher.pending():
        for outcome in dispatcher.collect(timeout=1.0):
            if outcome.kind != "finished" or outcome.result is None:
                raise RuntimeError(f"baseline job {outcome.job_id} {outcome.kind}: {outcome.error}")
            results.update(BatchResult.from_payload(outcome.result).by_id())
    missing = [str(item["id"]) for item in items if str(item["id"]) not in results]
    if missing:
        raise RuntimeError(f"baseline evaluations without a result: {missing[:5]}")
    return results


class _Tracker:
    """Best-so-far over evaluations taken in a fixed order."""

    def __init__(self) -> None:
        self.best_fitness = math.inf
        self.best_result: EvaluationResult | None = None
        self.best_candidate: dict[str, Any] = {}
        self.curve: list[float] = []

    def add(self, candidate: dict[str, Any], result: EvaluationResult) -> None:
        fitness = result.fitness
        if fitness < self.best_fitness:
            self.best_fitness = fitness
            self.best_result = result
            self.best_candidate = candidate
        self.curve.append(self.best_fitness)


def _finish(
    method: str, config: ExperimentConfig, seed: int, tracker: _Tracker, started: float
) -> BaselineResult:
    best = tracker.best_result
    measurements = {} if best is None else best.cached_result()
    return BaselineResult(
        method=method,
        task=config.task_name,
        seed=seed,
        evaluations=len(tracker.curve),
        best_fitness=tracker.best_fitness,
        measurements=measurements,
        best=tracker.best_candidate,
        curve=tracker.curve,
        seconds=time.perf_counter() - started,
    )


def random_items(config: ExperimentConfig, evaluations: int, seed: int) -> list[dict[str, Any]]:
    """`evaluations` pair payloads: random EA-f individuals (ramped half-and-half, the
    engine's generation 0) each with a random EA-s individual from the engine's codec."""
    from evolution.functions import get_function_set
    from evolution.lisp import format_tree
    from evolution.operators import random_program

    p, s = config.evolution.programs, config.evolution.sync
    rng = np.random.default_rng(seed)
    fs, erc = get_function_set(p.function_set), (p.erc_low, p.erc_high)
    codec = s.codec()
    items: list[dict[str, Any]] = []
    for index in range(evaluations):
        trees = random_program(rng, fs, p.segments, p.init_min_depth, p.init_max_depth, erc)
        # without EA-s, as the engine's one-leg set-up: the identity (legs forward, phase 0)
        reversed_, phases = codec.decode(codec.random(rng) if s.enabled else codec.identity())
        pair = Pair(
            tuple(format_tree(t) for t in trees),
            p.function_set,
            tuple(bool(v) for v in reversed_),
            tuple(float(v) for v in phases),
        )
        items.append({"id": f"random.{index:06d}", **pair.to_payload()})
    return items


def random_search(
    config: ExperimentConfig,
    evaluations: int,
    seed: int,
    *,
    dispatcher: Dispatcher | None = None,
    workers: int = 0,
) -> BaselineResult:
    """`evaluations` random pairs (`random_items`) on the fleet's job function, best kept."""
    started = time.perf_counter()
    items = random_items(config, evaluations, seed)
    own = dispatcher is None
    pool = dispatcher or _pool(config, EVALUATE_BATCH, workers)
    try:
        results = evaluate_items(
            pool,
            EvaluationSetup.from_config(config),
            items,
            batch_size=config.dispatch.batch_size,
            tag=f"random-{seed}",
        )
    finally:
        if own:
            pool.close()
    tracker = _Tracker()
    for item in items:
        tracker.add(Pair.from_payload(item).to_payload(), results[item["id"]])
    return _finish("random", config, seed, tracker, started)


def decode_sine(unit: Sequence[float]) -> list[float]:
    """A point of [0, 1]^n (CMA-ES's search space) → physical sine-gait parameters."""
    values = np.clip(np.asarray(unit, dtype=np.float64), 0.0, 1.0)
    out: list[float] = []
    names = ("amplitude", "offset", "phase")
    for index, value in enumerate(values[:-1]):
        low, high = SINE_BOUNDS[names[index % 3]]
        out.append(low + float(value) * (high - low))
    low, high = SINE_BOUNDS["period"]
    out.append(low + float(values[-1]) * (high - low))
    return out


def cma_search(
    config: ExperimentConfig,
    evaluations: int,
    seed: int,
    *,
    dispatcher: Dispatcher | None = None,
    workers: int = 0,
    sigma0: float = 0.25,
    popsize: int | None = None,
) -> BaselineResult:
    """CMA-ES over the bounded sine parameterisation; exactly `evaluations` episodes."""
    import cma

    from sim.sinegait import sine_parameter_count

    started = time.perf_counter()
    dims = sine_parameter_count(config.task.active_legs)
    rng = np.random.default_rng(seed)
    x0 = rng.uniform(0.3, 0.7, size=dims)
    options: dict[str, Any] = {
        "bounds": [0.0, 1.0],
        "seed": int(seed) % (2**31 - 2) + 1,  # cma treats 0 as "seed from the clock"
        "verbose": -9,
        "maxfevals": evaluations,
    }
    if popsize:
        options["popsize"] = popsize
    es = cma.CMAEvolutionStrategy(list(x0), sigma0, options)
    own = dispatcher is None
    pool = dispatcher or _pool(config, SINE_JOB_FUNCTION, workers)
    setup = EvaluationSetup.from_config(config)
    tracker = _Tracker()
    generation = 0
    try:
        while len(tracker.curve) < evaluations:
            solutions = es.ask()
            room = evaluations - len(tracker.curve)
            batch = solutions[:room]
            items: list[dict[str, Any]] = [
                {"id": f"cma.{generation:05d}.{i:03d}", "params": decode_sine(x)}
                for i, x in enumerate(batch)
            ]
            results = evaluate_items(
                pool,
                setup,
                items,
                batch_size=config.dispatch.batch_size,
                tag=f"cma-{seed}-{generation}",
            )
            fitness = []
            for item in items:
                result = results[item["id"]]
                tracker.add({"params": item["params"]}, result)
                fitness.append(result.fitness)
            if len(batch) == len(solutions):
                es.tell(solutions, fitness)
            generation += 1
    finally:
        if own:
            pool.close()
    out = _finish("cma", config, seed, tracker, started)
    out.best["dims"] = dims
    out.best["generations"] = generation
    return out


def reference(
    config: ExperimentConfig,
    evaluations: int = 1,
    seed: int = 0,
    *,
    dispatcher: Dispatcher | None = None,
    workers: int = 1,
) -> BaselineResult:
    """The hand-written reference gait of the task's creature, evaluated once."""
    started = time.perf_counter()
    kind = config.robot.kind
    own = dispatcher is None
    pool = dispatcher or _pool(config, SINE_JOB_FUNCTION, workers)
    try:
        item = {"id": "reference", "reference": kind}
        setup = EvaluationSetup.from_config(config)
        results = evaluate_items(pool, setup, [item], batch_size=1, tag="ref")
    finally:
        if own:
            pool.close()
    tracker = _Tracker()
    tracker.add({"reference": kind}, results["reference"])
    return _finish("reference", config, seed, tracker, started)


BASELINES: dict[str, Callable[..., BaselineResult]] = {
    "random": random_search,
    "cma": cma_search,
    "reference": reference,
}

JOB_FUNCTIONS = {"random": EVALUATE_BATCH, "cma": SINE_JOB_FUNCTION, "reference": SINE_JOB_FUNCTION}


def run_baseline(
    method: str,
    config: ExperimentConfig,
    evaluations: int,
    seed: int,
    *,
    dispatcher: Dispatcher | None = None,
    workers: int = 0,
) -> BaselineResult:
    """One baseline by name ("random", "cma", "reference")."""
    try:
        function = BASELINES[method]
    except KeyError:
        raise ValueError(f"unknown baseline {method!r}; known: {', '.join(BASELINES)}") from None
    return function(config, evaluations, seed, dispatcher=dispatcher, workers=workers)
