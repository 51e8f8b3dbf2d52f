"""deploy fixtures: a throwaway PostgreSQL database on the loopback server, a Docker
engine, and the compose stack run on it.

PostgreSQL is the session's server (tests/conftest.py's postgres_admin_url: the configured
one, the local `postgres` role with trust auth, or a throwaway one); each test gets a
uniquely named database on it, dropped at the end.

The Docker engine is the one running, or else one started here as this machine needs it
(`dockerd --bridge=none --iptables=false --ip-forward=false --ip-masq=false`) and
stopped at the end of the session. Tests that need it skip, with the reason, only where
no engine can start: no Docker client, no dockerd, or a dockerd that refuses.

The stack is docker-compose.yml with docker-compose.host.yml (deploy/compose-host.sh), a
project of its own with every service on a free loopback port, built and started with
four workers once per module and taken down (`down -v`) at its end. Its base images are
the stand-ins of deploy/local_images.py (GAITLAB_TEST_IMAGES=local, the default), or the
compose file's own (GAITLAB_TEST_IMAGES=registry, where a registry is reachable). Every
compose command's output and, at the end, the services' logs are in test-output/deploy/.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import secrets
import shutil
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from sqlalchemy import create_engine, text
from sqlalchemy.engine import make_url

from tests.scheduler.fleet import free_port, wait_for


@pytest.fixture
def postgres_database(postgres_admin_url: str) -> Iterator[str]:
    """The name of a fresh, empty database on the session's server (its admin role's)."""
    admin = create_engine(postgres_admin_url, isolation_level="AUTOCOMMIT")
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
def postgres_role(postgres_admin_url: str) -> str:
    return make_url(postgres_admin_url).username or "postgres"


# ---- Docker -----------------------------------------------------------------------------

DOCKERD_FLAGS = ("--bridge=none", "--iptables=false", "--ip-forward=false", "--ip-masq=false")


def docker_client() -> str | None:
    """$DOCKER, else the client of Debian's docker.io package (it has BuildKit; another
    `docker` may come first on PATH), else the `docker` on PATH."""
    if os.environ.get("DOCKER"):
        return os.environ["DOCKER"]
    try:
        listed = subprocess.run(["dpkg", "-L", "docker.io"], capture_output=True, text=True)
        files = listed.stdout.split() if listed.returncode == 0 else []
    except OSError:
        files = []
    found = [f for f in files if f.endswith("/bin/docker") and os.access(f, os.X_OK)]
    return found[0] if found else shutil.which("docker")


def _engine_answers(client: str) -> bool:
    try:
        done = subprocess.run([client, "version"], capture_output=True, timeout=20)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return done.returncode == 0


@pytest.fixture(scope="session")
def docker_engine(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """The Docker client's path, with an engine that answers it."""
    client = docker_client()
    if client is None or shutil.which(client) is None:
        pytest.skip(
            f"no Docker engine: no docker client {client or ''} (apt-get install docker.io)"
        )
    if _engine_answers(client):
        yield client
        return
    dockerd = shutil.which("dockerd") or next(
        (p for p in ("/usr/sbin/dockerd", "/usr/bin/dockerd") if os.access(p, os.X_OK)), None
    )
    if dockerd is None:
        pytest.skip("no Docker engine: none answers and there is no dockerd to start")
    log = Path(tmp_path_factory.mktemp("dockerd")) / "dockerd.log"
    with open(log, "wb") as out:
        daemon = subprocess.Popen(
            [dockerd, *DOCKERD_FLAGS], stdout=out, stderr=subprocess.STDOUT, start_new_session=True
        )
    deadline = time.monotonic() + 60
    while not _engine_answers(client):
        if daemon.poll() is not None or time.monotonic() > deadline:
            _stop(daemon)
            tail = log.read_text(errors="replace")[-1500:]
            pytest.skip(f"no Docker engine: {dockerd} refused to start:\n{tail}")
        time.sleep(0.5)
    try:
        yield client
    finally:
        _stop(daemon)


