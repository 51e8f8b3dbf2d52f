"""The `gaitlab` command line: one typer app, each command group in its own module."""

from __future__ import annotations

import importlib

import typer

__all__ = ["app", "main"]

app = typer.Typer(
    name="gaitlab",
    help="Co-evolve walking gaits for simulated modular legged robots.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

# Each module exposes register(app); a command's heavy dependencies (pybullet, rq) are
# imported inside the command, so `gaitlab --help` stays fast.
_COMMAND_MODULES = (
    "gaitlab.cli.evaluate",
    "gaitlab.cli.program",
    "gaitlab.cli.run",
    "gaitlab.cli.fleet",
    "gaitlab.cli.service",
    "gaitlab.cli.manage",
    "gaitlab.cli.compare",
    "gaitlab.cli.reproduce",
    "gaitlab.cli.up",
    "gaitlab.cli.health",
)

for _name in _COMMAND_MODULES:
    importlib.import_module(_name).register(app)


def main() -> None:
    app()


if __name__ == "__main__":
    main()
