"""Throwaway Redis and PostgreSQL servers for a test session that finds none to use."""

from __future__ import annotations

import contextlib
import glob
import os
import pwd
import shlex
import shutil
import signal
import socket
import subprocess
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

__all__ = [
    "DEFAULT_POSTGRES_URL",
    "DEFAULT_REDIS_URL",
    "POSTGRES_ENV",
    "REDIS_ENV",
    "PostgresCluster",
    "RedisServer",
    "ServerError",
    "SessionServers",
    "alive",
    "postgres_answers",
    "postgres_bin",
    "redis_answers",
]

REDIS_ENV = "GAITLAB_TEST_REDIS_URL"
POSTGRES_ENV = "GAITLAB_TEST_POSTGRES_URL"
DEFAULT_REDIS_URL = "redis://127.0.0.1:6379/0"
DEFAULT_POSTGRES_URL = "postgresql+psycopg://postgres@127.0.0.1:5432/postgres"
LOOPBACK = "127.0.0.1"
START_SECONDS = 60  # a loaded 2-core machine starts either in a few seconds
ATTEMPTS = 3  # a free port can be taken between the look and the bind: try another
UNPRIVILEGED = "nobody"  # initdb and postgres refuse to run as root


class ServerError(RuntimeError):
    """A throwaway server that did not start; the message ends with its log."""


def alive(pid: int) -> bool:
    """Whether a process `pid` exists (a zombie of ours counts as gone)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    with contextlib.suppress(OSError):
        return Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0] != "Z"
    return True


def redis_answers(url: str) -> bool:
    """Whether a Redis at `url` answers PING (refused, timed out or denied: no)."""
    from redis import Redis

    client = Redis.from_url(url, socket_connect_timeout=2, socket_timeout=5)
    try:
        return bool(client.ping())
    except Exception:  # noqa: BLE001 - any failure means "not usable here"
        return False
    finally:
        client.close()


def postgres_answers(url: str) -> bool:
    """Whether the PostgreSQL of admin `url` takes a connection and a query."""
    import psycopg
    from sqlalchemy.engine import make_url

    parts = make_url(url)
    try:
        with psycopg.connect(
            host=parts.host,
            port=parts.port or 5432,
            user=parts.username,
            password=parts.password,
            dbname=parts.database,
            connect_timeout=2,
        ) as connection:
            connection.execute("SELECT 1")
        return True
    except Exception:  # noqa: BLE001 - any failure means "not usable here"
        return False


def postgres_bin() -> Path:
    """The newest /usr/lib/postgresql/*/bin holding initdb and pg_ctl (Debian's layout)."""
    found = sorted(
        (Path(p).parent for p in glob.glob("/usr/lib/postgresql/*/bin/initdb")),
        key=lambda p: int(p.parent.name) if p.parent.name.isdigit() else 0,
    )
    if not found or not (found[-1] / "pg_ctl").exists():
        raise ServerError(
            "no PostgreSQL binaries under /usr/lib/postgresql/*/bin (`make test` installs "
            f"Debian's postgresql), and none answers: set {POSTGRES_ENV}"
        )
    return found[-1]


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind((LOOPBACK, 0))
        return int(sock.getsockname()[1])


def _tail(path: Path, chars: int = 2000) -> str:
    with contextlib.suppress(OSError):
        return path.read_text(errors="replace")[-chars:]
    return "(no log)"


class RedisServer:
    """redis-server on a free loopback port: no persistence, its dir a temp folder."""

    def __init__(self, parent: Path | None = None) -> None:
        self.folder = Path(tempfile.mkdtemp(prefix="gaitlab-test-redis-", dir=parent))
        self.port = 0
        self.proc: subprocess.Popen[bytes] | None = None

    @property
    def url(self) -> str:
        return f"redis://{LOOPBACK}:{self.port}/0"

    @property
    def pid(self) -> int | None:
        return self.proc.pid if self.proc is not None else None

    def start(self) -> RedisServer:
        binary = shutil.which("redis-server")
        if binary is None:
            self.stop()
            raise ServerError(
                "redis-server not found (`make test` installs Debian's redis-server), and no "
                f"Redis answers: set {REDIS_ENV}"
            )
        log = self.folder / "redis.log"
        for _ in range(ATTEMPTS):
            self.port = _free_port()
            args = [binary, "--port", str(self.port), "--bind", LOOPBACK]
            args += ["--save", "", "--appendonly", "no", "--daemonize", "no"]
            args += ["--dir", str(self.folder), "--logfile", str(log)]
            # A session of its own: a Ctrl-C meant for pytest leaves it to the teardown.
            self.proc = subprocess.Popen(
                args, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT, start_new_session=True
            )
            deadline = time.monotonic() + START_SECONDS
            while self.proc.poll() is None and time.monotonic() < deadline:
                if redis_answers(self.url):
                    return self
                time.sleep(0.05)
            self._end_process()
        message = f"redis-server did not start in {self.folder}:\n{_tail(log)}"
        self.stop()
        raise ServerError(message)

    def _end_process(self) -> None:
        if self.proc is None:
            return
        if self.proc.poll() is None:
            self.proc.terminate()  # SIGTERM: with --save "" it exits without writing
            try:
                self.proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=10)
        else:
            self.proc.wait()

    def stop(self) -> None:
        """The server ended and its folder gone."""
        self._end_process()
        shutil.rmtree(self.folder, ignore_errors=True)


