"""db.compaction: a deleted run's space handed back, what is kept left as it was."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from db import queries
from db.compaction import compact, database_bytes
from db.models import Evaluation
from tests.conftest import ROOT
from tests.db.helpers import Db, count, new_run


def _evaluations(db: Db, run_id: int, n: int) -> None:
    rows = [
        {
            "id": f"{run_id}:g0000.f.{i:04d}",
            "run_id": run_id,
            "generation": 0,
            "request_id": f"g0000.f.{i:04d}",
            "cache_key": f"{run_id:032x}{i:032x}",
            "payload": {"programs": [f"(sin (* x {i / n!r}))"] * 3, "phases": [i / n] * 4},
        }
        for i in range(n)
    ]
    with db.write() as session:  # each written once, with its result
        queries.record_evaluations(
            session=session,
            rows=[{**r, "fitness": 1.0, "worker": "w", "seconds": 0.1} for r in rows],
        )


def test_a_deleted_runs_space_is_handed_back_and_the_rest_kept(db: Db, db_url: str) -> None:
    gone, kept = new_run(db, name="gone"), new_run(db, name="kept")
    _evaluations(db, gone, 3000)
    _evaluations(db, kept, 10)
    with db.write() as session:
        assert queries.delete_run(session=session, run_id=gone)
    db.engine.dispose()  # no connection of ours holds a lock while it runs
    done = compact(db_url, full=db.dialect == "postgresql")
    assert done.before == database_bytes(db_url) + done.saved
    assert done.after < done.before
    assert count(db, Evaluation, run_id=kept) == 10 and count(db, Evaluation, run_id=gone) == 0


def test_what_cannot_be_compacted_says_why(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="in memory"):
        compact("sqlite:///:memory:")
    with pytest.raises(FileNotFoundError, match="no database file"):
        compact(f"sqlite:///{tmp_path / 'nothing.db'}")


def test_the_command_prints_the_sizes_and_refuses_a_missing_file(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 'gaitlab.db'}"

    def gaitlab(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            [sys.executable, "-m", "gaitlab.cli", *args],
            cwd=ROOT,
            env={"PATH": "/usr/bin:/bin", "DATABASE_URL": url, "GAITLAB_HOME": str(tmp_path)},
            capture_output=True,
            text=True,
            timeout=120,
        )

    missing = gaitlab("db", "compact")
    assert (
        missing.returncode == 2
        and "error:" in missing.stderr
        and "no database file" in missing.stderr
    )
    assert gaitlab("db", "upgrade").returncode == 0
    done = gaitlab("db", "compact")
    assert done.returncode == 0, done.stderr
    assert "VACUUM:" in done.stdout and "before" in done.stdout and "handed back" in done.stdout


def test_the_command_says_why_when_the_server_is_unreachable(tmp_path: Path) -> None:
    url = "postgresql+psycopg://postgres@127.0.0.1:1/none"  # port 1: nothing listens
    done = subprocess.run(
        [sys.executable, "-m", "gaitlab.cli", "db", "compact"],
        cwd=ROOT,
        env={"PATH": "/usr/bin:/bin", "DATABASE_URL": url, "GAITLAB_HOME": str(tmp_path)},
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 2 and done.stderr.startswith(f"error: {url}: ")
    assert "Traceback" not in done.stderr
