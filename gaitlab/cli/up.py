"""`gaitlab up`: the API, a coordinator and N workers as processes on this machine; and
`gaitlab health`, the containers' healthcheck."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from contextlib import suppress
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any

import typer

from core.settings import load_settings
from gaitlab.wiring.health import check_api, redacted

__all__ = ["RESTART_DELAYS", "RESTARTS_PER_MINUTE", "register", "up"]

# A worker that exits is started again after RESTART_DELAYS[n] s, n its restarts in the
# last minute; past RESTARTS_PER_MINUTE it stays down (it would only crash again).
RESTART_DELAYS = (1.0, 2.0, 4.0, 8.0, 15.0)
RESTARTS_PER_MINUTE = len(RESTART_DELAYS)

# Should `gaitlab up` itself be killed outright, the kernel sends each child SIGTERM
# (PR_SET_PDEATHSIG, 1 in linux/prctl.h), and they stop as they would on Ctrl-C instead of
# running on as orphans. It is set by a small Python that then execs the child: a
# preexec_fn is unsafe once this process has threads (the output readers), and workers are
# started again long after those exist. A parent already gone by then means: do not start.
_DIE_WITH_PARENT = """\
import ctypes, os, signal, sys
ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGTERM))
if os.getppid() != int(sys.argv[1]):
    sys.exit(1)
os.execv(sys.argv[2], sys.argv[2:])
"""


def _gaitlab() -> list[str]:
    """The command that starts gaitlab itself: the console script beside this Python."""
    script = Path(sys.executable).with_name("gaitlab")
    return [str(script)] if script.exists() else [sys.executable, "-m", "gaitlab.cli"]


def _dying_with_us(args: list[str]) -> list[str]:
    """`args`, started so that the child gets SIGTERM when this process dies (Linux)."""
    if not sys.platform.startswith("linux"):
        return args
    return [sys.executable, "-c", _DIE_WITH_PARENT, str(os.getpid()), *args]


class _Output:
    """Every child's lines on our stdout, prefixed with its role, never cut mid-line."""

    def __init__(self, width: int) -> None:
        self.width = width
        self.lock = threading.Lock()

    def line(self, role: str, text: str) -> None:
        with self.lock, suppress(BrokenPipeError, ValueError):
            sys.stdout.write(f"{role:<{self.width}} | {text}\n")
            sys.stdout.flush()

    def pump(self, role: str, stream: Any) -> None:
        for raw in iter(stream.readline, b""):
            self.line(role, raw.decode(errors="replace").rstrip("\r\n"))
        stream.close()


