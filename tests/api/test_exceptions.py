"""The backends' errors become the API's: the same message under the status of its kind."""

from __future__ import annotations

import pytest

from api import exceptions as api_errors
from dispatch import exceptions as dispatch_errors


@pytest.mark.parametrize(
    ("error", "kind", "status"),
    [
        (dispatch_errors.JobFailed("the job failed: ValueError: x"), api_errors.BadGateway, 502),
        (dispatch_errors.JobTimeout("did not finish within 2 s"), api_errors.GatewayTimeout, 504),
        (dispatch_errors.QueueUnavailable("redis unreachable: no"), api_errors.Unavailable, 503),
        (dispatch_errors.DispatchError("something else"), api_errors.BadGateway, 502),
    ],
)
def test_each_dispatch_error_maps_to_one_status(
    error: dispatch_errors.DispatchError, kind: type[api_errors.ApiError], status: int
) -> None:
    translated = api_errors.from_dispatch(error)
    assert type(translated) is kind and translated.status_code == status
    assert translated.body("/evaluate") == {
        "type": "about:blank",
        "title": translated.body()["title"],
        "status": status,
        "detail": str(error),
        "instance": "/evaluate",
    }