def _stop(daemon: subprocess.Popen[bytes]) -> None:
    if daemon.poll() is None:
        daemon.terminate()
        try:
            daemon.wait(timeout=60)
        except subprocess.TimeoutExpired:
            daemon.kill()
            daemon.wait(timeout=10)


# ---- the compose stack ------------------------------------------------------------------

ROOT = Path(__file__).resolve().parents[2]
COMPOSE = ROOT / "deploy" / "compose-host.sh"
LOCAL_IMAGES = ROOT / "deploy" / "local_images.py"
SERVICES = {"redis", "postgres", "api", "scheduler", "worker", "rq-dashboard"}
WORKERS = 4
QUEUE = "gaitlab"
# Run-time settings of the environment that must not leak into compose or the images.
LEAKS = ("GAITLAB_", "DATABASE_URL", "REDIS_URL", "POSTGRES_", "COMPOSE_", "PG")


class Stack:
    """One compose project of docker-compose.yml + docker-compose.host.yml."""

    def __init__(self, docker: str, logs: Path, images: dict[str, str]) -> None:
        self.docker = docker
        self.logs = logs
        self.project = f"gaitlab-test-{secrets.token_hex(4)}"
        self.token = secrets.token_hex(12)
        self.ports = {name: free_port() for name in ("api", "redis", "postgres", "dashboard")}
        self.api = f"http://127.0.0.1:{self.ports['api']}"
        env = {k: v for k, v in os.environ.items() if not k.startswith(LEAKS)}
        self.env = {
            **env,
            **images,
            "DOCKER": docker,
            "POSTGRES_USER": "gaitlab",
            "POSTGRES_PASSWORD": secrets.token_hex(12),
            "POSTGRES_DB": "gaitlab",
            "GAITLAB_API_TOKEN": self.token,
            "GAITLAB_QUEUE": QUEUE,
            "GAITLAB_PORT": str(self.ports["api"]),
            "GAITLAB_REDIS_PORT": str(self.ports["redis"]),
            "GAITLAB_POSTGRES_PORT": str(self.ports["postgres"]),
            "GAITLAB_RQ_DASHBOARD_PORT": str(self.ports["dashboard"]),
        }
        self.calls = 0

    def compose(self, *args: str, timeout: float = 600) -> str:
        """Run a compose command; its output is kept in the log folder."""
        self.calls += 1
        log = self.logs / f"compose-{self.calls:02d}-{args[0]}.log"
        began = time.monotonic()
        done = subprocess.run(
            [str(COMPOSE), "-p", self.project, *args],
            env=self.env,
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=timeout,
        )
        took = time.monotonic() - began
        log.write_text(f"$ compose {' '.join(args)}  # {took:.1f} s\n{done.stdout}\n{done.stderr}")
        assert done.returncode == 0, f"compose {' '.join(args)}:\n{done.stderr[-3000:]}"
        return done.stdout

    def run(self, *args: str, timeout: float = 60) -> str:
        done = subprocess.run([self.docker, *args], capture_output=True, text=True, timeout=timeout)
        assert done.returncode == 0, f"docker {' '.join(args)}: {done.stderr}"
        return done.stdout

    def containers(self, service: str | None = None, *, every: bool = False) -> list[str]:
        filters = ["--filter", f"label=com.docker.compose.project={self.project}"]
        if service:
            filters += ["--filter", f"label=com.docker.compose.service={service}"]
        return self.run("ps", "-q", *(["-a"] if every else []), *filters).split()

    def inspect(self, container: str) -> dict[str, Any]:
        found: list[dict[str, Any]] = json.loads(self.run("inspect", container))
        return found[0]

    def service_of(self, container: str) -> str:
        return str(self.inspect(container)["Config"]["Labels"]["com.docker.compose.service"])

    def health(self) -> dict[str, str]:
        """Each running container's name and the state of its own healthcheck."""
        states = {}
        for container in self.containers():
            state = self.inspect(container)["State"]
            states[container] = (state.get("Health") or {}).get("Status", "none")
        return states

    def wait_healthy(self, workers: int = WORKERS, timeout: float = 240) -> None:
        def ready() -> bool:
            health = self.health()
            running = {self.service_of(c) for c in health}
            return (
                running == SERVICES
                and len(self.containers("worker")) == workers
                and set(health.values()) == {"healthy"}
            )

        try:
            wait_for(ready, timeout, "every service healthy by its own healthcheck", every=1)
        except AssertionError:
            self.save_logs()
            raise AssertionError(f"not healthy: {self.health()}; logs in {self.logs}") from None

    def save_logs(self) -> None:
        done = subprocess.run(
            [str(COMPOSE), "-p", self.project, "logs", "--no-color", "--timestamps"],
            env=self.env,
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=120,
        )
        (self.logs / "services.log").write_text(done.stdout + done.stderr)

    @contextlib.contextmanager
    def logs_followed(self, service: str) -> Iterator[None]:
        """Each of the service's containers' log, followed into the log folder until the
        container ends: a container compose removes (a scale-down) keeps its last lines."""
        followers = []
        for container in self.containers(service):
            out = (self.logs / f"{service}-{container[:12]}.log").open("w")
            follower = subprocess.Popen(
                [self.docker, "logs", "--follow", "--timestamps", container],
                stdout=out,
                stderr=subprocess.STDOUT,
            )
            followers.append((container, follower, out))
        try:
            yield
        finally:
            alive = set(self.containers(service))
            for container, follower, out in followers:
                if container in alive:  # it goes on: what it wrote so far is enough
                    follower.terminate()
                try:  # an ended container's follower ends by itself, its last lines read
                    follower.wait(timeout=30)
                except subprocess.TimeoutExpired:
                    follower.kill()
                    follower.wait()
                out.close()

    def worker_names(self) -> dict[str, str]:
        """RQ worker name -> container, from each worker container's first lines."""
        names = {}
        for container in self.containers("worker"):
            logs = subprocess.run(
                [self.docker, "logs", container], capture_output=True, text=True, timeout=30
            )
            found = re.search(r"Worker (\S+): started with PID", logs.stdout + logs.stderr)
            if found:
                names[found.group(1)] = container
        return names


