"""One short episode in the worker's own process before its work horses fork from it."""

from __future__ import annotations

from core.presets import build_preset
from core.records import EvaluationResult, EvaluationSetup
from sim.reference import reference_targets
from worker.jobs import episode_result

__all__ = ["WARM_UP_SECONDS", "warm_up"]

# Short on purpose: a short episode builds PyBullet's first world (what every horse of a cold
# worker did again) and grows the heap little, while a whole episode grows it, and a horse
# copies each page of its worker's heap it writes, so jobs shorter than the warm-up would pay
# more than cold ones. docs/measurements.md, `bench/horses.py` row: about half the page
# faults and system time per episode, whatever the jobs' episodes.
WARM_UP_SECONDS = 0.05


def warm_up(seconds: float = WARM_UP_SECONDS) -> EvaluationResult:
    """The crab-walk preset's reference gait for `seconds`, here and now.

    RQ forks a work horse from the worker for every job, and the horse starts from the
    worker's memory as it is: a worker that never ran an episode hands every horse a
    PyBullet that has never built a world.
    """
    config = build_preset("crab-walk", {"sim.duration": seconds})
    setup = EvaluationSetup.from_config(config)
    return episode_result("warm-up", reference_targets("crab", setup.sim), setup)
