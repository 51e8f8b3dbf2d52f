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

# Each module exposes register(app); modules are imported here so that a command's heavy
# dependencies (pybullet, rq) load only inside the command that needs them.
_COMMAND_MODULES = (
    "gaitlab.cli_sim",
    "gaitlab.cli_program",
    "gaitlab.cli_fleet",
    "gaitlab.cli_api",
    "gaitlab.cli_reproduce",
    "gaitlab.cli_up",
)

for _name in _COMMAND_MODULES:
    try:
        _module = importlib.import_module(_name)
    except ModuleNotFoundError as exc:  # a group not written yet
        if exc.name != _name:
            raise
        continue
    _module.register(app)


def main() -> None:
    app()


if __name__ == "__main__":
    main()
