"""The command line's map of command names to their modules, held to what each module
registers, and a command importing its own module alone."""

from __future__ import annotations

import subprocess
import sys

import typer

from gaitlab.cli.main import COMMANDS, MODULES, build
from tests.conftest import ROOT


def _names(app: typer.Typer) -> set[str]:
    commands = {c.name or c.callback.__name__ for c in app.registered_commands if c.callback}
    return commands | {g.name for g in app.registered_groups if g.name}


def test_each_module_registers_the_commands_the_map_gives_it() -> None:
    for module in MODULES:
        assert _names(build([module])) == {n for n, m in COMMANDS.items() if m == module}
    assert _names(build()) == set(COMMANDS)


def test_a_command_imports_its_own_module_and_no_other() -> None:
    probe = (
        "import sys; sys.argv = ['gaitlab', 'health', '--help']\n"
        "from gaitlab.cli.main import main\n"
        "try:\n    main()\nexcept SystemExit:\n    pass\n"
        "print(sorted(m for m in sys.modules if m.startswith('gaitlab.cli.')))"
    )
    done = subprocess.run(
        [sys.executable, "-c", probe], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    loaded = done.stdout.strip().splitlines()[-1]
    assert loaded == str(["gaitlab.cli.health", "gaitlab.cli.main"]), loaded
    assert "--role" in done.stdout  # the command's own help, not the group's
