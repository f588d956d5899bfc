"""The dashboard: its static files at ``/`` and ``/dashboard/…``, and the API routes it reads.

The page itself needs no key (it holds no data); everything it shows comes from ``/api/v1`` with
the key that a person enters once (docs/dashboard.md). The files are package data
(``service/dashboard/``), the plotting library among them: the page loads nothing from
elsewhere, and its Content-Security-Policy says so.
"""

from __future__ import annotations

import json
from datetime import datetime
from importlib import resources
from pathlib import Path
from typing import Annotated, Any

from fastapi import APIRouter, Depends, Query, Request, status
from fastapi.encoders import jsonable_encoder
from fastapi.responses import FileResponse, JSONResponse
from starlette.staticfiles import StaticFiles

from service.api.deps import ERRORS, FleetReadDep, SessionDep, SettingsDep, error, require
from service.api.fields import WheelId
from service.api.schemas import ErrorBody, Me, Overview, WheelAssessment
from service.fleet import dashboard_data
from service.pipeline.ingest import Principal
from service.store.models import ApiKey, Wheel

STATIC_DIR = Path(str(resources.files("service") / "dashboard"))
CSP = (
    "default-src 'self'; script-src 'self'; style-src 'self' 'unsafe-inline'; "
    "img-src 'self' data:; connect-src 'self'; frame-ancestors 'none'; base-uri 'self'; "
    "form-action 'self'"
)
PAGE_HEADERS = {
    "Content-Security-Policy": CSP,
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "no-referrer",
    "Cache-Control": "no-cache",
}


def _plain(value: Any) -> Any:
    if isinstance(value, datetime):
        return value.isoformat().replace("+00:00", "Z")
    return jsonable_encoder(value)


class FastJSON(JSONResponse):
    """JSON of plain data and datetimes, without FastAPI's encoder walking every value (the
    overview is polled; its answer has hundreds of rows)."""

    def render(self, content: Any) -> bytes:
        return json.dumps(content, default=_plain, ensure_ascii=False, allow_nan=False).encode()


page = APIRouter(include_in_schema=False)
router = APIRouter(tags=["dashboard"])

AnyKeyDep = Annotated[Principal, Depends(require("read", "ingest", "maintenance"))]


@page.get("/")
def index() -> FileResponse:
    """The dashboard's page."""
    return FileResponse(STATIC_DIR / "index.html", media_type="text/html", headers=PAGE_HEADERS)


class DashboardFiles(StaticFiles):
    """The dashboard's scripts and styles, with the page's security headers."""

    async def get_response(self, path: str, scope: Any) -> Any:
        response = await super().get_response(path, scope)
        response.headers.update(PAGE_HEADERS)
        return response


def mount_static(app: Any) -> None:
    """Serve ``service/dashboard/`` under ``/dashboard``."""
    app.mount("/dashboard", DashboardFiles(directory=STATIC_DIR), name="dashboard")


@router.get("/me", summary="The calling key", response_model=Me, responses=ERRORS)
def me(principal: AnyKeyDep, session: SessionDep) -> dict[str, Any]:
    """The role and name of the key that calls (any valid key): what the dashboard may offer
    with it."""
    row = session.get(ApiKey, principal.key_id)
    assert row is not None
    return {"key_id": row.id, "role": row.role, "name": row.name, "prefix": row.prefix}


@router.get("/overview", summary="The overview", response_model=Overview, responses=ERRORS)
def get_overview(
    _: FleetReadDep,
    session: SessionDep,
    settings: SettingsDep,
    hours: Annotated[float, Query(gt=0, le=24 * 31, description="the window [h]")] = 24.0,
    passes: Annotated[int, Query(ge=1, le=1000, description="passes listed at most")] = 100,
    alarms: Annotated[int, Query(ge=1, le=1000, description="alarms listed at most")] = 200,
) -> JSONResponse:
    """What the dashboard's overview shows, in one answer: every station with its health in the
    window, the passes recorded or received in the window (newest first, each with its worst
    level and strictest speed limit), and the open and acknowledged alarms (worst level first)
    with the estimate's interval and the rule. ``version`` changes when any of it may have."""
    body = dashboard_data.overview(
        session,
        hours=hours,
        pass_limit=passes,
        alarm_limit=alarms,
        channel_window=settings.station_health_passes,
    )
    return FastJSON(body)


@router.get(
    "/wheels/{wheel_id:id}/assessment",
    summary="A wheel's newest assessment",
    response_model=WheelAssessment,
    responses={**ERRORS, 404: {"model": ErrorBody}},
)
def get_wheel_assessment(
    request: Request, _: FleetReadDep, session: SessionDep, wheel_id: WheelId
) -> JSONResponse:
    """The wheel's newest assessment with every field (the measured ``signature`` and its
    ``best_match`` in the library, the ``rule`` behind the restriction), the operating limit of
    its vehicle type, and the workshop's events of its wheelset (measured heights among them)."""
    wheel = session.get(Wheel, wheel_id)
    if wheel is None:
        raise error(status.HTTP_404_NOT_FOUND, "not_found", f"no wheel {wheel_id}")
    return JSONResponse(jsonable_encoder(dashboard_data.wheel_assessment(session, wheel)))
