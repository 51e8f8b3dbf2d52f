"""Helpers for the dashboard tests: real `gaitlab serve` processes and a real Chromium."""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tests.scheduler.fleet import GAITLAB, ROOT, free_port, healthy, process, wait_for

__all__ = [
    "CHROMIUM",
    "CHROMIUM_ARGS",
    "ConsoleLog",
    "SCREENSHOTS",
    "free_port",
    "process",
    "server",
]

CHROMIUM = os.environ.get("GAITLAB_TEST_CHROMIUM", "/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
# Screenshots land here (ignored by git); docs/screenshots/ holds the committed ones.
SCREENSHOTS = ROOT / "test-output" / "dashboard"


@contextmanager
def server(env: dict[str, str], log_dir: Path, name: str = "serve") -> Iterator[str]:
    """`gaitlab serve` on a free loopback port; yields its base URL once /healthz answers."""
    port = free_port()
    api = f"http://127.0.0.1:{port}"
    log = log_dir / f"{name}.log"
    args = [GAITLAB, "serve", "--port", str(port), "--log-level", "warning"]
    with process(args, env, log) as proc:
        wait_for(lambda: healthy(api) or proc.poll() is not None, 60, "the API to start")
        assert proc.poll() is None, log.read_text()
        yield api


def chromium_missing() -> str | None:
    if Path(CHROMIUM).exists() or shutil.which(CHROMIUM):
        return None
    return (
        f"no Chromium at {CHROMIUM}: `apt-get install -y chromium` (make test does), "
        "or point GAITLAB_TEST_CHROMIUM at one"
    )


@dataclass
class ConsoleLog:
    """Console errors and uncaught exceptions of a page, for asserting there are none."""

    errors: list[str] = field(default_factory=list)

    def attach(self, page: Any) -> None:
        page.on("console", self._console)
        page.on("pageerror", lambda error: self.errors.append(f"pageerror: {error}"))

    def _console(self, message: Any) -> None:
        if message.type == "error":
            where = message.location.get("url", "") if message.location else ""
            self.errors.append(f"console: {message.text} ({where})")

    def unexpected(self, *allowed: str) -> list[str]:
        """Errors except those containing one of `allowed` (an HTTP status a test provokes)."""
        return [e for e in self.errors if not any(a in e for a in allowed)]
