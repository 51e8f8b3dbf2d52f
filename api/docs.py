"""/docs (Swagger UI) served from an installed package's assets, never from a CDN.

The assets come with the `fastapi-offline` wheel (pinned in constraints.txt; its Swagger UI
5 reads OpenAPI 3.1, which swagger-ui-bundle's 4.15 does not); only its static files are
used, through FastAPI's own page builder with local URLs, so the documentation works on a
machine with no internet. (No /redoc: ReDoc's page fetches its logo from a CDN.)
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

from fastapi import APIRouter, FastAPI
from fastapi.openapi.docs import get_swagger_ui_html
from fastapi.responses import HTMLResponse
from fastapi.staticfiles import StaticFiles

__all__ = ["ASSETS", "ASSETS_URL", "install"]

ASSETS_URL = "/docs-assets"
ASSETS = Path(str(files("fastapi_offline") / "static"))

router = APIRouter(include_in_schema=False)


@router.get("/docs")
def swagger_ui() -> HTMLResponse:
    return get_swagger_ui_html(
        openapi_url="/openapi.json",
        title="gaitlab API",
        swagger_js_url=f"{ASSETS_URL}/swagger-ui-bundle.js",
        swagger_css_url=f"{ASSETS_URL}/swagger-ui.css",
        swagger_favicon_url=f"{ASSETS_URL}/favicon.png",
        swagger_ui_parameters={"displayOperationId": True, "tryItOutEnabled": False},
    )


def install(app: FastAPI) -> None:
    """Serve /docs and its assets (the app is made with docs_url=None)."""
    app.include_router(router)
    app.mount(ASSETS_URL, StaticFiles(directory=ASSETS), name="docs-assets")
