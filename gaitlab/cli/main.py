"""The `gaitlab` command line: one typer app, each command group in its own module."""

from __future__ import annotations

import importlib
import sys
from collections.abc import Iterable
from typing import Any

import typer

__all__ = ["COMMANDS", "MODULES", "build", "main"]  # and `app`, built on first use

_HELP = "Co-evolve walking gaits for simulated modular legged robots."

# Each module exposes register(app); a command's heavy dependencies (pybullet, rq) are
# imported inside the command. The modules themselves still cost half a second to
# import together (pydantic models, numpy, httpx), so `gaitlab NAME ...` imports only the
# module of NAME: a container healthcheck (`gaitlab health`, every 10 s in each
# container) pays 0.3 s of CPU instead of 0.7. `gaitlab --help` imports them all.
# tests/api/test_cli.py holds this map to what each module registers.
COMMANDS: dict[str, str] = {
    "eval": "gaitlab.cli.evaluate",
    "program": "gaitlab.cli.program",
    "run": "gaitlab.cli.run",
    "scheduler": "gaitlab.cli.fleet",
    "worker": "gaitlab.cli.fleet",
    "db": "gaitlab.cli.fleet",
    "serve": "gaitlab.cli.service",
    "submit": "gaitlab.cli.service",
    "runs": "gaitlab.cli.service",
    "show": "gaitlab.cli.service",
    "champion": "gaitlab.cli.service",
    "replay": "gaitlab.cli.service",
    "report": "gaitlab.cli.service",
    "pause": "gaitlab.cli.manage",
    "resume": "gaitlab.cli.manage",
    "cancel": "gaitlab.cli.manage",
    "delete": "gaitlab.cli.manage",
    "tag": "gaitlab.cli.manage",
    "export": "gaitlab.cli.manage",
    "compare": "gaitlab.cli.compare",
    "baseline": "gaitlab.cli.reproduce",
    "reproduce": "gaitlab.cli.reproduce",
    "up": "gaitlab.cli.up",
    "health": "gaitlab.cli.health",
}
# In `gaitlab --help`'s order.
MODULES = tuple(dict.fromkeys(COMMANDS.values()))


def build(modules: Iterable[str] = MODULES) -> typer.Typer:
    """The app with the commands of `modules` registered."""
    built = typer.Typer(
        name="gaitlab",
        help=_HELP,
        no_args_is_help=True,
        add_completion=False,
        pretty_exceptions_enable=False,
        rich_markup_mode="markdown",
    )

    @built.callback()
    def _group() -> None:
        # A group even with one command registered (typer runs a lone command as the
        # app itself, which would take NAME for its first argument).
        """Co-evolve walking gaits for simulated modular legged robots."""

    for name in modules:
        importlib.import_module(name).register(built)
    return built


def __getattr__(name: str) -> Any:
    # `from gaitlab.cli.main import app`: the whole app, built on first use.
    if name == "app":
        whole = build()
        globals()["app"] = whole
        return whole
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def main() -> None:
    first = sys.argv[1] if len(sys.argv) > 1 else None
    module = COMMANDS.get(first) if first is not None else None
    build([module] if module is not None else MODULES)()


if __name__ == "__main__":
    main()