class PostgresCluster:
    """A cluster made by initdb in a temp folder and run by pg_ctl on a free loopback port:
    trust auth, superuser `postgres`, its socket in the folder; as `nobody` under root."""

    def __init__(self, parent: Path | None = None) -> None:
        self.folder = Path(tempfile.mkdtemp(prefix="gaitlab-test-postgres-", dir=parent))
        self.data = self.folder / "data"
        self.log = self.folder / "postgres.log"
        self.port = 0
        self.pid: int | None = None
        self.user = UNPRIVILEGED if os.geteuid() == 0 else None
        if self.user is not None:
            account = pwd.getpwnam(self.user)
            os.chown(self.folder, account.pw_uid, account.pw_gid)

    @property
    def url(self) -> str:
        return f"postgresql+psycopg://postgres@{LOOPBACK}:{self.port}/postgres"

    def _run(self, args: list[str]) -> subprocess.CompletedProcess[str]:
        env = {"PATH": os.environ.get("PATH", "/usr/bin:/bin"), "LC_ALL": "C.UTF-8"}
        return subprocess.run(
            args,
            user=self.user,
            group=pwd.getpwnam(self.user).pw_gid if self.user else None,
            extra_groups=[] if self.user else None,
            cwd=self.folder,
            env=env,
            capture_output=True,
            text=True,
            timeout=START_SECONDS * 2,
            start_new_session=True,  # the postmaster outlives pg_ctl, away from Ctrl-C
        )

    def start(self) -> PostgresCluster:
        try:
            binaries = postgres_bin()
            # The machine's own cluster is C.UTF-8 too; --no-sync: nothing here is kept.
            made = self._run(
                [str(binaries / "initdb"), "-D", str(self.data), "-U", "postgres"]
                + ["--auth=trust", "-E", "UTF8", "--locale=C.UTF-8", "--no-sync"]
            )
            if made.returncode != 0:
                raise ServerError(f"initdb failed in {self.folder}:\n{made.stdout}{made.stderr}")
            for _ in range(ATTEMPTS):
                self.port = _free_port()
                options = f"-p {self.port} -c listen_addresses={LOOPBACK}"
                options += f" -c unix_socket_directories={shlex.quote(str(self.folder))}"
                options += " -c fsync=off -c synchronous_commit=off -c full_page_writes=off"
                started = self._run(
                    [str(binaries / "pg_ctl"), "-D", str(self.data), "-l", str(self.log)]
                    + ["-w", "-t", str(START_SECONDS), "-o", options, "start"]
                )
                if started.returncode == 0 and postgres_answers(self.url):
                    self.pid = int((self.data / "postmaster.pid").read_text().split()[0])
                    return self
                self._end_process(binaries)
            raise ServerError(f"postgres did not start in {self.folder}:\n{_tail(self.log)}")
        except BaseException:
            self.stop()
            raise

    def _end_process(self, binaries: Path) -> None:
        pid_file = self.data / "postmaster.pid"
        with contextlib.suppress(OSError, ValueError, IndexError):
            self.pid = int(pid_file.read_text().split()[0])
        if self.pid is None:
            return
        if alive(self.pid):
            # immediate: the cluster is thrown away, nothing needs a checkpoint
            self._run(
                [str(binaries / "pg_ctl"), "-D", str(self.data), "-m", "immediate"]
                + ["-w", "-t", str(START_SECONDS), "stop"]
            )
        deadline = time.monotonic() + START_SECONDS
        while alive(self.pid) and time.monotonic() < deadline:
            time.sleep(0.05)
        if alive(self.pid):
            os.kill(self.pid, signal.SIGKILL)

    def stop(self) -> None:
        """The postmaster (and with it every backend) ended and the folder gone."""
        with contextlib.suppress(ServerError):
            self._end_process(postgres_bin())
        shutil.rmtree(self.folder, ignore_errors=True)


class SessionServers:
    """The session's Redis and PostgreSQL: the URL in the environment when set, else the
    default where it answers, else a throwaway server started on first use. The URL is
    exported for the session (subprocesses see it too); close() stops what was started."""

    def __init__(
        self,
        parent: Path | None = None,
        redis_default: str = DEFAULT_REDIS_URL,
        postgres_default: str = DEFAULT_POSTGRES_URL,
    ) -> None:
        self.parent = parent
        self.redis_default = redis_default
        self.postgres_default = postgres_default
        self.started: list[RedisServer | PostgresCluster] = []
        self.exported: list[str] = []
        self.urls: dict[str, str] = {}
        self.notes: list[str] = []  # what the session used, for the terminal summary
        self.owner = os.getpid()  # a forked child's copy must not stop the session's servers

    def _resolve(
        self,
        name: str,
        default: str,
        answers: Callable[[str], bool],
        server: Callable[[Path | None], RedisServer | PostgresCluster],
    ) -> str:
        if name in self.urls:
            return self.urls[name]
        if name in os.environ:
            url = os.environ[name]
            self.notes.append(f"{name} is set: using {url}")
        elif answers(default):
            url = default
            self.notes.append(f"{url} answers: using it")
        else:
            started = server(self.parent).start()
            self.started.append(started)
            url = started.url
            self.notes.append(f"nothing answered at {default}: started {url}")
        if name not in os.environ:
            os.environ[name] = url
            self.exported.append(name)
        self.urls[name] = url
        return url

    def redis_url(self) -> str:
        return self._resolve(REDIS_ENV, self.redis_default, redis_answers, RedisServer)

    def postgres_url(self) -> str:
        return self._resolve(POSTGRES_ENV, self.postgres_default, postgres_answers, PostgresCluster)

    def close(self) -> None:
        if os.getpid() != self.owner:
            return
        for name in self.exported:
            os.environ.pop(name, None)
        self.exported.clear()
        self.urls.clear()
        while self.started:
            server = self.started.pop()
            server.stop()
            self.notes.append(f"stopped {server.url}, {server.folder} removed")
