"""A job function that crashes on one chosen pair, for the failed-evaluation fault test."""

from __future__ import annotations

import os
from typing import Any

from worker.jobs import evaluate_batch as _evaluate_batch


class InjectedCrash(RuntimeError):
    """Raised by the test's job function for the pair named in GAITLAB_TEST_CRASH_ID."""


def evaluate_batch(payload: dict[str, Any]) -> dict[str, Any]:
    doomed = os.environ.get("GAITLAB_TEST_CRASH_ID", "")
    for item in payload["items"]:
        if item["id"] == doomed:
            with open(os.environ["GAITLAB_TEST_CRASH_LOG"], "a") as log:
                log.write(f"{os.getpid()} {doomed}\n")
            raise InjectedCrash(f"injected crash on {doomed}")
    return _evaluate_batch(payload)
