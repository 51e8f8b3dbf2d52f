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


def test_runs_and_show_read_the_local_database(
    cli: CliRunner, seeder: Seeder, database_url: str
) -> None:
    run_id = seeder.finished_run()
    result = cli.invoke(app, ["runs", "--local", "--json"])
    assert result.exit_code == 0, result.output
    assert [r["id"] for r in json.loads(result.output)["items"]] == [run_id]
    table = cli.invoke(app, ["runs", "--local"])
    assert table.exit_code == 0 and "finished" in table.output and "2/2" in table.output
    # Which database was read, by its absolute path.
    path = str(Path(database_url.removeprefix("sqlite:///")).resolve())
    assert f"read from the database {path}" in table.output
    shown = cli.invoke(app, ["show", str(run_id), "--local"])
    assert shown.exit_code == 0
    assert "status      finished" in shown.output
    # 2 generations of 3 evaluations, 2 of each 3 from the cache, 2 s each: of the 6
    # evaluations 2 were simulated, in 4 s of driving (cache hits counted: 1.50/s).
    assert "evaluations 6 (4 cache hits, 2 simulated, 0.50 simulated/s)" in shown.output
    assert f"read from   the database {path}" in shown.output


def test_runs_count_only_simulated_evaluations_per_second(cli: CliRunner, seeder: Seeder) -> None:
    seeder.finished_run()
    table = cli.invoke(app, ["runs", "--local"])
    assert table.exit_code == 0, table.output
    assert "simulated/s" in table.output and "0.50" in table.output
    assert "1.50" not in table.output


def test_local_from_another_folder_names_the_database_and_creates_none(
    cli: CliRunner, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "var").mkdir()  # even with the data folder there, no file is made in it
    monkeypatch.chdir(elsewhere)
    monkeypatch.delenv("DATABASE_URL")
    monkeypatch.delenv("GAITLAB_HOME")
    result = cli.invoke(app, ["runs", "--local"])
    assert result.exit_code == 2
    lines = result.output.strip().splitlines()
    expected = str((elsewhere / "var" / "gaitlab.db").resolve())
    assert len(lines) == 1 and lines[0].startswith(f"error: no database at {expected}")
    assert "GAITLAB_HOME" in lines[0] and "DATABASE_URL" in lines[0]
    assert list((elsewhere / "var").iterdir()) == []


def test_an_exported_champion_evaluates_with_its_own_sync_form(
    cli: CliRunner, seeder: Seeder, tmp_path: Path
) -> None:
    """`gaitlab champion` writes the (sync ...) form; `gaitlab eval --program` reads it."""
    run_id = seeder.finished_run()
    lisp = tmp_path / "champ.lisp"
    exported = cli.invoke(app, ["champion", str(run_id), "--local", "--out", str(lisp)])
    assert exported.exit_code == 0, exported.output
    assert "(sync" in lisp.read_text()
    short = ["--duration", "0.5", "--json"]
    own = cli.invoke(app, ["eval", "--program", str(lisp), *short])
    assert own.exit_code == 0, own.output
    spec = "+:0,+:1/2,-:1/4,-:3/4"  # the seeded champion's sync (tests.api.seed.CHAMPION)
    given = cli.invoke(app, ["eval", "--program", str(lisp), "--sync", spec, *short])
    assert json.loads(own.stdout)["fitness"] == json.loads(given.stdout)["fitness"]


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


def test_a_run_with_an_evaluation_budget_shows_its_evaluations_against_it(
    cli: CliRunner, seeder: Seeder
) -> None:
    from tests.api.seed import tiny_config

    run_id = seeder.run(tiny_config(generations=1000, max_evaluations=12))
    assert seeder.claim() == run_id
    seeder.generation(run_id, 0)  # 3 evaluations
    table = cli.invoke(app, ["runs", "--local"])
    assert table.exit_code == 0, table.output
    assert "3/12 evals" in table.output and "1/1000" not in table.output
    shown = cli.invoke(app, ["show", str(run_id), "--local"])
    assert "generation  1 of 1000 (ends at 12 evaluations: 3/12 evals)" in shown.output
