"""Job functions for the backends' tests: cheap, and each failing in one chosen way."""

from __future__ import annotations

import os
import time
from typing import Any


class Unpicklable(RuntimeError):
    """An error that pickles but does not unpickle (keyword-only __init__), like some
    libraries' own; sent back as it is, it would break the whole pool."""

    def __init__(self, *, reason: str) -> None:
        super().__init__(reason)


def echo(payload: dict[str, Any]) -> dict[str, Any]:
    return {"echo": payload, "worker": str(os.getpid())}


def fail(payload: dict[str, Any]) -> dict[str, Any]:
    raise Unpicklable(reason=f"refused {payload.get('what', 'it')}")


def sleep(payload: dict[str, Any]) -> dict[str, Any]:
    time.sleep(float(payload["seconds"]))
    return {"slept": payload["seconds"]}


def stuck(payload: dict[str, Any]) -> dict[str, Any]:
    """Sleeps with SIGALRM blocked: like a call that never returns to Python, RQ's alarm
    cannot stop it."""
    import signal

    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGALRM})
    time.sleep(float(payload["seconds"]))
    return {"slept": payload["seconds"]}
