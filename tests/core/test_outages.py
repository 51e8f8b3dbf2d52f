"""core.outages: an outage is told once when it starts and once when it ends; backoff doubles."""

from __future__ import annotations

import logging

import pytest

from core.outages import Backoff, Outage


def test_an_outage_is_logged_once_each_way(caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.INFO, logger="test.outages")
    outage = Outage("Redis", logging.getLogger("test.outages"))
    assert not outage.answered()  # no outage yet: nothing to tell
    told = [outage.failed(ConnectionError("refused\nmore")) for _ in range(20)]
    assert told == [True] + [False] * 19 and outage.down
    assert [outage.answered() for _ in range(3)] == [True, False, False]
    assert outage.failed("again") and outage.answered() and outage.count == 2
    lines = [r.getMessage() for r in caplog.records]
    assert [line.split(" (")[0].split(" after")[0] for line in lines] == [
        "Redis unreachable",
        "Redis answers again",
        "Redis unreachable",
        "Redis answers again",
    ]
    assert lines[0] == "Redis unreachable (refused more); waiting for it"  # one line


def test_backoff_doubles_to_its_ceiling_and_starts_over_after_a_reset() -> None:
    backoff = Backoff(0.5, 3.0)
    assert [backoff.delay() for _ in range(5)] == [0.5, 1.0, 2.0, 3.0, 3.0]
    backoff.reset()
    assert backoff.delay() == 0.5
    assert Backoff(5.0, 2.0).delay() == 2.0  # never above the ceiling
