"""Test helpers: create and drive runs in-process, and read back what a run left in SQL."""

from __future__ import annotations

from pathlib import Path
from typing import Any

# Creating, driving and reading back a run are bench/'s (the benches drive runs too).
from bench.runs import create_run, drive, outcome  # noqa: F401
from core.settings import Settings, load_settings


def make_settings(home: Path, **extra: Any) -> Settings:
    values: dict[str, Any] = {
        "GAITLAB_HOME": home,
        "GAITLAB_LEASE_SECONDS": 5,
        "GAITLAB_HEARTBEAT_SECONDS": 0.5,
        "GAITLAB_POLL_SECONDS": 0.05,
    }
    values.update(extra)
    return load_settings(**values)
