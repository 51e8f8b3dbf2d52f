"""Fixtures shared by every test package: real Redis and PostgreSQL, real processes, a data
folder.

The servers are GAITLAB_TEST_REDIS_URL and GAITLAB_TEST_POSTGRES_URL (an admin URL) when
set, else the defaults (127.0.0.1:6379, the `postgres` role on 127.0.0.1:5432) where they
answer, else throwaway servers of the session's own (tests/servers.py), started on first
use and stopped at the end. The URLs are exported for the session: subprocesses see them.
"""

from __future__ import annotations

import atexit
import os
import uuid
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.servers import SessionServers

ROOT = Path(__file__).resolve().parent.parent
BIN = ROOT / ".venv" / "bin"


SERVERS = SessionServers()  # module-level: the terminal summary reads its notes
atexit.register(SERVERS.close)  # a session that dies before its teardown still stops them


@pytest.fixture(scope="session")
def servers() -> Iterator[SessionServers]:
    """Stopped after every fixture that uses a server (they depend on this one)."""
    yield SERVERS
    SERVERS.close()


@pytest.fixture(scope="session")
def redis_server_url(servers: SessionServers) -> str:
    """The session's Redis (see the module's docstring)."""
    return servers.redis_url()


@pytest.fixture(scope="session")
def postgres_admin_url(servers: SessionServers) -> str:
    """The session's PostgreSQL, as an admin URL on its `postgres` database."""
    from db.engine import normalise_url

    return normalise_url(servers.postgres_url())


@pytest.fixture
def redis_url(redis_server_url: str) -> Iterator[str]:
    """A real Redis; the test fails (not skips) when none answers."""
    from redis import Redis

    connection = Redis.from_url(redis_server_url)
    connection.ping()
    yield redis_server_url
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


def pytest_terminal_summary(terminalreporter: pytest.TerminalReporter) -> None:
    for note in SERVERS.notes:
        terminalreporter.write_line(f"test servers: {note}")
