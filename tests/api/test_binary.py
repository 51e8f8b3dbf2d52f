"""The downloads (the champion's bundle, its video) are documented as binary under their own
type and application/octet-stream, and served as the latter to a client asking for it."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient

from api.binary import OCTET_STREAM
from tests.api.seed import Seeder


@pytest.mark.parametrize(
    "path", ["/runs/{run_id}/champion/bundle", "/runs/{run_id}/champion/video"]
)
def test_downloads_are_documented_as_binary_octet_streams(client: TestClient, path: str) -> None:
    content = client.get("/openapi.json").json()["paths"][path]["get"]["responses"]["200"]
    own = "application/zip" if path.endswith("bundle") else "video/mp4"
    # Its own type first (what it is sent as), then the one generic clients read as bytes.
    assert list(content["content"]) == [own, OCTET_STREAM]
    for media in content["content"].values():
        assert media["schema"] == {"type": "string", "format": "binary"}


@pytest.mark.parametrize(
    ("accept", "served"),
    [
        (None, "application/zip"),
        ("*/*", "application/zip"),
        ("application/zip", "application/zip"),
        (OCTET_STREAM, OCTET_STREAM),
        (f"{OCTET_STREAM};q=0.5, application/zip", "application/zip"),
        (f"application/zip;q=0.2, {OCTET_STREAM}", OCTET_STREAM),
    ],
)
def test_the_bundle_is_served_as_octet_stream_when_asked(
    client: TestClient, seeder: Seeder, accept: str | None, served: str
) -> None:
    run_id = seeder.finished_run()
    headers = {} if accept is None else {"Accept": accept}
    response = client.get(f"/runs/{run_id}/champion/bundle", headers=headers)
    assert response.status_code == 200, response.text
    assert response.headers["content-type"] == served
    assert response.content[:2] == b"PK"
    assert "attachment" in response.headers["content-disposition"]
