"""The dashboard's routes over TestClient: the page, its files, the vendored chart library."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

import api.dashboard as dashboard

pytestmark = pytest.mark.slow  # a real server and Chromium

HTML = {"Accept": "text/html,application/xhtml+xml,*/*;q=0.8"}


def test_a_browser_gets_the_page_and_other_clients_the_json_pointer(client: TestClient) -> None:
    page = client.get("/", headers=HTML)
    assert page.status_code == 200
    assert page.headers["content-type"].startswith("text/html")
    assert '<script type="module" src="/static/app.js">' in page.text
    pointer = client.get("/", headers={"Accept": "application/json"}).json()
    assert pointer["docs"] == "/docs" and pointer["dashboard"] == "/"


def test_the_page_loads_nothing_from_outside(client: TestClient) -> None:
    for name in ("index.html", "app.js", "charts.js", "style.css"):
        text = (dashboard.STATIC / name).read_text()
        assert "http://" not in text and "https://" not in text, name
        assert "//cdn" not in text and "@import" not in text, name


def test_static_files_are_served_and_revalidated(client: TestClient) -> None:
    script = client.get("/static/app.js")
    assert script.status_code == 200
    assert "javascript" in script.headers["content-type"]
    assert script.headers["cache-control"] == "no-cache"
    assert client.get("/static/nothing.js").status_code == 404


@pytest.mark.skipif(
    not (dashboard.NODE_MODULES / "uplot" / "dist" / "uPlot.esm.js").is_file(),
    reason="uPlot is not installed: run `npm ci` (make setup does)",
)
def test_the_chart_library_is_served_from_where_npm_installed_it(client: TestClient) -> None:
    installed = dashboard.NODE_MODULES / "uplot" / "dist" / "uPlot.esm.js"
    script = client.get("/vendor/uplot/uPlot.esm.js")
    assert script.status_code == 200
    assert script.content == installed.read_bytes()
    assert "javascript" in script.headers["content-type"]
    assert client.get("/vendor/uplot/uPlot.min.css").headers["content-type"].startswith("text/css")


def test_a_missing_library_is_a_404_that_says_how_to_install_it(
    make_client: Callable[..., TestClient], monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    monkeypatch.setattr(dashboard, "NODE_MODULES", tmp_path / "node_modules")
    missing = make_client().get("/vendor/uplot/uPlot.esm.js")
    assert missing.status_code == 404
    assert "npm ci" in missing.json()["detail"]


@pytest.mark.parametrize(
    "path", ["/vendor/uplot/package.json", "/vendor/uplot/..%2F..%2Fpackage.json", "/vendor/x/y.js"]
)
def test_only_the_listed_library_files_are_served(client: TestClient, path: str) -> None:
    assert client.get(path).status_code == 404


def test_the_dashboard_is_not_part_of_the_api_document(client: TestClient) -> None:
    paths = client.get("/openapi.json").json()["paths"]
    assert "/" not in paths and not any(p.startswith(("/vendor", "/static")) for p in paths)
