"""The README says what the code does: every setting in its configuration table, every
endpoint in its table, and a first REST example that starts a small run, not a long one."""

from __future__ import annotations

import json
import re

from fastapi.testclient import TestClient

from core.settings import Settings
from tests.scheduler.fleet import ROOT

README = (ROOT / "README.md").read_text()


def _table(header: str) -> str:
    start = README.index(header)
    return README[start : README.index("\n\n", start)]


def test_every_setting_is_in_the_configuration_table() -> None:
    table = _table("| variable | default | meaning |")
    rows = {line.split("|")[1].strip().strip("`") for line in table.splitlines()[2:]}
    variables = {field.alias for field in Settings.model_fields.values()}
    assert "GAITLAB_API" in variables
    assert variables <= rows, sorted(variables - rows)


def test_every_endpoint_is_in_the_endpoint_table(client: TestClient) -> None:
    table = _table("| endpoint | success | errors |")
    for path in client.get("/openapi.json").json()["paths"]:
        readable = path.replace("{run_id}", "{id}").split(".{")[0]
        last = "/" + readable.rsplit("/", 1)[1]
        assert readable in table or last in table, path


def test_the_first_rest_example_starts_a_small_run() -> None:
    curl = README[README.index("curl -X POST localhost:8000/runs") :]
    body = json.loads(re.search(r"-d '(\{.*?\})'", curl, re.S).group(1))  # type: ignore[union-attr]
    assert body["preset"] == "demo"
    assert body["overrides"]["generations"] <= 10
