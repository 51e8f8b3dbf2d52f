"""Dashboard fixtures: one headless Chromium per test session, a fresh page per test."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest

# The API tests' TestClient fixtures (a migrated SQLite database in tmp_path), reused.
from tests.api.conftest import client, database_url, make_client  # noqa: F401
from tests.dashboard.browser import (
    CHROMIUM,
    CHROMIUM_ARGS,
    SCREENSHOTS,
    ConsoleLog,
    chromium_missing,
)


@pytest.fixture(scope="session")
def browser() -> Iterator[Any]:
    """Debian's chromium driven by Playwright (Playwright's own browser download is not used)."""
    missing = chromium_missing()
    if missing:
        pytest.fail(missing)
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        chromium = playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        yield chromium
        chromium.close()


@pytest.fixture
def console() -> ConsoleLog:
    return ConsoleLog()


@pytest.fixture
def context(browser: Any) -> Iterator[Any]:
    ctx = browser.new_context(viewport={"width": 1366, "height": 900}, accept_downloads=True)
    yield ctx
    ctx.close()


@pytest.fixture
def page(context: Any, console: ConsoleLog) -> Any:
    """A page whose console errors and uncaught exceptions are collected in `console`."""
    page = context.new_page()
    page.set_default_timeout(20_000)
    console.attach(page)
    return page


@pytest.fixture(scope="session")
def screenshots() -> Any:
    SCREENSHOTS.mkdir(parents=True, exist_ok=True)
    return SCREENSHOTS
