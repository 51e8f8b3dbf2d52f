"""API fixtures: a migrated SQLite database in tmp_path and TestClients over create_app."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from api.app import create_app
from api.settings import ApiSettings
from db.engine import make_engine, make_sessionmaker
from db.migrate import upgrade
from tests.api.seed import Seeder
from tests.db.conftest import PostgresServer, postgres  # noqa: F401

# The store-level tests run on both; `database_url` alone is SQLite.
BACKENDS = ["sqlite", pytest.param("postgresql", marks=pytest.mark.postgres)]

TOKEN = "s3cret-token"


@pytest.fixture
def database_url(tmp_path: Path) -> str:
    url = f"sqlite:///{(tmp_path / 'api.db').as_posix()}"
    upgrade(url)
    return url


@pytest.fixture
def postgres_url(postgres: PostgresServer) -> Iterator[str]:  # noqa: F811
    """A migrated throwaway PostgreSQL database (dropped at the end)."""
    url = postgres.create_database()
    upgrade(url)
    yield url
    postgres.drop_database(url)


@pytest.fixture(params=BACKENDS)
def backend_url(request: pytest.FixtureRequest, tmp_path: Path) -> str:
    """A migrated database on SQLite, then on PostgreSQL."""
    if request.param == "sqlite":
        url = f"sqlite:///{(tmp_path / 'backend.db').as_posix()}"
        upgrade(url)
        return url
    return str(request.getfixturevalue("postgres_url"))


@pytest.fixture
def make_client(database_url: str, tmp_path: Path) -> Iterator[Callable[..., TestClient]]:
    """A TestClient for an app built with the given settings (aliases: GAITLAB_API_TOKEN...)."""
    clients: list[TestClient] = []

    def make(**settings: Any) -> TestClient:
        values: dict[str, Any] = {
            "GAITLAB_HOME": str(tmp_path / "home"),
            "DATABASE_URL": database_url,
            "REDIS_URL": None,
            "GAITLAB_API_TOKEN": None,
            "GAITLAB_CORS_ORIGINS": None,
        }
        values.update(settings)
        client = TestClient(create_app(ApiSettings(**values)))
        client.__enter__()
        clients.append(client)
        return client

    yield make
    for client in clients:
        client.__exit__(None, None, None)


@pytest.fixture
def client(make_client: Callable[..., TestClient]) -> TestClient:
    return make_client()


@pytest.fixture
def seeder(database_url: str) -> Iterator[Seeder]:
    engine = make_engine(database_url)
    yield Seeder(make_sessionmaker(engine))
    engine.dispose()
