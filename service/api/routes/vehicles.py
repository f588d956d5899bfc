"""``/api/v1/vehicles`` and ``/api/v1/wheels``: the fleet, wheel histories, wheelset events."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Query, Request, status
from fastapi.encoders import jsonable_encoder
from fastapi.responses import JSONResponse, Response
from sqlalchemy import select

from service.api.csvout import CSV_CONTENT, csv_response, wants_csv
from service.api.deps import ERRORS, FleetReadDep, MaintenanceDep, SessionDep, error
from service.api.fields import VehiclePath, WheelId
from service.api.schemas import ErrorBody, EventIn, EventOut, VehicleOut, WheelHistory, WheelOut
from service.fleet import vehicles
from service.store.db import utcnow
from service.store.models import AuditEvent, Vehicle, Wheel, WheelsetEvent

router = APIRouter(tags=["fleet"])
NOT_FOUND: dict[int | str, dict[str, Any]] = {404: {"model": ErrorBody}}

VEHICLE_CSV = (
    "vehicle_id vehicle_type wheel_id axle side history level defect height_mm "
    "height_interval_mm p_exceeds speed_limit_kmh recorded_at station_id pass_id alarm_id "
    "alarm_state"
).split()


def _vehicle(session: SessionDep, vehicle_id: str) -> Vehicle:
    vehicle = vehicles.find_vehicle(session, vehicle_id)
    if vehicle is None:
        raise error(status.HTTP_404_NOT_FOUND, "not_found", f"no vehicle {vehicle_id}")
    return vehicle


def _wheel(session: SessionDep, wheel_id: int) -> Wheel:
    wheel = session.get(Wheel, wheel_id)
    if wheel is None:
        raise error(status.HTTP_404_NOT_FOUND, "not_found", f"no wheel {wheel_id}")
    return wheel


def _vehicle_csv(report: dict[str, Any]) -> Response:
    rows = []
    for wheel in report["wheels"]:
        latest = wheel["latest"] or {}
        alarm = wheel["alarm"] or {}
        rows.append(
            {
                "vehicle_id": report["vehicle_id"],
                "vehicle_type": report["vehicle_type"],
                "wheel_id": wheel["id"],
                "axle": wheel["axle"],
                "side": wheel["side"],
                "history": wheel["history"],
                **{k: latest.get(k) for k in VEHICLE_CSV[6:14]},
                "alarm_id": alarm.get("id"),
                "alarm_state": alarm.get("state"),
            }
        )
    name = f"vehicle-{report['vehicle_id'] or report['id']}.csv"
    return csv_response(rows, VEHICLE_CSV, name)


@router.get(
    "/vehicles/{vehicle_id}",
    summary="A vehicle and every wheel",
    response_model=VehicleOut,
    responses={**ERRORS, **NOT_FOUND, **CSV_CONTENT},
)
def get_vehicle(
    request: Request, _: FleetReadDep, session: SessionDep, vehicle_id: VehiclePath
) -> Any:
    """Every wheel (its latest estimate and alarm), the worst level, the strictest speed
    restriction, when and where last seen. ``{vehicle_id}`` is the vehicle's id as the stations
    report it (or the service's number of a vehicle without one). ``Accept: text/csv``: one row
    per wheel."""
    report = vehicles.vehicle_report(session, _vehicle(session, vehicle_id))
    if wants_csv(request):
        return _vehicle_csv(report)
    return JSONResponse(jsonable_encoder(VehicleOut.model_validate(report)))


@router.post(
    "/vehicles/{vehicle_id}/events",
    summary="Record a wheelset event",
    status_code=status.HTTP_201_CREATED,
    response_model=EventOut,
    responses={**ERRORS, **NOT_FOUND, 422: {"model": ErrorBody}},
)
def add_event(
    principal: MaintenanceDep, session: SessionDep, vehicle_id: VehiclePath, body: EventIn
) -> dict[str, Any]:
    """A wheelset ``replaced`` or ``reprofiled`` (both wheels of the axle, or ``side``) starts a
    new history of its wheels and closes their alarms; ``measured`` keeps a workshop measurement
    of one wheel beside our estimates (``GET /accuracy``)."""
    vehicle = _vehicle(session, vehicle_id)
    if body.at is not None and body.at.tzinfo is None:
        raise error(422, "naive_time", "at needs a time zone (e.g. Z)")
    if body.kind == "measured":
        if body.side is None or body.measured_height_mm is None:
            raise error(422, "invalid_event", "a measured event needs side and measured_height_mm")
    elif body.measured_height_mm is not None:
        raise error(422, "invalid_event", f"a {body.kind} event has no measured_height_mm")
    event = vehicles.record_event(
        session,
        vehicle,
        kind=body.kind,
        axle=body.axle,
        side=body.side,
        at=body.at or utcnow(),
        measured_height_mm=body.measured_height_mm,
        note=body.note,
        key_id=principal.key_id,
    )
    session.add(
        AuditEvent(
            api_key_id=principal.key_id,
            role=principal.role,
            action=f"wheelset.{body.kind}",
            detail={"vehicle_id": vehicle.id, "axle": body.axle, "side": body.side},
        )
    )
    session.commit()
    return vehicles.event_out(event, vehicle)


@router.get(
    "/vehicles/{vehicle_id}/events",
    summary="The wheelset events of a vehicle",
    response_model=list[EventOut],
    responses={**ERRORS, **NOT_FOUND},
)
def list_events(
    _: FleetReadDep, session: SessionDep, vehicle_id: VehiclePath
) -> list[dict[str, Any]]:
    """Every event of the vehicle, oldest first."""
    vehicle = _vehicle(session, vehicle_id)
    events = session.scalars(
        select(WheelsetEvent)
        .where(WheelsetEvent.vehicle_id == vehicle.id)
        .order_by(WheelsetEvent.at, WheelsetEvent.id)
    ).all()
    return [vehicles.event_out(e, vehicle) for e in events]


@router.get(
    "/wheels/{wheel_id:id}",
    summary="A wheel",
    response_model=WheelOut,
    responses={**ERRORS, **NOT_FOUND},
)
def get_wheel(_: FleetReadDep, session: SessionDep, wheel_id: WheelId) -> dict[str, Any]:
    """The wheel, its latest estimate in its current history, and its alarm."""
    return vehicles.wheel_summary(session, _wheel(session, wheel_id))


@router.get(
    "/wheels/{wheel_id:id}/history",
    summary="A wheel's estimates across passes",
    response_model=WheelHistory,
    responses={**ERRORS, **NOT_FOUND},
)
def get_wheel_history(
    _: FleetReadDep,
    session: SessionDep,
    wheel_id: WheelId,
    all_histories: Annotated[
        bool,
        Query(alias="all", description="also the passes before a wheelset replaced/reprofiled"),
    ] = False,
) -> dict[str, Any]:
    """The current history (passes since the wheelset was last replaced or reprofiled), the
    trend in mm per month and per 100 passes (least squares, from 3 estimates; per month once
    they span a day), how often and where the wheel was seen."""
    return vehicles.wheel_history(session, _wheel(session, wheel_id), all_histories)
