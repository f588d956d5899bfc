"""The API's own documentation pages, ``/docs`` (Swagger UI) and ``/redoc`` (ReDoc), served with
their scripts and styles from the package (``service/api/vendor/``): a depot network has no
internet, and FastAPI's default pages load them from a CDN. No font or favicon is fetched from
outside either (docs/api.md, "Interactive documentation")."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from fastapi import APIRouter
from fastapi.openapi.docs import get_redoc_html, get_swagger_ui_html
from fastapi.responses import HTMLResponse
from fastapi.staticfiles import StaticFiles

VENDOR_DIR = Path(__file__).resolve().parents[1] / "vendor"
ASSETS = "/api-docs-assets"
OPENAPI_URL = "/openapi.json"

CONTENT_SECURITY_POLICY = (
    "default-src 'self'; script-src 'self' 'unsafe-inline'; style-src 'self' 'unsafe-inline'; "
    "img-src 'self' data:; font-src 'self' data:; connect-src 'self'; worker-src 'self' blob:"
)
"""The pages may load from this server only: ReDoc's footer would fetch its logo from its CDN,
and the browser refuses that here rather than waiting for a network that is not there."""

router = APIRouter(include_in_schema=False)


def _self_only(page: HTMLResponse) -> HTMLResponse:
    page.headers["Content-Security-Policy"] = CONTENT_SECURITY_POLICY
    return page


@router.get("/docs")
def swagger_ui() -> HTMLResponse:
    return _self_only(
        get_swagger_ui_html(
            openapi_url=OPENAPI_URL,
            title="Scalewatch API",
            swagger_js_url=f"{ASSETS}/swagger-ui-bundle.js",
            swagger_css_url=f"{ASSETS}/swagger-ui.css",
            swagger_favicon_url=f"{ASSETS}/favicon-32x32.png",
        )
    )


@router.get("/redoc")
def redoc() -> HTMLResponse:
    return _self_only(
        get_redoc_html(
            openapi_url=OPENAPI_URL,
            title="Scalewatch API",
            redoc_js_url=f"{ASSETS}/redoc.standalone.js",
            redoc_favicon_url=f"{ASSETS}/favicon-32x32.png",
            with_google_fonts=False,
        )
    )


def mount_assets(app: Any) -> None:
    """Serve ``service/api/vendor/`` under :data:`ASSETS`."""
    app.mount(ASSETS, StaticFiles(directory=VENDOR_DIR), name="api-docs-assets")
