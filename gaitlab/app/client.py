"""A small httpx client of the gaitlab REST API, used by the CLI (or in-process, --local)."""

from __future__ import annotations

import time
import uuid
from collections.abc import Mapping
from typing import Any

import httpx

from body.exceptions import GaitlabError

__all__ = ["ClientError", "GaitlabClient"]


class ClientError(GaitlabError):
    """A request that failed: the API's own one-line message, or why it can't be reached."""

    def __init__(self, message: str, status: int | None = None) -> None:
        super().__init__(message)
        self.status = status


# Answers after which the same submission may be sent again (with its Idempotency-Key):
# the server, or a proxy before it, did not get to decide about it.
RETRY_STATUSES = frozenset({502, 503, 504})


def _message(response: httpx.Response) -> str:
    """The one line of an error: a problem's `detail` (RFC 9457), with a render's `error`."""
    try:
        body = response.json()
    except ValueError:
        return response.text.strip()[:300] or response.reason_phrase
    if isinstance(body, dict):
        text = body.get("detail")
        if isinstance(text, str):
            extra = body.get("error")
            return f"{text}: {extra}" if isinstance(extra, str) else text
        if text is not None:
            return str(text)
    return str(body)[:300]


class GaitlabClient:
    """Blocking calls to the API at `base_url`, or to an app object in this process.

    `app` (an ASGI app, e.g. api.app.create_app(settings)) serves the requests without a
    server, against the local database: what the CLI's --local means.
    """

    def __init__(
        self,
        base_url: str = "http://127.0.0.1:8000",
        *,
        token: str | None = None,
        app: Any = None,
        timeout: float = 60.0,
    ) -> None:
        self.base_url = base_url.rstrip("/")
        self.app = app
        self.timeout = timeout
        self.headers = {"Authorization": f"Bearer {token}"} if token else {}
        self._http = (
            None
            if app is not None
            else httpx.Client(base_url=self.base_url, headers=self.headers, timeout=timeout)
        )

    def close(self) -> None:
        if self._http is not None:
            self._http.close()

    def __enter__(self) -> GaitlabClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- transport ---------------------------------------------------------------------------
    def _send(self, method: str, path: str, **kwargs: Any) -> httpx.Response:
        if self._http is not None:
            return self._http.request(method, path, **kwargs)
        import anyio

        async def call() -> httpx.Response:
            transport = httpx.ASGITransport(app=self.app)
            async with httpx.AsyncClient(
                transport=transport, base_url="http://local", headers=self.headers
            ) as client:
                response = await client.request(method, path, **kwargs)
                await response.aread()
                return response

        # In a thread of its own: the caller's thread may already run an event loop (a
        # notebook, or Playwright's sync API), and anyio.run refuses to nest in one.
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(1) as pool:
            return pool.submit(anyio.run, call).result()

    def request(
        self, method: str, path: str, *, ok: tuple[int, ...] = (200, 201, 204), **kwargs: Any
    ) -> httpx.Response:
        try:
            response = self._send(method, path, **kwargs)
        except httpx.TransportError as error:
            raise ClientError(
                f"cannot reach the API at {self.base_url} ({error}); start it with "
                "`gaitlab serve`, point --api (GAITLAB_API) at it, or use --local"
            ) from None
        if response.status_code not in ok:
            raise ClientError(
                f"{method} {path}: {response.status_code} {_message(response)}",
                response.status_code,
            )
        return response

    def _json(self, method: str, path: str, **kwargs: Any) -> Any:
        return self.request(method, path, **kwargs).json()

    # -- the API ------------------------------------------------------------------------------
    def submit(
        self,
        preset: str,
        overrides: Mapping[str, Any] | None = None,
        *,
        seed: int | None = None,
        name: str | None = None,
        idempotency_key: str | None = None,
        attempts: int = 4,
        backoff: float = 0.5,
    ) -> dict[str, Any]:
        """Submit a run once, however often the request must be sent.

        One Idempotency-Key (a fresh UUID unless given) for this submission: when the
        server cannot be reached, the answer is lost or a 502/503/504 comes back, the
        request is sent again with the same key (`attempts` in all, waiting `backoff` s,
        doubling), and the server returns the run the first delivery created.
        """
        body: dict[str, Any] = {"preset": preset, "overrides": dict(overrides or {})}
        if seed is not None:
            body["seed"] = seed
        if name is not None:
            body["name"] = name
        headers = {"Idempotency-Key": idempotency_key or str(uuid.uuid4())}
        for attempt in range(1, attempts + 1):
            try:
                response = self.request("POST", "/runs", ok=(200, 201), json=body, headers=headers)
            except ClientError as error:
                retry = error.status is None or error.status in RETRY_STATUSES
                if not retry or attempt == attempts:
                    raise
                time.sleep(backoff * 2 ** (attempt - 1))
                continue
            result: dict[str, Any] = response.json()
            return result
        raise AssertionError("unreachable")  # the loop returns or raises

    def runs(
        self, *, status: str | None = None, offset: int = 0, limit: int = 50
    ) -> dict[str, Any]:
        params: dict[str, Any] = {"offset": offset, "limit": limit}
        if status:
            params["status"] = status
        result: dict[str, Any] = self._json("GET", "/runs", params=params)
        return result

    def run(self, run_id: int) -> dict[str, Any]:
        result: dict[str, Any] = self._json("GET", f"/runs/{run_id}")
        return result

    def change(self, run_id: int, action: str, *, reason: str | None = None) -> dict[str, Any]:
        """POST /runs/{id}/pause, /resume or /cancel (with a reason kept in the run's)."""
        body = None if reason is None else {"reason": reason}
        result: dict[str, Any] = self._json("POST", f"/runs/{run_id}/{action}", json=body)
        return result

    def delete(self, run_ids: list[int]) -> dict[str, Any]:
        """DELETE /runs with {ids}: {deleted, running (refused), missing}."""
        result: dict[str, Any] = self._json("DELETE", "/runs", json={"ids": run_ids})
        return result

    def label(
        self,
        run_id: int,
        *,
        tags: list[str] | None = None,
        note: str | None = None,
        clear_note: bool = False,
    ) -> dict[str, Any]:
        """PATCH the run's tags (replaced) and/or note (`clear_note` removes it)."""
        body: dict[str, Any] = {}
        if tags is not None:
            body["tags"] = tags
        if clear_note:
            body["note"] = None
        elif note is not None:
            body["note"] = note
        result: dict[str, Any] = self._json("PATCH", f"/runs/{run_id}", json=body)
        return result

    def download(self, run_id: int, what: str, fmt: str, out: Any) -> int:
        """Stream GET /runs/{id}/{what}.{fmt} into the binary file `out`; bytes written."""
        path = f"/runs/{run_id}/{what}.{fmt}"
        if self._http is None:  # in-process: the ASGI transport reads the whole body
            content = self.request("GET", path).content
            out.write(content)
            return len(content)
        written = 0
        try:
            with self._http.stream("GET", path) as response:
                if response.status_code != 200:
                    response.read()
                    raise ClientError(
                        f"GET {path}: {response.status_code} {_message(response)}",
                        response.status_code,
                    )
                for chunk in response.iter_bytes():
                    out.write(chunk)
                    written += len(chunk)
        except httpx.TransportError as error:
            raise ClientError(f"cannot reach the API at {self.base_url} ({error})") from None
        return written

    def compare(
        self, run_ids: list[int] | None = None, *, experiment: int | None = None
    ) -> dict[str, Any]:
        """GET /compare for these runs, or for the seeds of `experiment`'s experiment."""
        params: dict[str, Any] = (
            {"experiment": experiment}
            if experiment is not None
            else {"runs": ",".join(str(i) for i in run_ids or [])}
        )
        result: dict[str, Any] = self._json("GET", "/compare", params=params)
        return result

    def generations(self, run_id: int, since: int | None = None) -> list[dict[str, Any]]:
        params = {} if since is None else {"since": since}
        items: list[dict[str, Any]] = self._json(
            "GET", f"/runs/{run_id}/generations", params=params
        )["items"]
        return items

    def champion(self, run_id: int) -> dict[str, Any]:
        result: dict[str, Any] = self._json("GET", f"/runs/{run_id}/champion")
        return result

    def export(self, run_id: int, fmt: str, *, main: bool = False) -> tuple[str, bytes]:
        """(file name the server suggests, content) of the champion in `fmt`."""
        params: dict[str, Any] = {"format": fmt}
        if main:
            params["main"] = "true"
        response = self.request("GET", f"/runs/{run_id}/champion/export", params=params)
        disposition = response.headers.get("content-disposition", "")
        name = disposition.partition("filename=")[2].strip('"') or f"run-{run_id}-champion"
        return name, response.content

    def trajectory(self, run_id: int) -> dict[str, Any] | None:
        response = self.request("GET", f"/runs/{run_id}/champion/trajectory", ok=(200, 404))
        if response.status_code == 404:
            return None
        result: dict[str, Any] = response.json()
        return result

    def video(self, run_id: int) -> httpx.Response:
        """GET: 200 (the MP4 in .content), 202 (rendering; see Retry-After), 404 (no render
        of the current champion started) or 502 (it failed); never starts a render."""
        return self.request("GET", f"/runs/{run_id}/champion/video", ok=(200, 202, 404, 502))

    def render_video(self, run_id: int) -> httpx.Response:
        """POST: start rendering the champion's video (202), or 200 when it is ready."""
        return self.request("POST", f"/runs/{run_id}/champion/video", ok=(200, 202))
