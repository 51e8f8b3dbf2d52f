"""deploy fixtures: a throwaway PostgreSQL database on the loopback server.

GAITLAB_TEST_POSTGRES_URL is an admin URL (default the local `postgres` role, trust auth);
each test gets a uniquely named database, dropped at the end.
"""

from __future__ import annotations

import os
import secrets
from collections.abc import Iterator

import pytest
from sqlalchemy import create_engine, text
from sqlalchemy.engine import make_url

from db.engine import normalise_url

ADMIN_URL = normalise_url(
    os.environ.get(
        "GAITLAB_TEST_POSTGRES_URL", "postgresql+psycopg://postgres@127.0.0.1:5432/postgres"
    )
)


@pytest.fixture
def postgres_database() -> Iterator[str]:
    """The name of a fresh, empty database on the loopback server (role from ADMIN_URL)."""
    admin = create_engine(ADMIN_URL, isolation_level="AUTOCOMMIT")
    name = f"gaitlab_deploy_{os.getpid()}_{secrets.token_hex(4)}"
    with admin.connect() as connection:
        connection.execute(text(f'CREATE DATABASE "{name}"'))
    try:
        yield name
    finally:
        with admin.connect() as connection:
            connection.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
        admin.dispose()


@pytest.fixture
def postgres_role() -> str:
    return make_url(ADMIN_URL).username or "postgres"
