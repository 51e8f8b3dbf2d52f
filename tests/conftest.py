"""Fixtures shared by every test package: real Redis, real processes, a data folder."""

from __future__ import annotations

import os
import uuid
from collections.abc import Iterator
from pathlib import Path

import pytest

REDIS_URL = os.environ.get("GAITLAB_TEST_REDIS_URL", "redis://127.0.0.1:6379/0")
ROOT = Path(__file__).resolve().parent.parent
BIN = ROOT / ".venv" / "bin"


@pytest.fixture
def redis_url() -> Iterator[str]:
    """A real Redis; the test fails (not skips) when none answers."""
    from redis import Redis

    connection = Redis.from_url(REDIS_URL)
    connection.ping()
    yield REDIS_URL
    connection.close()


@pytest.fixture
def queue_name() -> str:
    """A queue of this test's own, so concurrent test runs never share jobs."""
    return f"gaitlab-test-{uuid.uuid4().hex[:10]}"


@pytest.fixture
def gaitlab_env(tmp_path: Path) -> dict[str, str]:
    """Environment for a gaitlab subprocess with its own data folder."""
    env = {k: v for k, v in os.environ.items() if not k.startswith(("GAITLAB_", "DATABASE_"))}
    env.update({"GAITLAB_HOME": str(tmp_path / "home"), "PYTHONUNBUFFERED": "1"})
    env.pop("REDIS_URL", None)
    return env
