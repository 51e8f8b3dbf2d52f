"""Shared helpers of the evolution tests: small configs and a cheap deterministic evaluator."""

from __future__ import annotations

import json
import zlib
from collections.abc import Callable, Iterable
from typing import Any

from evolution.config import EvolutionConfig
from evolution.engine import Coevolution
from evolution.records import GenerationReport, PairRequest


def hash_fitness(request: PairRequest) -> float:
    """A pure function of the pair (never of the id), like a deterministic simulator."""
    body = json.dumps([request.programs, request.reversed, request.phases]).encode()
    return (zlib.crc32(body) % 100_000) / 1000.0


def small_config(**overrides: Any) -> EvolutionConfig:
    data: dict[str, Any] = {
        "generations": 8,
        "programs": {"population": 20, "init_max_depth": 4},
        "sync": {
            "population": 6,
            "start_generation": 2,
            "breed_every": 1,
            "offspring": 4,
            "steady_batch": 2,
            "random_partners": 2,
        },
        "coevolution": {"relink_every": 3, "relink_candidates": 2},
    }
    for key, value in overrides.items():
        section, _, field = key.partition("__")
        if field:
            data.setdefault(section, {})[field] = value
        else:
            data[section] = value
    return EvolutionConfig.model_validate(data)


def drive(
    engine: Coevolution,
    evaluate: Callable[[PairRequest], float] = hash_fitness,
    *,
    order: Callable[[list[str]], Iterable[str]] = lambda ids: ids,
    rounds: int | None = None,
) -> list[GenerationReport]:
    """Ask/tell until finished (or for `rounds` rounds); returns the reports."""
    reports: list[GenerationReport] = []
    done = 0
    while not engine.finished and (rounds is None or done < rounds):
        requests = {r.id: r for r in engine.ask()}
        told = {rid: evaluate(requests[rid]) for rid in order(list(requests))}
        report = engine.tell(told)
        done += 1
        if report is not None:
            reports.append(report)
    return reports