def _images() -> dict[str, str]:
    """The base images: the stand-ins (built where missing, cached), or the defaults."""
    if os.environ.get("GAITLAB_TEST_IMAGES", "local") == "registry":
        return {}
    done = subprocess.run(
        [sys.executable, str(LOCAL_IMAGES)], capture_output=True, text=True, timeout=1500
    )
    assert done.returncode == 0, f"deploy/local_images.py failed:\n{done.stderr[-3000:]}"
    return dict(re.findall(r"^export (\w+)=(\S+)$", done.stdout, re.M))


@pytest.fixture(scope="module")
def stack(docker_engine: str) -> Iterator[Stack]:
    logs = ROOT / "test-output" / "deploy"  # every compose command's output, the services'
    shutil.rmtree(logs, ignore_errors=True)
    logs.mkdir(parents=True)
    running = Stack(docker_engine, logs, _images())
    try:
        running.compose("build", timeout=1500)
        # The images this build replaced (the tag moved on): theirs alone, by label.
        running.run(
            "image", "prune", "-f", "--filter", "label=org.opencontainers.image.title=gaitlab"
        )
        running.compose("up", "-d", "--no-build", "--scale", f"worker={WORKERS}", timeout=600)
        running.wait_healthy()
        yield running
    finally:
        if running.containers():  # (test_down_v saved them before its `down`)
            running.save_logs()
        running.compose("down", "-v", "--remove-orphans", "--timeout", "20", timeout=300)
