"""db fixtures: every test runs on SQLite (a tmp file) and on a throwaway PostgreSQL database.

PostgreSQL: the session's server (tests/conftest.py's postgres_admin_url: the configured
one, the local one or a throwaway one); each test session creates uniquely named databases
on it and drops them at the end. An unreachable server fails the PostgreSQL tests unless
GAITLAB_SKIP_POSTGRES=1.
"""

from __future__ import annotations

import os
import secrets
import shutil
from collections.abc import Iterator
from pathlib import Path

import pytest
from sqlalchemy import Engine, create_engine, text
from sqlalchemy.engine import make_url

from db.migrate import upgrade
from db.models import Base
from tests.db.helpers import Db, open_db

SKIP_POSTGRES = os.environ.get("GAITLAB_SKIP_POSTGRES") == "1"

BACKENDS = ["sqlite", pytest.param("postgresql", marks=pytest.mark.postgres)]


class PostgresServer:
    """Creates and drops this test session's databases through an AUTOCOMMIT admin engine."""

    def __init__(self, admin: Engine) -> None:
        self.admin = admin
        self.prefix = f"gaitlab_test_{os.getpid()}_{secrets.token_hex(3)}"
        self.created: list[str] = []

    def create_database(self) -> str:
        name = f"{self.prefix}_{len(self.created)}"
        with self.admin.connect() as connection:
            connection.execute(text(f'CREATE DATABASE "{name}"'))
        self.created.append(name)
        return self.admin.url.set(database=name).render_as_string(hide_password=False)

    def drop_database(self, url: str) -> None:
        name = make_url(url).database
        with self.admin.connect() as connection:
            connection.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
        if name in self.created:
            self.created.remove(name)

    def close(self) -> None:
        for name in list(self.created):
            with self.admin.connect() as connection:
                connection.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
        self.admin.dispose()


@pytest.fixture(scope="session")
def postgres(request: pytest.FixtureRequest) -> Iterator[PostgresServer]:
    if SKIP_POSTGRES:
        pytest.skip("GAITLAB_SKIP_POSTGRES=1")
    admin_url: str = request.getfixturevalue("postgres_admin_url")  # after the skip: no start
    admin = create_engine(admin_url, isolation_level="AUTOCOMMIT")
    try:
        with admin.connect() as connection:
            connection.execute(text("SELECT 1"))
    except Exception as exc:  # any failure to reach the server fails the PG tests
        admin.dispose()
        pytest.fail(
            f"PostgreSQL unreachable at {admin_url} ({exc}); set GAITLAB_SKIP_POSTGRES=1 to skip",
            pytrace=False,
        )
    server = PostgresServer(admin)
    yield server
    server.close()


@pytest.fixture(params=BACKENDS)
def backend(request: pytest.FixtureRequest) -> str:
    return str(request.param)


@pytest.fixture
def empty_url(backend: str, tmp_path: Path, request: pytest.FixtureRequest) -> Iterator[str]:
    """The URL of a database with nothing in it, not even the migrations."""
    if backend == "sqlite":
        yield f"sqlite:///{tmp_path / 'empty.db'}"
        return
    server: PostgresServer = request.getfixturevalue("postgres")
    url = server.create_database()
    yield url
    server.drop_database(url)


@pytest.fixture(scope="session")
def sqlite_template(tmp_path_factory: pytest.TempPathFactory) -> Path:
    # Migrating once and copying the file keeps each test's fresh database cheap.
    path = tmp_path_factory.mktemp("template") / "gaitlab.db"
    upgrade(f"sqlite:///{path}")
    return path


@pytest.fixture(scope="session")
def postgres_migrated(postgres: PostgresServer) -> str:
    url = postgres.create_database()
    upgrade(url)
    return url


def _fresh_url(backend: str, tmp_path: Path, request: pytest.FixtureRequest) -> str:
    """A migrated database holding no rows, private to the requesting test."""
    if backend == "sqlite":
        template: Path = request.getfixturevalue("sqlite_template")
        path = tmp_path / "gaitlab.db"
        shutil.copyfile(template, path)
        return f"sqlite:///{path}"
    url: str = request.getfixturevalue("postgres_migrated")
    tables = ", ".join(f'"{t.name}"' for t in Base.metadata.sorted_tables)
    engine = create_engine(url)
    with engine.begin() as connection:
        connection.execute(text(f"TRUNCATE {tables} RESTART IDENTITY CASCADE"))
    engine.dispose()
    return url


@pytest.fixture
def db_url(backend: str, tmp_path: Path, request: pytest.FixtureRequest) -> str:
    return _fresh_url(backend, tmp_path, request)


@pytest.fixture
def db(db_url: str) -> Iterator[Db]:
    handle = open_db(db_url)
    yield handle
    handle.engine.dispose()


@pytest.fixture
def sqlite_db(tmp_path: Path, request: pytest.FixtureRequest) -> Iterator[Db]:
    """For behaviour only SQLite has (its locks)."""
    handle = open_db(_fresh_url("sqlite", tmp_path, request))
    yield handle
    handle.engine.dispose()


@pytest.fixture
def postgres_db(tmp_path: Path, request: pytest.FixtureRequest) -> Iterator[Db]:
    """For behaviour only PostgreSQL has; tests using it carry the postgres mark."""
    handle = open_db(_fresh_url("postgresql", tmp_path, request))
    yield handle
    handle.engine.dispose()
