"""One short episode in the worker's own process before its work horses fork from it."""

from __future__ import annotations

from core.presets import build_preset
from core.records import EvaluationResult, EvaluationSetup
from sim.reference import reference_targets
from worker.jobs import episode_result

__all__ = ["WARM_UP_SECONDS", "warm_up"]

# Short on purpose. `bench/horses.py --rounds 2 --horses 4 --duration D`, session 12: per
# episode in horses of four crab episodes each, page faults and system time, the mean of
# two worker processes of each kind:
#   the jobs' episodes   cold worker           warmed by 0.05 s      warmed by a 10-s one
#   10 s                 6,843 faults 0.022 s  4,091 faults 0.011 s  2,360 faults 0.007 s
#   2 s                  4,354        0.013 s  2,270        0.006 s  7,584        0.021 s
#   0.2 s                4,092        0.012 s  2,226        0.006 s  7,550        0.021 s
# A whole episode leaves the worker's heap grown, and a horse writing into its worker's
# memory copies each page it touches: jobs shorter than the warm-up then pay more than
# cold ones. A short episode builds PyBullet's first world (what every horse of a cold
# worker did again) and grows little: about half the faults and system time, whatever the
# jobs' episodes. Their wall time moved by less than this machine's noise (0.993, 1.000
# and 0.798 of cold's for 10, 2 and 0.2 s): at 10 s the system time saved is ~2 %.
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
