"""bench/scale.py's model of the coordinator's share of a generation (its pure helpers)."""

from __future__ import annotations

import math

import pytest

from bench.scale import Drive, coordinator_share, per_evaluation, saturation, steady


def test_the_share_is_the_serial_part_of_a_generation() -> None:
    # c = 1.2 ms, t = 0.37 s (an early coordinator): about 17 % at 64 workers, W* about 308.
    assert coordinator_share(0.0012, 0.37, 64) == pytest.approx(0.0768 / (0.0768 + 0.37))
    assert saturation(0.0012, 0.37) == pytest.approx(308.33, abs=0.01)
    assert coordinator_share(0.0012, 0.37, 308) == pytest.approx(0.5, abs=0.001)
    shares = [coordinator_share(0.00015, 0.4, w) for w in (64, 256, 1024)]
    assert shares == sorted(shares) and shares[-1] < 0.3


def test_per_evaluation_of_nothing_is_not_a_number() -> None:
    assert math.isnan(per_evaluation(1.0, 0)) and per_evaluation(3.0, 2) == 1.5


def test_the_steady_figure_leaves_the_first_generation_out() -> None:
    drive = Drive(
        "x", "finished", 30, 0, 3, 1.0, 1.0, generation_cpu=[(0.5, 10), (0.1, 10), (0.3, 10)]
    )
    assert steady(drive) == pytest.approx(0.02)
