"""The database goes away mid-run: a PostgreSQL cluster stopped for longer than the lease
under a `gaitlab scheduler` process, a SQLite file locked by another connection beyond the
coordinator's busy timeout, SQLite's disk (a small tmpfs) filled up. The coordinator waits
it out where it stands (told once when it starts and once when it ends), and the run
finishes as an undisturbed one does."""

from __future__ import annotations

import errno
import logging
import os
import signal
import sqlite3
import subprocess
import threading
import time
import uuid
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import Any

import psutil
import pytest
from sqlalchemy import create_engine, text

from db.engine import make_engine, make_sessionmaker
from db.migrate import upgrade
from dispatch.backends import LocalDispatcher
from gaitlab.wiring.driving import drive_run
from tests.db.pgcluster import PgCluster, pg_binary, pg_cluster

from .fleet import GAITLAB, env_for, process, tiny_config, wait_for
from .runs import create_run, drive, make_settings, outcome

pytestmark = pytest.mark.slow  # whole runs, a real cluster and scheduler process

LEASE = 2.0  # s; each outage below outlasts it
UNREACHABLE = "database unreachable ("
BACK = "database answers again after"


GENERATIONS = 4


def _config() -> Any:
    """Four generations: each outage comes after the first one's commit, with more to go."""
    return tiny_config(generations=GENERATIONS)


@contextmanager
def frozen_pool(parent: int) -> Iterator[None]:
    """The local pool's processes under `parent` stopped (SIGSTOP) for the block, then let go
    (SIGCONT): a generation of half-second episodes takes a fraction of a second, so while
    the fault is being set up the run must not run on to its end; the coordinator itself
    runs on, waiting for results and renewing its lease."""
    pool = [
        child
        for child in psutil.Process(parent).children(recursive=True)
        if "multiprocessing" in " ".join(child.cmdline())
    ]
    assert pool, "no pool processes to stop"
    for child in pool:
        child.send_signal(signal.SIGSTOP)
    try:
        yield
    finally:
        for child in pool:
            with suppress(psutil.NoSuchProcess):
                child.send_signal(signal.SIGCONT)


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """The undisturbed run."""
    tmp = tmp_path_factory.mktemp("reference")
    url = f"sqlite:///{tmp / 'reference.db'}"
    run_id = create_run(url, _config())
    assert drive(url, run_id, LocalDispatcher(2), make_settings(tmp)) == "finished"
    return outcome(url, run_id)


@pytest.fixture(scope="module")
def cluster() -> Any:
    if pg_binary("initdb") is None or pg_binary("pg_ctl") is None:
        pytest.skip("PostgreSQL's initdb and pg_ctl are not installed")
    with pg_cluster() as started:
        yield started


def _generations(url: str) -> int:
    """Generations committed so far (0 while the database is away)."""
    engine = create_engine(url)
    try:
        with engine.connect() as connection:
            return int(connection.execute(text("SELECT generation FROM runs")).scalar_one())
    except Exception:  # noqa: BLE001 - away or busy: not yet
        return 0
    finally:
        engine.dispose()


def _before_the_end(url: str) -> int:
    """With the pool stopped, the generations the run has committed: one at least, not all
    (a tiny generation can pass between the look that saw the first and the stop, so it
    may be more than one), so the fault to come meets it mid-run."""
    committed = _generations(url)
    assert 1 <= committed < GENERATIONS, f"the run committed {committed} before the fault"
    return committed


def _same_run(result: dict[str, Any], reference: dict[str, Any]) -> None:
    assert result["status"] == "finished", result["reason"]
    assert result["stats"] == reference["stats"]
    assert result["champion"] == reference["champion"]
    assert result["evaluations"] == reference["evaluations"]
    assert result["not_done"] == 0


