"""results.json: the reproduction's measured results, part by part, and the format it had
before parts (read and upgraded, never written)."""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from body.exceptions import GaitlabError
from gaitlab.app.reproduction.parts import Part, parts, seeds_of, steps
from gaitlab.app.reproduction.plan import SCALES, experiments

__all__ = [
    "FORMAT",
    "RESULTS",
    "ResultsError",
    "all_parts",
    "check_key",
    "load_results",
    "new_results",
    "part_status",
    "sync_budgets",
]

FORMAT = 2  # 1: one reproduction at once, one seed per walk (2026-12 docs/results)
RESULTS = "results.json"


class ResultsError(GaitlabError, ValueError):
    """A results.json that this reproduction cannot add its parts to."""


def new_results(key: Mapping[str, Any], description: str) -> dict[str, Any]:
    """The results of a reproduction no part of which has run yet."""
    return {
        "format": FORMAT,
        "key": dict(key),
        "scale": {"name": key["scale"], "description": description},
        "seeds": seeds_of(int(key["seed"]), int(key["seeds"])),
        "parts": {},
        "experiments": {},
        "baselines": {},
        "sync": {},
        "wall_seconds": 0.0,
    }


def _relative(path: str, out: str) -> str:
    """A figure's path relative to the results folder (format 1 stored it from the cwd)."""
    prefix = out.rstrip("/") + "/"
    return path[len(prefix) :] if path.startswith(prefix) else path


def _upgrade(old: Mapping[str, Any]) -> dict[str, Any]:
    """Format 1 (one reproduction, one seed per walk, sync over seeds) as format 2."""
    from gaitlab.app.reproduction.parts import estimate

    scale = SCALES[old["scale"]["name"]]
    sync = old.get("sync") or None
    seeds = list(sync["seeds"]) if sync else [1]
    out_dir = str(old.get("out", "docs/results"))
    key = {"scale": scale.name, "seed": seeds[0], "seeds": len(seeds)}
    results = new_results(key, old["scale"]["description"])
    part_of = {e.key: e.part for e in experiments(scale)}
    for name, record in old["runs"].items():
        record = dict(record)
        if record.get("figures") is not None:
            record["figures"] = [_relative(f, out_dir) for f in record["figures"]]
        results["experiments"][name] = {
            "title": record.get("title"),
            "part": part_of.get(name, ""),
            "runs": [record],
        }
    for task, methods in old.get("baselines", {}).items():
        upgraded: dict[str, Any] = {}
        for method, outcome in methods.items():
            upgraded[method] = outcome if method.startswith("reference") else [outcome]
        results["baselines"][task] = upgraded
    if sync:
        budgets = sorted({n for ns in (sync.get("evaluations") or {}).values() for n in ns})
        budget = budgets[0] if budgets else scale.syncs[0].budget
        results["sync"][str(budget)] = {
            **{k: v for k, v in sync.items() if k not in ("gaps", "evaluations")},
            "budget": budget,
            "program_run": (old["runs"].get("crab-walk") or {}).get("run_id"),
            "figure": _relative(sync["figure"], out_dir) if sync.get("figure") else None,
        }
    before = old.get("estimate") or {}
    results["estimate"] = estimate(
        scale,
        len(seeds),
        seeds[0],
        episode_seconds=float(before.get("episode_seconds", 0.5)),
        workers=int(before.get("workers", 2)),
    )
    results["legacy"] = {
        "command": old.get("command"),
        "finished_at": old.get("finished_at"),
        "redrawn_at": old.get("redrawn_at"),
        "wall_seconds": old.get("wall_seconds"),
        "machine": old.get("machine"),
        "estimate": {k: v for k, v in before.items() if k != "rows"},
    }
    for name in ("command", "machine", "database", "band", "block_size", "desk", "duration"):
        if name in old:
            results[name] = old[name]
    results["out"] = out_dir
    results["wall_seconds"] = 0.0  # of parts run under this plan: none yet
    return results


def load_results(path: Path) -> dict[str, Any]:
    """results.json in format 2, whichever format it was written in."""
    data: dict[str, Any] = json.loads(Path(path).read_text())
    if data.get("format") == FORMAT:
        return data
    if "format" in data:
        raise ResultsError(f"{path} has format {data['format']}; this version reads {FORMAT}")
    return _upgrade(data)


def check_key(results: Mapping[str, Any], key: Mapping[str, Any], path: Path) -> None:
    """Parts add to one reproduction: the same scale, first seed and number of seeds."""
    if dict(results["key"]) != dict(key):
        raise ResultsError(
            f"{path} holds a reproduction with {results['key']}, not {dict(key)}: rerun with "
            "its --scale, --seed and --seeds, or use another --out"
        )


def _present(results: Mapping[str, Any], part: Part, step_key: str, method: str) -> int:
    """How many records of a step kind are in the results (format 1 leftovers included)."""
    if part.kind == "runs":
        return len((results["experiments"].get(step_key) or {}).get("runs") or [])
    if part.kind == "baselines":
        found = (results["baselines"].get(step_key) or {}).get(method)
        if found is None:
            return 0
        return len(found) if isinstance(found, list) else 1
    assert part.sync is not None
    sync = results["sync"].get(str(part.sync.budget)) or {}
    return len((sync.get("runs") or {}).get(step_key) or [])


def part_status(results: Mapping[str, Any], part: Part) -> dict[str, Any]:
    """Whether `part` is done: {"done", "steps" (planned), "present" (records found)}."""
    scale = SCALES[results["scale"]["name"]]
    planned = steps(scale, part, results["seeds"])
    kinds: dict[tuple[str, str], int] = {}
    for step in planned:
        kinds[(step.key, step.method)] = kinds.get((step.key, step.method), 0) + 1
    present = sum(min(_present(results, part, k, m), n) for (k, m), n in kinds.items())
    return {
        "done": part.name in results["parts"],
        "steps": len(planned),
        "present": present,
    }


def sync_budgets(results: Mapping[str, Any]) -> list[int]:
    """The sync budgets of the plan, then any others in the results (a format-1 leftover)."""
    planned = [s.budget for s in SCALES[results["scale"]["name"]].syncs]
    return planned + sorted(int(b) for b in results["sync"] if int(b) not in planned)


def all_parts(results: Mapping[str, Any]) -> Sequence[Part]:
    """The parts of the results' scale, in plan order."""
    return parts(SCALES[results["scale"]["name"]])
