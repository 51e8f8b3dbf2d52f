"""The thesis reproduction (thesis 7): every preset through the real system over
seeds, the baselines on the same budgets, the sync experiment at two budgets, the dragging
ablation, the figures, and docs/results/README.md from measured values.

It runs in parts of a few hours each (`gaitlab reproduce --part NAME`): each part's results
land in docs/results (results.json, the figures and their sources, the README) as soon as
it finishes. Every gaitlab run is created in the database and driven by the coordinator
with a `LocalDispatcher`, exactly as `gaitlab run` does. Baselines (gaitlab.app.baselines)
get, seed by seed, the evaluation count the matching gaitlab run used. The README is a
template filled from what was measured; no number in it is written by hand, and every
verdict is a tested function of the measured values with named thresholds (`judge`).

Modules, each importing only the ones above it: `stats` (spread, rank tests), `plan`
(scales, experiments, the ablation, configs), `parts` (parts, steps, the estimate, the
settings that differ from the thesis), `records` (the typed results), `results`
(results.json and its earlier format), `judge` (the criteria), `text`, `verdicts`
(findings, targets, the ablation sentence), `render` (the README), `measure` (records,
champions' walks and sync distances from the database), `figures`, `drive` (runs and the
checkpoint), `steps` (one step of a part) and `pipeline`, which runs the parts in order.
Names with a leading underscore are shared between these modules, not outside the package.
"""

from __future__ import annotations

from gaitlab.app.reproduction.drive import CheckpointError
from gaitlab.app.reproduction.measure import measure_episode_seconds
from gaitlab.app.reproduction.parts import Part, estimate, parts, resolve_parts
from gaitlab.app.reproduction.pipeline import redraw, reproduce
from gaitlab.app.reproduction.plan import (
    SCALES,
    Experiment,
    Scale,
    count_evaluations,
    experiments,
)
from gaitlab.app.reproduction.render import render_readme
from gaitlab.app.reproduction.results import ResultsError, load_results

__all__ = [
    "SCALES",
    "CheckpointError",
    "Experiment",
    "Part",
    "ResultsError",
    "Scale",
    "count_evaluations",
    "estimate",
    "experiments",
    "load_results",
    "measure_episode_seconds",
    "parts",
    "redraw",
    "render_readme",
    "reproduce",
    "resolve_parts",
]
