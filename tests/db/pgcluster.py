"""A throwaway PostgreSQL cluster for fault tests: initdb in a temp folder, pg_ctl to stop
and start it (the outage), removed at the end.

    with pg_cluster() as cluster:
        url = cluster.create_database("gaitlab")
        cluster.stop()   # every client connection is cut, new ones are refused
        cluster.start()  # same port, same data

Self-contained (PostgreSQL's binaries on PATH or in /usr/lib/postgresql/*/bin, nothing
else): a general helper for throwaway servers may absorb it. As root, the cluster runs as
the `postgres` user (PostgreSQL refuses to run as root), in a folder under the system temp
folder, which that user can reach (pytest's tmp_path is root's alone).
"""

from __future__ import annotations

import os
import pwd
import shutil
import socket
import subprocess
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import Any

__all__ = ["PgCluster", "pg_binary", "pg_cluster"]

SERVICE_USER = "postgres"  # who runs the cluster when the tests run as root


def pg_binary(name: str) -> str | None:
    """The path of PostgreSQL's `name` (initdb, pg_ctl), or None where it is not installed."""
    found = shutil.which(name)
    if found:
        return found
    for folder in sorted(Path("/usr/lib/postgresql").glob("*/bin"), reverse=True):
        if (folder / name).exists():
            return str(folder / name)
    return None


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


class PgCluster:
    """One cluster on 127.0.0.1:`port`, trust auth, superuser `postgres`."""

    def __init__(self, folder: Path, *, port: int | None = None) -> None:
        self.folder = folder
        self.data = folder / "data"
        self.log = folder / "server.log"
        self.port = port or _free_port()
        self._user: dict[str, Any] = {}
        if os.geteuid() == 0:
            account = pwd.getpwnam(SERVICE_USER)
            self._user = {"user": account.pw_uid, "group": account.pw_gid}
            os.chown(folder, account.pw_uid, account.pw_gid)

    def url(self, database: str = "postgres") -> str:
        """A SQLAlchemy URL of `database` on this cluster (psycopg 3)."""
        return f"postgresql+psycopg://postgres@127.0.0.1:{self.port}/{database}"

    def _run(self, *args: str, timeout: float = 120) -> subprocess.CompletedProcess[str]:
        done = subprocess.run(
            list(args),
            capture_output=True,
            text=True,
            timeout=timeout,
            cwd=self.folder,
            **self._user,
        )
        if done.returncode != 0:
            log = self.log.read_text(errors="replace") if self.log.exists() else ""
            raise RuntimeError(f"{' '.join(args)}: {done.stdout}{done.stderr}\n{log}")
        return done

    def _pg_ctl(self, *args: str) -> None:
        pg_ctl = pg_binary("pg_ctl")
        assert pg_ctl is not None
        self._run(pg_ctl, "-D", str(self.data), "-l", str(self.log), *args)

    def init(self) -> None:
        initdb = pg_binary("initdb")
        assert initdb is not None
        self._run(initdb, "-D", str(self.data), "-U", "postgres", "--auth=trust", "-E", "UTF8")
        settings = (
            f"port = {self.port}\nlisten_addresses = '127.0.0.1'\n"
            "unix_socket_directories = ''\nfsync = off\nmax_connections = 40\n"
        )
        with open(self.data / "postgresql.conf", "a") as conf:
            conf.write(settings)

    def start(self) -> None:
        """Start the cluster and wait until it accepts connections."""
        self._pg_ctl("-w", "-t", "60", "start")

    def stop(self, mode: str = "fast") -> None:
        """Stop it: `fast` ends every session at once (clients see their connection cut),
        `immediate` is a crash (recovery at the next start)."""
        self._pg_ctl("-w", "-t", "60", "-m", mode, "stop")

    @property
    def running(self) -> bool:
        return (self.data / "postmaster.pid").exists()

    def create_database(self, name: str) -> str:
        """Create database `name`; its URL."""
        from sqlalchemy import create_engine, text

        admin = create_engine(self.url(), isolation_level="AUTOCOMMIT")
        try:
            with admin.connect() as connection:
                connection.execute(text(f'CREATE DATABASE "{name}"'))
        finally:
            admin.dispose()
        return self.url(name)


@contextmanager
def pg_cluster(*, port: int | None = None) -> Iterator[PgCluster]:
    """A started throwaway cluster, stopped and removed on exit."""
    folder = Path(tempfile.mkdtemp(prefix="gaitlab-pg-"))
    os.chmod(folder, 0o755)
    cluster = PgCluster(folder, port=port)
    try:
        cluster.init()
        cluster.start()
        yield cluster
    finally:
        if cluster.running:
            with suppress(RuntimeError, subprocess.TimeoutExpired):  # gone: rmtree below
                cluster.stop("immediate")
        shutil.rmtree(folder, ignore_errors=True)
