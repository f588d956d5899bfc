"""``/api/v1/stations``: a station's own health (its pad-load channels over its recent passes)."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Path, Query, status

from service.api.deps import ERRORS, FleetReadDep, SessionDep, SettingsDep, error
from service.api.fields import IDENTIFIER_PATTERN
from service.api.schemas import ErrorBody, StationHealthOut
from service.fleet.station_health import station_health
from service.store.models import STATION_ID_LENGTH, Station

router = APIRouter(prefix="/stations", tags=["stations"])

StationPath = Annotated[
    str,
    Path(
        min_length=1,
        max_length=STATION_ID_LENGTH,
        pattern=IDENTIFIER_PATTERN,
        description="the station's id as its recordings name it",
    ),
]


@router.get(
    "/{station_id}/health",
    summary="A station's own health",
    response_model=StationHealthOut,
    responses={**ERRORS, 404: {"model": ErrorBody}},
)
def get_station_health(
    _: FleetReadDep,
    session: SessionDep,
    settings: SettingsDep,
    station_id: StationPath,
    passes: Annotated[
        int, Query(ge=1, le=100, description="the recent assessed passes the history shows")
    ] = 10,
) -> dict[str, Any]:
    """The station's status (``ok``, ``degraded``, ``failing``, ``silent``), since when and why
    (the channels named), each pad-load channel's latest state (the detector's flags and
    figures: noise floor, offset, drift, response) and its states over the last ``passes``
    assessed passes, and those passes' quality. ``SCALEWATCH_STATION_HEALTH_PASSES`` and
    ``SCALEWATCH_STATION_EXPECTED_INTERVAL_S`` set the rules (docs/api.md)."""
    station = session.get(Station, station_id)
    if station is None:
        raise error(status.HTTP_404_NOT_FOUND, "not_found", f"no station {station_id}")
    return station_health(
        session,
        station,
        window=settings.station_health_passes,
        expected_interval_s=settings.station_expected_interval_s,
        history=passes,
    )
