"""`gaitlab program random|export`: output, formats, and exit status 2 on malformed input."""

from __future__ import annotations

from pathlib import Path

import pytest
import typer
from typer.testing import CliRunner

from evolution.lisp import read_program_file
from gaitlab.cli.program import register

runner = CliRunner()


@pytest.fixture(scope="module")
def app() -> typer.Typer:
    app = typer.Typer()
    register(app)
    return app


def test_the_group_is_part_of_the_gaitlab_cli() -> None:
    from gaitlab.cli.main import app as gaitlab_app

    result = runner.invoke(gaitlab_app, ["program", "--help"])
    assert result.exit_code == 0, result.output
    assert "random" in result.output and "export" in result.output


def test_every_command_has_an_example(app: typer.Typer) -> None:
    for command in ("random", "export"):
        result = runner.invoke(app, ["program", command, "--help"])
        assert result.exit_code == 0
        assert "Example" in result.output and f"gaitlab program {command}" in result.output


def test_random_prints_a_readable_program_deterministically(app: typer.Typer) -> None:
    first = runner.invoke(app, ["program", "random", "--seed", "4", "--depth", "3"])
    again = runner.invoke(app, ["program", "random", "--seed", "4", "--depth", "3"])
    assert first.exit_code == 0 and first.output == again.output
    parsed = read_program_file(first.output)
    assert len(parsed.programs) == 3 and all(t.depth <= 3 for t in parsed.programs)
    other = runner.invoke(app, ["program", "random", "--seed", "5"])
    assert other.output != first.output


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "gait.lisp"
    path.write_text(text)
    return path


GAIT = "(* 0.8 (sin x))\n(* 0.5 (cos x))\n(/ x 4)\n"


def test_export_formats(app: typer.Typer, tmp_path: Path) -> None:
    path = write(tmp_path, GAIT)
    lisp = runner.invoke(app, ["program", "export", str(path), "--sync", "+:0,-:1/2,+:1/4,-:3/4"])
    assert lisp.exit_code == 0, lisp.output
    assert read_program_file(lisp.output).sync == (
        (False, True, False, True),
        (0.0, 0.5, 0.25, 0.75),
    )
    python = runner.invoke(app, ["program", "export", str(path), "--format", "python"])
    assert python.exit_code == 0 and "def targets(t):" in python.output
    compile(python.output, "gait.py", "exec")
    c = runner.invoke(app, ["program", "export", str(path), "-f", "c", "--main"])
    assert c.exit_code == 0 and "int main(" in c.output and "double gaitlab_segment_2" in c.output
    no_main = runner.invoke(app, ["program", "export", str(path), "-f", "c"])
    assert "int main(" not in no_main.output


def test_export_keeps_the_files_own_sync(app: typer.Typer, tmp_path: Path) -> None:
    path = write(tmp_path, GAIT + "(sync -:1/3 +:0 +:0 +:0)\n")
    result = runner.invoke(app, ["program", "export", str(path), "-f", "python"])
    assert "REVERSED = (True, False, False, False)" in result.output
    assert "PHASES = (0.3333333333333333, 0.0, 0.0, 0.0)" in result.output


@pytest.mark.parametrize(
    ("text", "args", "message"),
    [
        ("(+ x\n (exp x))\nx\nx\n", [], "gait.lisp:2:3: unknown function 'exp'"),
        ("(+ x x x)\nx\nx\n", [], "gait.lisp:1:8: function '+' takes 2 arguments"),
        ("x\nx\n", [], "expected 3 programs"),
        (GAIT, ["--sync", "+:0,+:3/2,-:1/4,-:3/4"], "--sync column 7: phase must be in [0, 1)"),
        (GAIT, ["--sync", "+:0"], "--sync column 1: expected 4"),
        (GAIT, ["--function-set", "gaitlab-9"], "unknown function set 'gaitlab-9'"),
    ],
)
def test_malformed_input_exits_2_with_one_line(
    app: typer.Typer, tmp_path: Path, text: str, args: list[str], message: str
) -> None:
    path = write(tmp_path, text)
    result = runner.invoke(app, ["program", "export", str(path), *args])
    assert result.exit_code == 2
    assert message in result.stderr
    assert result.stderr.count("\n") == 1 and result.stdout == ""


def test_missing_file_exits_2(app: typer.Typer, tmp_path: Path) -> None:
    result = runner.invoke(app, ["program", "export", str(tmp_path / "nope.lisp")])
    assert result.exit_code == 2 and "cannot read" in result.stderr