@pytest.mark.postgres
def test_a_scheduler_rides_out_postgres_stopped_longer_than_its_lease(
    cluster: PgCluster,
    reference: dict[str, Any],
    tmp_path: Path,
    gaitlab_env: dict[str, str],
) -> None:
    url = cluster.create_database(f"outage_{uuid.uuid4().hex[:8]}")
    upgrade(url)
    run_id = create_run(url, _config())
    env = env_for(
        gaitlab_env,
        DATABASE_URL=url,
        GAITLAB_LOCAL_WORKERS="2",
        GAITLAB_LEASE_SECONDS=str(LEASE),
        GAITLAB_HEARTBEAT_SECONDS="0.5",
        GAITLAB_POLL_SECONDS="0.05",
        GAITLAB_DB_RETRY_SECONDS="0.5",
    )
    log = tmp_path / "scheduler.log"
    with process([GAITLAB, "scheduler", "--backend", "local", "--once"], env, log) as proc:
        wait_for(lambda: _generations(url) >= 1 or proc.poll() is not None, 180, "generation 0")
        assert proc.poll() is None, log.read_text()
        with frozen_pool(proc.pid):
            _before_the_end(url)
            cluster.stop()  # fast: every session cut, new connections refused
            wait_for(lambda: UNREACHABLE in log.read_text(), 60, "the scheduler to notice")
            time.sleep(LEASE * 1.5)  # the fault itself: the lease runs out meanwhile
            cluster.start()
        proc.wait(timeout=240)
    told = log.read_text()
    assert proc.returncode == 0, told
    assert told.count(UNREACHABLE) == 1, told
    assert told.count(BACK) == 1, told
    assert "Traceback" not in told and "coordinator error" not in told, told
    _same_run(outcome(url, run_id), reference)


def _lease_ran_out(url: str) -> bool:
    engine = create_engine(url)
    try:
        with engine.connect() as connection:
            return bool(
                connection.execute(text("SELECT lease_expires_at < now() FROM runs")).scalar_one()
            )
    finally:
        engine.dispose()


@pytest.mark.postgres
def test_a_scheduler_stopped_while_postgres_is_away_leaves_its_run_to_another(
    cluster: PgCluster,
    reference: dict[str, Any],
    tmp_path: Path,
    gaitlab_env: dict[str, str],
    caplog: pytest.LogCaptureFixture,
) -> None:
    """SIGTERM while the database is away: nothing can be released, so the scheduler exits
    at once and the lease runs out; the next coordinator resumes the run."""
    url = cluster.create_database(f"outage_{uuid.uuid4().hex[:8]}")
    upgrade(url)
    run_id = create_run(url, _config())
    env = env_for(
        gaitlab_env,
        DATABASE_URL=url,
        GAITLAB_LOCAL_WORKERS="2",
        GAITLAB_LEASE_SECONDS=str(LEASE),
        GAITLAB_HEARTBEAT_SECONDS="0.5",
        GAITLAB_POLL_SECONDS="0.05",
        GAITLAB_DB_RETRY_SECONDS="0.5",
    )
    scheduler = [GAITLAB, "scheduler", "--backend", "local", "--once"]
    first = tmp_path / "first.log"
    with process(scheduler, env, first) as proc:
        wait_for(lambda: _generations(url) >= 1 or proc.poll() is not None, 180, "generation 0")
        assert proc.poll() is None, first.read_text()
        with frozen_pool(proc.pid):
            committed = _before_the_end(url)
            cluster.stop()
            wait_for(lambda: UNREACHABLE in first.read_text(), 60, "the scheduler to notice")
        proc.terminate()  # the pool let go: its jobs end, their results unrecorded
        proc.wait(timeout=60)
    told = first.read_text()
    assert proc.returncode == 0, told
    assert "stopping with the database unreachable" in told, told
    assert "Traceback" not in told, told
    cluster.start()
    assert outcome(url, run_id)["status"] == "running"  # held by a lease nobody renews
    wait_for(lambda: _lease_ran_out(url), 60, "the lease to run out")
    with caplog.at_level(logging.INFO, logger="gaitlab.scheduler"):
        assert drive(url, run_id, LocalDispatcher(2), make_settings(tmp_path)) == "finished"
    resumed = f"resuming after generation {committed - 1}"
    assert any(resumed in r.getMessage() for r in caplog.records)
    _same_run(outcome(url, run_id), reference)