@dataclass
class _Child:
    role: str
    args: list[str]
    critical: bool  # the topology is useless without it (the API, the coordinator)
    proc: subprocess.Popen[bytes] | None = None
    reader: threading.Thread | None = None
    code: int | None = None  # set once it has exited and been reported
    family: dict[tuple[int, float], Any] = field(default_factory=dict)  # psutil.Process
    restarts: list[float] = field(default_factory=list)  # when it was restarted (monotonic)
    restart_at: float | None = None  # a restart is due then
    given_up: bool = False  # restarted too often: left down

    @property
    def pid(self) -> int:
        assert self.proc is not None
        return self.proc.pid

    def start(self, env: dict[str, str], output: _Output) -> None:
        self.proc = subprocess.Popen(
            _dying_with_us(self.args),
            env=env,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            start_new_session=True,  # its own group: Ctrl-C reaches only us; we stop it
        )
        self.code = None
        self.reader = threading.Thread(
            target=output.pump, args=(self.role, self.proc.stdout), daemon=True
        )
        self.reader.start()

    def restart_delay(self, now: float) -> float | None:
        """Seconds to wait before starting it again, None when it restarted too often."""
        self.restarts = [t for t in self.restarts if now - t < 60.0]
        if len(self.restarts) >= RESTARTS_PER_MINUTE:
            return None
        return RESTART_DELAYS[len(self.restarts)]

    def running(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def remember_family(self) -> None:
        """Note the processes it started (pool processes, work horses) while they are
        still its children: if it dies, they are reparented and only this record finds
        them."""
        import psutil

        if not self.running():
            return
        with suppress(psutil.Error):
            for proc in psutil.Process(self.pid).children(recursive=True):
                with suppress(psutil.Error):
                    self.family[(proc.pid, proc.create_time())] = proc


def _exit_text(code: int) -> str:
    if code < 0:
        with suppress(ValueError):
            return f"killed by {signal.Signals(-code).name}"
        return f"killed by signal {-code}"
    return f"exited with code {code}"


def _topology(workers: int, host: str, port: int, rq: bool) -> list[_Child]:
    gaitlab = _gaitlab()
    children = [
        _Child("api", [*gaitlab, "serve", "--host", host, "--port", str(port)], critical=True),
        _Child("scheduler", [*gaitlab, "scheduler", "--backend", "rq" if rq else "local"], True),
    ]
    if rq:
        children += [_Child(f"worker.{i}", [*gaitlab, "worker"], False) for i in range(workers)]
    return children


def _migrate(env: dict[str, str], output: _Output) -> bool:
    done = subprocess.run(
        [*_gaitlab(), "db", "upgrade"],
        env=env,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        check=False,
    )
    for line in done.stdout.decode(errors="replace").splitlines():
        output.line("migrate", line)
    return done.returncode == 0


def _reap(child: _Child) -> None:
    assert child.proc is not None
    child.code = child.proc.wait()
    if child.reader is not None:
        child.reader.join(timeout=2)  # its last lines come before the news of its end


def _supervise(
    children: list[_Child],
    output: _Output,
    stop: threading.Event,
    url: str,
    api: tuple[str, int],
    env: dict[str, str],
) -> bool:
    """Watch the children until `stop` is set, starting again each worker that exits; False
    when the API, the coordinator or every worker is gone for good."""
    workers = [c for c in children if c.role.startswith("worker.")]
    announced = False
    next_scan = next_probe = 0.0
    skip = len(_gaitlab())
    while not stop.is_set():
        now = time.monotonic()
        for child in children:
            if child.code is None and not child.running():
                _reap(child)
                assert child.code is not None
                exited = f"{child.role} (pid {child.pid}) {_exit_text(child.code)}"
                if child.critical:
                    output.line("up", f"{exited}; it is not restarted")
                    output.line("up", f"{child.role} is gone and nothing can progress: stopping")
                    return False
                delay = child.restart_delay(now)
                if delay is not None:
                    child.restart_at = now + delay
                    output.line(
                        "up",
                        f"{exited}; restarting it in {delay:g} s (restart "
                        f"{len(child.restarts) + 1} of at most {RESTARTS_PER_MINUTE} a minute)",
                    )
                    continue
                child.given_up = True
                left = sum(not w.given_up for w in workers)
                output.line(
                    "up",
                    f"{exited}; restarted {RESTARTS_PER_MINUTE} times within a minute, it is "
                    f"not restarted again ({left} of {len(workers)} workers left)",
                )
                if left == 0:
                    output.line("up", "the last worker is gone and nothing can progress: stopping")
                    return False
            elif child.restart_at is not None and now >= child.restart_at:
                child.restart_at = None
                child.restarts.append(now)
                child.start(env, output)
                output.line(
                    "up",
                    f"{child.role}: pid {child.pid}: {' '.join(child.args[skip:])} "
                    f"(restart {len(child.restarts)})",
                )
        if not announced and time.monotonic() >= next_probe:
            next_probe = time.monotonic() + 1.0
            if check_api(*api).ok:
                announced = True
                output.line("up", f"dashboard: {url}/  (REST API docs: {url}/docs)")
                output.line("up", "press Ctrl-C to stop everything")
        if time.monotonic() >= next_scan:
            for child in children:
                child.remember_family()
            next_scan = time.monotonic() + 1.0
        stop.wait(0.25)
    return True


def _shutdown(
    children: list[_Child], output: _Output, grace: float, force: threading.Event
) -> None:
    """SIGTERM each child (it stops its own processes), wait up to `grace` s, SIGKILL the
    process group of any still running, then kill whatever they left behind."""
    import psutil

    alive = [c for c in children if c.running()]
    if alive:
        names = ", ".join(c.role for c in alive)
        output.line("up", f"stopping {names} (SIGKILL after {grace:g} s)")
    for child in alive:
        child.remember_family()
        with suppress(ProcessLookupError):
            child.proc.send_signal(signal.SIGTERM)  # type: ignore[union-attr]
    deadline = time.monotonic() + grace
    while time.monotonic() < deadline and not force.is_set():
        if not any(c.running() for c in alive):
            break
        for child in alive:
            child.remember_family()
        time.sleep(0.1)
    for child in alive:
        if child.running():  # not reaped yet, so its group id is still its own
            output.line("up", f"{child.role} (pid {child.pid}) did not stop: SIGKILL")
            with suppress(ProcessLookupError):
                os.killpg(child.pid, signal.SIGKILL)
    for child in children:
        if child.code is None:
            _reap(child)
            # uvicorn re-raises the SIGTERM it handled, so -SIGTERM is a clean stop too.
            if child.code not in (0, -signal.SIGTERM, None):
                output.line("up", f"{child.role} (pid {child.pid}) {_exit_text(child.code)}")
    left = []
    for child in children:
        for proc in child.family.values():
            with suppress(psutil.Error):
                if proc.is_running() and proc.status() != psutil.STATUS_ZOMBIE:
                    output.line("up", f"pid {proc.pid} left behind by {child.role}: SIGKILL")
                    proc.kill()
                    left.append(proc)
    psutil.wait_procs(left, timeout=5)
    for child in children:
        if child.reader is not None:
            child.reader.join(timeout=2)
    output.line("up", f"stopped all {len(children)} processes")


def up(
    workers: Annotated[
        int,
        typer.Option(help="evaluation processes: RQ workers, or the local pool; 0 = one per core"),
    ] = 0,
    port: Annotated[int, typer.Option(help="the API's TCP port", min=1, max=65535)] = 8000,
    host: Annotated[str, typer.Option(help="the API's address")] = "127.0.0.1",
    grace: Annotated[
        float, typer.Option(help="seconds to wait for a stopping process before SIGKILL")
    ] = 15.0,
) -> None:
    """Start the whole service on this machine: the API, a coordinator and N workers.

    With REDIS_URL set the coordinator uses the RQ backend and N `gaitlab worker`
    processes evaluate (DATABASE_URL names the database, SQLite in $GAITLAB_HOME by
    default); without it, SQLite and the coordinator's local pool of N processes. The
    database is migrated first. Every line of output starts with the role that printed
    it. A worker that exits is started again after 1, 2, 4, 8, then 15 s, at most 5 times
    a minute; past that it stays down. If the API or the coordinator dies, or the last
    worker stays down, everything stops. Ctrl-C (or SIGTERM) stops all of them: SIGTERM,
    then SIGKILL after --grace seconds.

    Example: REDIS_URL=redis://127.0.0.1:6379/0 gaitlab up --workers 4 --port 8000
    """
    settings = load_settings()
    rq = bool(settings.redis_url)
    count = workers or os.cpu_count() or 1
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    if not rq:
        env["GAITLAB_LOCAL_WORKERS"] = str(count)
    children = _topology(count, host, port, rq)
    output = _Output(max(len(c.role) for c in [*children, _Child("migrate", [], False)]))
    shown = "127.0.0.1" if host in ("0.0.0.0", "::", "") else host
    url = f"http://[{shown}]:{port}" if ":" in shown else f"http://{shown}:{port}"
    evaluators = (
        f"{count} RQ workers on {redacted(settings.redis_url or '')} queue {settings.queue!r}"
        if rq
        else f"a local pool of {count} processes in the coordinator"
    )
    output.line("up", f"database {redacted(settings.database)}; {evaluators}")
    if not _migrate(env, output):
        output.line("up", "gaitlab db upgrade failed: nothing started")
        raise typer.Exit(1)

    stop, force = threading.Event(), threading.Event()

    def _on_signal(signum: int, frame: object) -> None:
        if stop.is_set():
            force.set()  # a second Ctrl-C: do not wait for the grace period
        stop.set()

    signal.signal(signal.SIGINT, _on_signal)
    signal.signal(signal.SIGTERM, _on_signal)
    skip = len(_gaitlab())
    for child in children:
        child.start(env, output)
        output.line("up", f"{child.role}: pid {child.pid}: {' '.join(child.args[skip:])}")
    healthy = False
    try:
        healthy = _supervise(children, output, stop, url, (shown, port), env)
    finally:
        _shutdown(children, output, grace, force)
    if not healthy:
        raise typer.Exit(1)


def register(app: typer.Typer) -> None:
    app.command("up")(up)
