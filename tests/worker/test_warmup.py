"""The worker's warm-up: one short episode here, and `gaitlab worker` running it first."""

from __future__ import annotations

import math
import os
import subprocess
import uuid

from tests.scheduler.fleet import GAITLAB
from worker.warmup import WARM_UP_SECONDS, warm_up


def test_the_warm_up_is_one_short_ok_episode() -> None:
    result = warm_up()
    assert result.status == "ok" and math.isfinite(result.fitness)
    times = [row[0] for row in result.measurements["trajectory"]]
    assert 0 < times[-1] <= WARM_UP_SECONDS + 1e-9
    again = warm_up()
    for measured in (result.measurements, again.measurements):
        measured.pop("seconds")  # the episode's wall time
    assert (again.fitness, again.measurements) == (result.fitness, result.measurements)


def _worker_log(redis_url: str, *flags: str, **env: str) -> str:
    queue = f"gaitlab-warmup-{uuid.uuid4().hex[:8]}"  # empty: --burst leaves at once
    done = subprocess.run(
        [GAITLAB, "worker", "--burst", *flags],
        env={**os.environ, "REDIS_URL": redis_url, "GAITLAB_QUEUE": queue, **env},
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    return done.stderr + done.stdout


def test_a_worker_warms_up_before_it_listens(redis_url: str) -> None:
    log = _worker_log(redis_url)
    assert "warmed up: one 0.05-s crab episode" in log and "(ok)" in log
    assert log.index("warmed up") < log.index("Listening on")


def test_a_worker_can_start_cold(redis_url: str) -> None:
    assert "warmed up" not in _worker_log(redis_url, "--no-warm-up")
    assert "warmed up" not in _worker_log(redis_url, GAITLAB_WORKER_WARM_UP="false")
