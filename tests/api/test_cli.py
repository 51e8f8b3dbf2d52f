"""The API's CLI commands in --local mode (in-process, on the test database) and their
one-line errors; against a real server they run in test_e2e.py."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from gaitlab.cli.main import app
from tests.api.seed import CHAMPION, Seeder


@pytest.fixture
def cli(database_url: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> CliRunner:
    monkeypatch.setenv("DATABASE_URL", database_url)
    monkeypatch.setenv("GAITLAB_HOME", str(tmp_path / "home"))
    monkeypatch.delenv("REDIS_URL", raising=False)
    monkeypatch.delenv("GAITLAB_API_TOKEN", raising=False)
    # Nothing listens there: a command that forgets --local fails to connect.
    monkeypatch.setenv("GAITLAB_API", "http://127.0.0.1:9")
    return CliRunner()


def test_runs_and_show_read_the_local_database(cli: CliRunner, seeder: Seeder) -> None:
    run_id = seeder.finished_run()
    result = cli.invoke(app, ["runs", "--local", "--json"])
    assert result.exit_code == 0, result.output
    assert [r["id"] for r in json.loads(result.output)["items"]] == [run_id]
    table = cli.invoke(app, ["runs", "--local"])
    assert table.exit_code == 0 and "finished" in table.output and "2/2" in table.output
    shown = cli.invoke(app, ["show", str(run_id), "--local"])
    assert shown.exit_code == 0
    assert "status      finished" in shown.output
    assert "evaluations 6 (4 cache hits), 1.50/s" in shown.output


def test_champion_exports_to_stdout_and_to_a_file(
    cli: CliRunner, seeder: Seeder, tmp_path: Path
) -> None:
    run_id = seeder.finished_run()
    lisp = cli.invoke(app, ["champion", str(run_id), "--local"])
    assert lisp.exit_code == 0
    assert all(program in lisp.output for program in CHAMPION["programs"])
    out = tmp_path / "gait.c"
    result = cli.invoke(
        app, ["champion", str(run_id), "--local", "--format", "c", "--out", str(out)]
    )
    assert result.exit_code == 0 and out.read_text().startswith("/* Gait exported by gaitlab")


def test_report_writes_the_figures(cli: CliRunner, seeder: Seeder, tmp_path: Path) -> None:
    run_id = seeder.finished_run(generations=2)
    out = tmp_path / "figures"
    result = cli.invoke(app, ["report", str(run_id), "--local", "--out", str(out)])
    assert result.exit_code == 0, result.output
    names = sorted(p.name for p in out.iterdir())
    kinds = ("evaluations", "fitness", "trajectory", "tree-size")
    assert names == [f"run-{run_id}-{kind}.png" for kind in kinds]
    for path in out.iterdir():
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_report_of_a_run_without_generations_says_so(cli: CliRunner, seeder: Seeder) -> None:
    run_id = seeder.run()
    result = cli.invoke(app, ["report", str(run_id), "--local", "--out", "unused"])
    assert result.exit_code == 2
    assert "no completed generation yet" in result.output


def test_errors_are_one_line_and_exit_2(cli: CliRunner) -> None:
    cases = [
        (["show", "999", "--local"], "error: GET /runs/999: 404 no run 999"),
        (["champion", "1", "--local", "--format", "rust"], "error: unknown format 'rust'"),
        (["submit", "demo", "--set", "novalue"], "error: override 'novalue': expected KEY=VALUE"),
        (["runs"], "error: cannot reach the API at http://127.0.0.1:9"),
        (["replay", "1", "--video", "x.mp4"], "error: cannot reach the API"),
        (["report", "--local"], "error: give a RUN_ID, or --reproduction DIR"),
        (["report", "--reproduction", "nowhere"], "error: nowhere/results.json does not exist"),
    ]
    for args, start in cases:
        result = cli.invoke(app, args)
        assert result.exit_code == 2, (args, result.output)
        lines = result.output.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(start), (args, result.output)


def test_every_command_explains_itself_with_an_example(cli: CliRunner) -> None:
    for command in ("serve", "submit", "runs", "show", "champion", "replay", "report"):
        result = cli.invoke(app, [command, "--help"], env={"COLUMNS": "200"})
        assert result.exit_code == 0
        assert "Example:" in result.output and f"gaitlab {command}" in result.output, command
