"""Taking the data away: streamed CSV and JSON lines, the champion bundle."""

from __future__ import annotations

import csv
import io
import json
import zipfile

from fastapi.testclient import TestClient

from api import exports
from tests.api.seed import Seeder


def test_generations_download_as_csv_and_json_lines(client: TestClient, seeder: Seeder) -> None:
    run_id = seeder.finished_run(generations=3)
    response = client.get(f"/runs/{run_id}/generations.csv")
    assert response.status_code == 200
    assert response.headers["content-type"].startswith("text/csv")
    assert f'filename="run-{run_id}-generations.csv"' in response.headers["content-disposition"]
    rows = list(csv.DictReader(io.StringIO(response.text)))
    assert [r["generation"] for r in rows] == ["0", "1", "2"]
    assert rows[0]["run_id"] == str(run_id) and "stats.size_mean" in rows[0]
    lines = client.get(f"/runs/{run_id}/generations.jsonl")
    assert lines.headers["content-type"] == "application/x-ndjson"
    parsed = [json.loads(line) for line in lines.text.splitlines()]
    assert [p["generation"] for p in parsed] == [0, 1, 2]
    assert parsed[1]["evaluations"] == 3


def test_evaluations_download_a_page_at_a_time(
    client: TestClient, seeder: Seeder, monkeypatch: object
) -> None:
    import db.exports

    run_id = seeder.finished_run(generations=3)
    # Pages of 2 rows: 9 evaluations take 5 SELECTs and still come out whole and in order.
    monkeypatch.setattr(db.exports, "PAGE", 2)  # type: ignore[attr-defined]
    monkeypatch.setattr(  # type: ignore[attr-defined]
        db.exports.iter_evaluations, "__kwdefaults__", {"page": 2}
    )
    rows = list(csv.DictReader(io.StringIO(client.get(f"/runs/{run_id}/evaluations.csv").text)))
    assert len(rows) == 9
    assert [r["id"] for r in rows] == sorted(r["id"] for r in rows)
    assert set(rows[0]) >= {"program_1", "reversed_FL", "phase_BR", "fitness", "distance"}
    assert rows[0]["program_1"] == "(sin x)"
    lines = client.get(f"/runs/{run_id}/evaluations.jsonl").text.splitlines()
    assert len(lines) == 9 and "result" in json.loads(lines[0])


def test_downloads_of_nothing(client: TestClient, seeder: Seeder) -> None:
    run_id = seeder.run()
    assert client.get(f"/runs/{run_id}/generations.csv").text.strip() == ",".join(
        exports.GENERATION_COLUMNS
    )
    assert client.get(f"/runs/{run_id}/evaluations.jsonl").text == ""
    assert client.get("/runs/999/generations.csv").status_code == 404
    assert client.get(f"/runs/{run_id}/generations.xml").status_code == 422


def test_the_bundle_holds_every_export(client: TestClient, seeder: Seeder) -> None:
    run_id = seeder.finished_run()
    response = client.get(f"/runs/{run_id}/champion/bundle")
    assert response.status_code == 200 and response.headers["content-type"] == "application/zip"
    names = zipfile.ZipFile(io.BytesIO(response.content)).namelist()
    stem = f"run-{run_id}-champion"
    assert sorted(names) == sorted(f"{stem}/{stem}.{s}" for s in ("c", "json", "lisp", "py"))
    assert client.get(f"/runs/{seeder.run()}/champion/bundle").status_code == 404


def test_the_openapi_declares_the_media_types(client: TestClient) -> None:
    paths = client.get("/openapi.json").json()["paths"]
    content = paths["/runs/{run_id}/generations.{fmt}"]["get"]["responses"]["200"]["content"]
    assert set(content) == {"text/csv", "application/x-ndjson"}
    bundle = paths["/runs/{run_id}/champion/bundle"]["get"]["responses"]["200"]["content"]
    assert bundle["application/zip"]["schema"]["format"] == "binary"
