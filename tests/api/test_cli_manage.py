"""`gaitlab pause|resume|cancel|delete|tag|export|compare` in --local mode."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from gaitlab.cli.main import app
from tests.api.seed import Seeder
from tests.api.test_cli import cli  # noqa: F401  (the fixture)


def _ok(runner: CliRunner, *args: str) -> str:
    result = runner.invoke(app, list(args))
    assert result.exit_code == 0, result.output
    return result.output


def test_pause_resume_cancel(cli: CliRunner, seeder: Seeder) -> None:  # noqa: F811
    run_id = str(seeder.run())
    assert "paused" in _ok(cli, "pause", run_id, "--local", "--reason", "later")
    assert "queued" in _ok(cli, "resume", run_id, "--local")
    assert "cancelled" in _ok(cli, "cancel", run_id, "--local")
    refused = cli.invoke(app, ["resume", run_id, "--local"])
    assert refused.exit_code == 2 and "409" in refused.output


def test_delete_several_and_say_what_was_refused(cli: CliRunner, seeder: Seeder) -> None:  # noqa: F811
    running, queued = seeder.run(), seeder.run()
    seeder.claim()
    result = cli.invoke(app, ["delete", str(queued), str(running), "999", "--local"])
    assert result.exit_code == 1
    assert f"deleted {queued}" in result.output
    assert f"refused (running; pause or cancel first) {running}" in result.output
    assert "no such run 999" in result.output


def test_tag_adds_removes_and_notes(cli: CliRunner, seeder: Seeder) -> None:  # noqa: F811
    run_id = str(seeder.run())
    out = _ok(cli, "tag", run_id, "--local", "--add", "a", "--add", "b", "--note", "hi")
    assert "tags: a b" in out and "note: hi" in out
    out = _ok(cli, "tag", run_id, "--local", "--remove", "a", "--note", "")
    assert "tags: b" in out and "note:" not in out
    shown = json.loads(_ok(cli, "show", run_id, "--local", "--json"))
    assert (shown["tags"], shown["note"]) == (["b"], None)


def test_export_writes_csv_and_jsonl(cli: CliRunner, seeder: Seeder, tmp_path: Path) -> None:  # noqa: F811
    run_id = str(seeder.finished_run(generations=2))
    out = tmp_path / "g.csv"
    assert "wrote" in _ok(cli, "export", run_id, "--local", "--out", str(out))
    assert [r["generation"] for r in csv.DictReader(io.StringIO(out.read_text()))] == ["0", "1"]
    lines = _ok(cli, "export", run_id, "--local", "--what", "evaluations", "--format", "jsonl")
    assert len(lines.strip().splitlines()) == 6
    bad = cli.invoke(app, ["export", run_id, "--local", "--format", "xml"])
    assert bad.exit_code == 2 and "unknown format 'xml'" in bad.output


def test_compare_writes_a_png(cli: CliRunner, seeder: Seeder, tmp_path: Path) -> None:  # noqa: F811
    a, b = seeder.finished_run(), seeder.finished_run()
    out = tmp_path / "compare.png"
    text = _ok(cli, "compare", str(a), str(b), "--local", "--out", str(out))
    assert f"runs {a} {b}" in text and out.read_bytes()[:4] == b"\x89PNG"
    assert cli.invoke(app, ["compare", "--local"]).exit_code == 2


@pytest.mark.parametrize(
    "command", ["pause", "resume", "cancel", "delete", "tag", "export", "compare"]
)
def test_each_command_explains_itself(cli: CliRunner, command: str) -> None:  # noqa: F811
    result = cli.invoke(app, [command, "--help"], env={"COLUMNS": "200"})
    assert result.exit_code == 0
    assert "Example:" in result.output and f"gaitlab {command}" in result.output
