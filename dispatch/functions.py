"""The registry of job functions, by dotted name: the dispatchers never import pybullet.

Workers resolve these names (RQ, or `dispatch.pool.call_by_name` in a local pool); a test
checks that each one names a callable in worker/.
"""

from __future__ import annotations

__all__ = ["EVALUATE_BATCH", "EVALUATE_SINE_BATCH", "JOB_FUNCTIONS", "RENDER_CHAMPION"]

EVALUATE_BATCH = "worker.jobs.evaluate_batch"  # pairs of a run, or of /evaluate
EVALUATE_SINE_BATCH = "worker.baseline.evaluate_sine_batch"  # sine-gait baselines
RENDER_CHAMPION = "worker.render.render_champion"  # a champion's MP4

JOB_FUNCTIONS = (EVALUATE_BATCH, EVALUATE_SINE_BATCH, RENDER_CHAMPION)
