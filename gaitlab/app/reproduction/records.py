"""Typed records of a reproduction's results, read from and written to results.json."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

__all__ = ["CurvePoint", "RunRecord", "SyncRunRecord", "Verdict", "WalkMeasures"]

# results.json and the checkpoint are the format these records must keep, key for key and
# in the same order (json.dumps writes dicts in insertion order). So to_dict writes the keys
# in the order the dicts were built before these records existed, from_dict passes values
# through unconverted (the README formats an int and a float differently), and fields that
# a stage of the pipeline adds later are left out of to_dict until that stage sets them.


@dataclass(frozen=True)
class CurvePoint:
    """One generation of a run's curve: evaluations so far and the best fitness values."""

    generation: int
    evaluations_total: int | None
    best_f: float | None
    best_s: float | None
    champion: float | None
    # The walk of the champion so far, from its evaluation's episode: distance covered (m)
    # and mean centre-block height in block heights. None in curves measured before they
    # were kept, and left out of to_dict then.
    champion_distance: float | None = None
    champion_height_blocks: float | None = None

    def to_dict(self) -> dict[str, Any]:
        data: dict[str, Any] = {
            "generation": self.generation,
            "evaluations_total": self.evaluations_total,
            "best_f": self.best_f,
            "best_s": self.best_s,
            "champion": self.champion,
        }
        if self.champion_distance is not None:
            data["champion_distance"] = self.champion_distance
        if self.champion_height_blocks is not None:
            data["champion_height_blocks"] = self.champion_height_blocks
        return data

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> CurvePoint:
        return cls(
            data["generation"],
            data["evaluations_total"],
            data["best_f"],
            data["best_s"],
            data["champion"],
            data.get("champion_distance"),
            data.get("champion_height_blocks"),
        )


@dataclass(frozen=True)
class WalkMeasures:
    """What a champion's stored episode says about its walk (None where not measured)."""

    distance: float | None
    distance_straight: float | None
    path_length: float | None  # m, along the sampled centre-block trajectory
    straightness: float | None  # start-to-end displacement / path length
    mean_height: float | None  # m
    height_blocks: float | None  # mean height in block heights (the posture band's unit)
    terms: Mapping[str, Any]  # the fitness modifiers, as the episode reported them
    status: str | None
    # Degrees, counter-clockwise positive: heading of the last third of the path minus that
    # of the first (measure.heading_change); None in results measured before it existed.
    turn_degrees: float | None = None

    def to_dict(self) -> dict[str, Any]:
        data = {
            "distance": self.distance,
            "distance_straight": self.distance_straight,
            "path_length": self.path_length,
            "straightness": self.straightness,
            "mean_height": self.mean_height,
            "height_blocks": self.height_blocks,
            "terms": dict(self.terms),
            "status": self.status,
        }
        if self.turn_degrees is not None:
            data["turn_degrees"] = self.turn_degrees
        return data

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> WalkMeasures:
        return cls(
            data["distance"],
            data["distance_straight"],
            data["path_length"],
            data["straightness"],
            data["mean_height"],
            data["height_blocks"],
            dict(data["terms"]),
            data["status"],
            data.get("turn_degrees"),
        )


@dataclass(frozen=True)
class RunRecord:
    """One gaitlab run of the reproduction, as the database reported it.

    `title` is set when the run is recorded, `measures` when the records are refreshed and
    `figures` when the figures are drawn; until then they are None and left out of to_dict.
    """

    run_id: int
    status: str
    wall_seconds: float
    evaluations: int  # pair evaluations the engine asked for (the baselines' budget)
    evaluations_done: int | None
    cache_hits: int | None
    generations: int
    best_fitness: float | None
    # The settings the README shows, keyed by their override names ("programs.population").
    config: Mapping[str, Any]
    curve: tuple[CurvePoint, ...]
    title: str | None = None
    measures: WalkMeasures | None = None
    figures: tuple[str, ...] | None = None

    def to_dict(self) -> dict[str, Any]:
        data: dict[str, Any] = {
            "run_id": self.run_id,
            "status": self.status,
            "wall_seconds": self.wall_seconds,
            "evaluations": self.evaluations,
            "evaluations_done": self.evaluations_done,
            "cache_hits": self.cache_hits,
            "generations": self.generations,
            "best_fitness": self.best_fitness,
            "config": dict(self.config),
            "curve": [point.to_dict() for point in self.curve],
        }
        if self.title is not None:
            data["title"] = self.title
        if self.measures is not None:
            data["measures"] = self.measures.to_dict()
        if self.figures is not None:
            data["figures"] = list(self.figures)
        return data

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> RunRecord:
        """Reads the keys above and ignores others (a sync run's gap: SyncRunRecord)."""
        measures = data.get("measures")
        figures = data.get("figures")
        return cls(
            run_id=data["run_id"],
            status=data["status"],
            wall_seconds=data["wall_seconds"],
            evaluations=data["evaluations"],
            evaluations_done=data["evaluations_done"],
            cache_hits=data["cache_hits"],
            generations=data["generations"],
            best_fitness=data["best_fitness"],
            config=dict(data["config"]),
            curve=tuple(CurvePoint.from_dict(point) for point in data["curve"]),
            title=data.get("title"),
            measures=None if measures is None else WalkMeasures.from_dict(measures),
            figures=None if figures is None else tuple(figures),
        )


@dataclass(frozen=True)
class SyncRunRecord:
    """A sync run with its final best EA-s fitness and its gap to the original pair's, and
    how far its champion's sync is from the original (None where not measured: results
    written before these were measured leave them out)."""

    run: RunRecord
    final_best_s: float | None  # None when the run has no generation
    gap: float | None  # final_best_s minus the original fitness; lower is closer
    sync: Mapping[str, Any] | None = None  # the champion's "reversed" and "phases"
    flag_mismatches: int | None = None  # legs whose direction flag differs from the original
    phase_distance: float | None = None  # mean circular phase distance per leg, periods

    def to_dict(self) -> dict[str, Any]:
        data = {**self.run.to_dict(), "final_best_s": self.final_best_s, "gap": self.gap}
        if self.sync is not None:
            data["sync"] = dict(self.sync)
            data["flag_mismatches"] = self.flag_mismatches
            data["phase_distance"] = self.phase_distance
        return data

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> SyncRunRecord:
        sync = data.get("sync")
        return cls(
            RunRecord.from_dict(data),
            data["final_best_s"],
            data["gap"],
            None if sync is None else dict(sync),
            data.get("flag_mismatches"),
            data.get("phase_distance"),
        )


@dataclass(frozen=True)
class Verdict:
    """A thesis finding or a target with its outcome and the evidence for it.

    The criterion's threshold lives in gaitlab.app.reproduction.judge as a constant and the
    measured values in `evidence`: results.json stores exactly these three keys.
    """

    kind: Literal["finding", "target"]  # the key the claim is stored under
    claim: str
    ok: bool | None  # None: a value the criterion needs was not measured
    evidence: str

    def to_dict(self) -> dict[str, Any]:
        return {self.kind: self.claim, "ok": self.ok, "evidence": self.evidence}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Verdict:
        kind: Literal["finding", "target"] = "finding" if "finding" in data else "target"
        return cls(kind, data[kind], data["ok"], data["evidence"])
