"""The thesis reproduction (SPEC section 7): every preset through the real system, the
baselines on the same budgets, the figures, and docs/results/README.md from measured values.

Every gaitlab run is created in the database and driven by `scheduler.Coordinator` with a
`LocalDispatcher`, exactly as `gaitlab run` does, so `gaitlab report ID --local` redraws
its figures later. Baselines (gaitlab.app.baselines) get the evaluation count the matching
gaitlab run's engine used. The README is a template filled from what was measured; no
number in it is written by hand.

One module per job, each importing only the ones above it: `plan` (scales, experiments,
configs, the estimate), `records` (the typed results), `render` (README and comparison
figures), `judge` (findings and targets), `measure` (records and champions from the
database), `drive` (runs and the checkpoint), and `pipeline`, which runs them in order.
Names with a leading underscore are shared between these modules, not outside the package.
"""

from __future__ import annotations

from gaitlab.app.reproduction.drive import CheckpointError
from gaitlab.app.reproduction.measure import measure_episode_seconds
from gaitlab.app.reproduction.pipeline import redraw, reproduce
from gaitlab.app.reproduction.plan import (
    SCALES,
    Experiment,
    Scale,
    count_evaluations,
    estimate,
    experiments,
)
from gaitlab.app.reproduction.render import render_readme

__all__ = [
    "SCALES",
    "CheckpointError",
    "Experiment",
    "Scale",
    "count_evaluations",
    "estimate",
    "experiments",
    "measure_episode_seconds",
    "redraw",
    "render_readme",
    "reproduce",
]
