"""The measured values the verdicts read out of results.json, by experiment and method."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from gaitlab.app.reproduction.stats import finite

__all__ = ["Values", "baseline", "best", "measure", "missing", "runs", "sync_values"]

Values = list[float | None]


def runs(results: Mapping[str, Any], key: str) -> list[Mapping[str, Any]]:
    return list((results["experiments"].get(key) or {}).get("runs") or [])


def measure(results: Mapping[str, Any], key: str, name: str) -> Values:
    return [(r.get("measures") or {}).get(name) for r in runs(results, key)]


def best(results: Mapping[str, Any], key: str) -> Values:
    return [r.get("best_fitness") for r in runs(results, key)]


def baseline(results: Mapping[str, Any], task: str, method: str, name: str) -> Values:
    found = (results["baselines"].get(task) or {}).get(method) or []
    return [b.get(name) for b in (found if isinstance(found, list) else [found])]


def missing(what: str, values: Sequence[Any]) -> str:
    return "" if finite(values) else f" ({what}: not run yet)"


def sync_values(sync: Mapping[str, Any], model: str, name: str) -> Values:
    return [r.get(name) for r in (sync.get("runs") or {}).get(model) or []]
