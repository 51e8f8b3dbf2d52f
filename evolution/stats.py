"""Per-generation statistics of both populations, as a flat dict of JSON-safe numbers."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from evolution.links import SyncStanding

__all__ = ["generation_stats"]


def _summary(prefix: str, values: Sequence[float]) -> dict[str, float | int]:
    # Only finite values: +inf (a never-evaluated orphan) is not JSON and says nothing.
    finite = np.asarray([v for v in values if np.isfinite(v)], dtype=np.float64)
    if finite.size == 0:
        return {f"{prefix}_evaluated": 0}
    return {
        f"{prefix}_best": float(finite.min()),
        f"{prefix}_mean": float(finite.mean()),
        f"{prefix}_worst": float(finite.max()),
        f"{prefix}_evaluated": int(finite.size),
    }


def generation_stats(
    *,
    program_fitness: Sequence[float | None],
    tree_sizes: Sequence[int],
    tree_depths: Sequence[int],
    standing: SyncStanding,
    evaluations: int,
    evaluations_total: int,
    champion: float | None,
) -> dict[str, float | int]:
    """f_* are EA-f (programs), s_* EA-s (sync); size/depth are per segment tree."""
    stats: dict[str, float | int] = {}
    stats.update(_summary("f", [v for v in program_fitness if v is not None]))
    stats.update(_summary("s", [float(v) for v in standing.fitness]))
    sizes = np.asarray(tree_sizes, dtype=np.float64)
    depths = np.asarray(tree_depths, dtype=np.float64)
    stats.update(
        {
            "f_population": len(program_fitness),
            "s_population": len(standing.fitness),
            "size_mean": float(sizes.mean()),
            "size_max": int(sizes.max()),
            "depth_mean": float(depths.mean()),
            "depth_max": int(depths.max()),
            "s_linked": int((standing.linked > 0).sum()),
            "s_orphans": int((standing.linked == 0).sum()),
            "evaluations": int(evaluations),
            "evaluations_total": int(evaluations_total),
        }
    )
    if champion is not None:
        stats["champion"] = float(champion)
    return stats
