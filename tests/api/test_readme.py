"""The README and docs/ say what the code does: every setting in docs/cli.md's configuration
table, every endpoint in docs/api.md's table, a first REST example that starts a small run,
and links that lead somewhere."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from core.settings import Settings
from tests.scheduler.fleet import ROOT

README = (ROOT / "README.md").read_text()
DOCS = ROOT / "docs"


def _table(text: str, header: str) -> str:
    start = text.index(header)
    return text[start : text.index("\n\n", start)]


def test_every_setting_is_in_the_configuration_table() -> None:
    table = _table((DOCS / "cli.md").read_text(), "| variable | default | meaning |")
    rows = {line.split("|")[1].strip().strip("`") for line in table.splitlines()[2:]}
    variables = {field.alias for field in Settings.model_fields.values()}
    assert "GAITLAB_API" in variables
    assert variables <= rows, sorted(variables - rows)


def test_every_endpoint_is_in_the_endpoint_table(client: TestClient) -> None:
    table = _table((DOCS / "api.md").read_text(), "| endpoint | success | errors |")
    for path in client.get("/openapi.json").json()["paths"]:
        readable = path.replace("{run_id}", "{id}").split(".{")[0]
        last = "/" + readable.rsplit("/", 1)[1]
        assert readable in table or last in table, path


@pytest.mark.parametrize("page", ["README.md", "docs/api.md"])
def test_the_first_rest_example_starts_a_small_run(page: str) -> None:
    text = (ROOT / page).read_text()
    curl = text[text.index("curl -X POST localhost:8000/runs") :]
    body = json.loads(re.search(r"-d '(\{.*?\})'", curl, re.S).group(1))  # type: ignore[union-attr]
    assert body["preset"] == "demo"
    assert body["overrides"]["generations"] <= 10


def test_the_readme_is_a_first_page() -> None:
    assert len(README.splitlines()) <= 250
    for command in ("make run", "make test"):
        assert f"\n{command} " in README, command


@pytest.mark.parametrize(
    "page", ["README.md", *sorted(p.relative_to(ROOT).as_posix() for p in DOCS.glob("*.md"))]
)
def test_every_relative_link_leads_to_a_file(page: str) -> None:
    path = ROOT / page
    for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", path.read_text()):
        if "://" in target:
            continue
        assert (path.parent / target).exists(), f"{page}: {target}"


def test_the_readme_links_every_page_of_docs() -> None:
    linked = {Path(t).name for t in re.findall(r"\]\(docs/([^)#\s]+)\)", README)}
    pages = {p.name for p in DOCS.glob("*.md")}
    assert pages <= linked, sorted(pages - linked)


@pytest.mark.parametrize("page", ["README.md", "docs/cli.md"])
def test_the_presets_table_says_what_each_preset_sets(page: str) -> None:
    from core.presets import PRESETS, build_preset

    table = _table(
        (ROOT / page).read_text(), "| preset | robot | task | EA-f | EA-s | generations |"
    )
    rows = {}
    for line in table.splitlines()[2:]:
        name, robot, _, programs, sync, generations = (
            c.strip() for c in line.strip("|").split("|")
        )
        rows[name.strip("`")] = (robot, programs, sync, generations)
    assert set(rows) == set(PRESETS)
    for name, (robot, programs, sync, generations) in rows.items():
        config = build_preset(name)
        evolution = config.evolution
        assert robot == config.robot.kind, name
        assert programs == str(evolution.programs.population), name
        assert sync == (str(evolution.sync.population) if evolution.sync.enabled else "disabled")
        assert generations == str(evolution.generations), name
