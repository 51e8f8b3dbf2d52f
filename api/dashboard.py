"""The dashboard: the single page at `/`, its static files, and the chart library from npm."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from fastapi import APIRouter, FastAPI, Request
from fastapi.responses import FileResponse, JSONResponse, Response
from fastapi.staticfiles import StaticFiles

from api.exceptions import NotFound

__all__ = ["NODE_MODULES", "STATIC", "VENDOR_FILES", "install", "router"]

STATIC = Path(__file__).resolve().parent / "static"
# Where `npm ci` (make setup) installs package.json's dependencies: the repository root.
NODE_MODULES = Path(__file__).resolve().parent.parent / "node_modules"
# The files the page may ask for, by package: nothing else under node_modules is served.
VENDOR_FILES: dict[str, dict[str, str]] = {
    "uplot": {
        "uPlot.esm.js": "text/javascript; charset=utf-8",
        "uPlot.min.css": "text/css; charset=utf-8",
    },
}
# The page's own files change with the code; let the browser revalidate them every time.
_REVALIDATE = {"Cache-Control": "no-cache"}

router = APIRouter(include_in_schema=False)


def _wants_html(request: Request) -> bool:
    # A browser asks for text/html; API clients (curl, httpx: */*) keep the JSON pointer.
    return "text/html" in request.headers.get("accept", "")


@router.get("/", response_model=None)
def root(request: Request) -> Response:
    """The dashboard for browsers; a pointer to the API's documents for everyone else."""
    if _wants_html(request):
        return FileResponse(STATIC / "index.html", headers=_REVALIDATE)
    body: dict[str, Any] = {
        "name": "gaitlab",
        "dashboard": "/",
        "docs": "/docs",
        "openapi": "/openapi.json",
        "runs": "/runs",
    }
    return JSONResponse(body)


@router.get("/vendor/{package}/{name}", response_model=None)
def vendor(package: str, name: str) -> Response:
    """A file of a browser library as installed by npm (see VENDOR_FILES); 404 if absent."""
    media = VENDOR_FILES.get(package, {}).get(name)
    if media is None:
        raise NotFound(f"no vendored file {package}/{name}")
    # Read at request time, from where npm put it: the library is never copied into the repo.
    path = NODE_MODULES / package / "dist" / name
    if not path.is_file():
        raise NotFound(
            f"{package} is not installed ({path} is missing): run `npm ci` at the "
            "repository root (make setup does); the dashboard works without its charts"
        )
    return FileResponse(path, media_type=media, headers={"Cache-Control": "max-age=3600"})


class _Static(StaticFiles):
    """The page's modules and styles, revalidated on every load (no stale code after a pull)."""

    def file_response(self, *args: Any, **kwargs: Any) -> Response:
        response = super().file_response(*args, **kwargs)
        response.headers.update(_REVALIDATE)
        return response


def install(app: FastAPI) -> None:
    """Mount the dashboard's routes and static files on `app`."""
    app.include_router(router)
    app.mount("/static", _Static(directory=STATIC), name="static")
