"""Fixtures of the fast coordinator tests: a migrated template database, a bench per test,
the reference run per module."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from db.migrate import upgrade

from .bench import Bench, Reference, make_bench, run_reference


@pytest.fixture(scope="module")
def template(tmp_path_factory: pytest.TempPathFactory) -> Path:
    # Migrating once and copying the file keeps each test's database cheap.
    path = tmp_path_factory.mktemp("template") / "gaitlab.db"
    upgrade(f"sqlite:///{path}")
    return path


@pytest.fixture
def bench(template: Path, tmp_path: Path) -> Iterator[Bench]:
    with make_bench(template, tmp_path) as bench:
        yield bench


@pytest.fixture
def sql_bench(template: Path, tmp_path: Path) -> Iterator[Bench]:
    """The SQL store's bench, where a module's `bench` runs on both stores."""
    with make_bench(template, tmp_path) as bench:
        yield bench


@pytest.fixture(scope="module")
def reference(template: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Reference]:
    with run_reference(template, tmp_path_factory.mktemp("reference")) as reference:
        yield reference