def test_a_coordinator_rides_out_a_sqlite_file_locked_longer_than_its_lease(
    reference: dict[str, Any], tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    """Another connection holds the write lock past the coordinator's busy timeout (0.1 s
    here: 30 s by default), for longer than the lease."""
    caplog.set_level(logging.INFO, logger="gaitlab.scheduler")
    path = tmp_path / "run.db"
    url = f"sqlite:///{path}"
    run_id = create_run(url, _config())
    engine = make_engine(url, busy_timeout=0.1)
    settings = make_settings(tmp_path, GAITLAB_LEASE_SECONDS=LEASE, GAITLAB_DB_RETRY_SECONDS=0.2)
    finished: list[str] = []
    driver = threading.Thread(
        target=lambda: finished.append(
            drive_run(make_sessionmaker(engine), settings, LocalDispatcher(2), run_id)
        )
    )
    driver.start()
    holder = sqlite3.connect(path, isolation_level=None, timeout=30)
    try:
        wait_for(lambda: _generations(url) >= 1, 180, "generation 0")
        with frozen_pool(os.getpid()):
            _before_the_end(url)
            holder.execute("BEGIN EXCLUSIVE")
            wait_for(
                lambda: any(UNREACHABLE in r.getMessage() for r in caplog.records),
                60,
                "the coordinator to notice",
            )
            time.sleep(LEASE * 1.5)  # the fault itself: the lease runs out meanwhile
            holder.execute("ROLLBACK")
    finally:
        holder.close()
        driver.join(timeout=240)
        engine.dispose()
    assert not driver.is_alive(), "the run did not finish"
    assert finished == ["finished"]
    told = [r.getMessage() for r in caplog.records if r.name == "gaitlab.scheduler"]
    assert sum(UNREACHABLE in m for m in told) == 1, told
    assert sum(BACK in m for m in told) == 1, told
    assert "database is locked" in next(m for m in told if UNREACHABLE in m)
    _same_run(outcome(url, run_id), reference)


@pytest.fixture
def small_disk(tmp_path: Path) -> Iterator[Path]:
    """A 2-MiB tmpfs of this test's own (root may mount one; elsewhere the test is skipped)."""
    folder = tmp_path / "disk"
    folder.mkdir()
    if os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root")
    mounted = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(folder)],
        capture_output=True,
        text=True,
        check=False,
    )
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {(mounted.stderr or mounted.stdout).strip()}")
    try:
        yield folder
    finally:
        subprocess.run(["umount", "--lazy", str(folder)], check=False)


def _fill(filler: Path) -> int:
    """Write `filler` until the disk has no byte left; its size."""
    written = 0
    fd = os.open(filler, os.O_WRONLY | os.O_CREAT)
    try:
        for chunk in (1 << 16, 1 << 12, 1 << 9, 1):
            while True:
                try:
                    written += os.write(fd, b"\0" * chunk)
                except OSError as error:
                    if error.errno != errno.ENOSPC:
                        raise
                    break
    finally:
        os.close(fd)
    return written


def _integrity(path: Path) -> str:
    """PRAGMA integrity_check of the file, read-only (it needs no space)."""
    connection = sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=30)
    try:
        return "; ".join(row[0] for row in connection.execute("PRAGMA integrity_check"))
    finally:
        connection.close()


def test_a_coordinator_waits_for_a_full_disk_and_the_run_resumes(
    reference: dict[str, Any],
    small_disk: Path,
    tmp_path: Path,
    caplog: pytest.LogCaptureFixture,
) -> None:
    caplog.set_level(logging.INFO, logger="gaitlab.scheduler")
    path = small_disk / "run.db"
    url = f"sqlite:///{path}"
    run_id = create_run(url, _config())
    engine = make_engine(url)
    settings = make_settings(tmp_path, GAITLAB_DB_RETRY_SECONDS=0.2)
    finished: list[str] = []
    driver = threading.Thread(
        target=lambda: finished.append(
            drive_run(make_sessionmaker(engine), settings, LocalDispatcher(2), run_id)
        )
    )
    driver.start()
    filler = small_disk / "filler"
    try:
        wait_for(lambda: _generations(url) >= 1, 180, "generation 0")
        with frozen_pool(os.getpid()):
            _before_the_end(url)
            # The WAL folded into the database and cut to nothing: what the coordinator
            # commits next needs new space (a WAL reused from its start would not).
            checkpoint = sqlite3.connect(path, isolation_level=None, timeout=30)
            try:
                wait_for(
                    lambda: (
                        checkpoint.execute("PRAGMA wal_checkpoint(TRUNCATE)").fetchone()[0] == 0
                    ),
                    60,
                    "the WAL checkpointed",
                )
            finally:
                checkpoint.close()
            assert _fill(filler) > 0
            wait_for(
                lambda: any(UNREACHABLE in r.getMessage() for r in caplog.records),
                120,
                "the coordinator to find the disk full",
            )
            assert driver.is_alive()  # waiting, not ended
            assert _integrity(path) == "ok"
    finally:
        filler.unlink(missing_ok=True)  # space again
        driver.join(timeout=240)
        engine.dispose()
    assert not driver.is_alive(), "the run did not finish"
    assert finished == ["finished"]
    told = [r.getMessage() for r in caplog.records if r.name == "gaitlab.scheduler"]
    assert sum(UNREACHABLE in m for m in told) == 1, told
    assert sum(BACK in m for m in told) == 1, told
    assert "full" in next(m for m in told if UNREACHABLE in m), told
    assert _integrity(path) == "ok"
    _same_run(outcome(url, run_id), reference)
