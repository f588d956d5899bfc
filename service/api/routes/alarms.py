"""``/api/v1/alarms``: wheels at watch, exceeds or unknown, and their lifecycle; ``/accuracy``."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any

from fastapi import APIRouter, Query, Request, status
from fastapi.encoders import jsonable_encoder
from fastapi.responses import JSONResponse
from sqlalchemy import func, select
from sqlalchemy.orm import Session

from service.api.csvout import CSV_CONTENT, csv_response, wants_csv
from service.api.deps import (
    ERRORS,
    FleetReadDep,
    MaintenanceDep,
    SessionDep,
    SettingsDep,
    error,
)
from service.api.fields import AlarmId, Offset, StationId, Time, VehicleId, next_link
from service.api.schemas import (
    Accuracy,
    AlarmAck,
    AlarmClose,
    AlarmDetail,
    AlarmOut,
    AlarmPage,
    AlarmState,
    ErrorBody,
    Level,
)
from service.fleet import alarms, vehicles
from service.store.models import Alarm, AlarmEvent, ApiKey, AuditEvent, Vehicle, Wheel

router = APIRouter(tags=["alarms"])
NOT_FOUND: dict[int | str, dict[str, Any]] = {404: {"model": ErrorBody}}
CONFLICT: dict[int | str, dict[str, Any]] = {409: {"model": ErrorBody}}

ALARM_COLUMNS = list(AlarmOut.model_fields)


def _names(session: Session) -> dict[int, str]:
    return {k.id: k.name or f"{k.prefix}…" for k in session.scalars(select(ApiKey))}


def alarm_out(
    alarm: Alarm, wheel: Wheel, vehicle: Vehicle, names: dict[int, str]
) -> dict[str, Any]:
    def name(key_id: int | None) -> str | None:
        return None if key_id is None else names.get(key_id, f"key {key_id}")

    fields = (
        "id state level worst_level height_mm speed_limit_kmh station_id first_pass_id "
        "last_pass_id opened_at last_seen_at acknowledged_at closed_at close_reason note "
        "reopened updated_at"
    ).split()
    return {name: getattr(alarm, name) for name in fields} | {
        "url": vehicles.alarm_url(alarm.id),
        "wheel_id": wheel.id,
        "wheel_url": vehicles.wheel_url(wheel.id),
        "vehicle_id": vehicle.external_id,
        "vehicle_type": vehicle.vehicle_type,
        "axle": wheel.axle,
        "side": wheel.side,
        "history": alarm.generation,
        "acknowledged_by": name(alarm.acknowledged_by),
        "closed_by": name(alarm.closed_by),
    }


def _naive(**values: datetime | None) -> None:
    for name, value in values.items():
        if value is not None and value.tzinfo is None:
            raise error(422, "naive_time", f"{name} needs a time zone (e.g. Z)")


@router.get(
    "/alarms",
    summary="Alarms",
    response_model=AlarmPage,
    responses={**ERRORS, **CSV_CONTENT},
)
def list_alarms(
    request: Request,
    _: FleetReadDep,
    session: SessionDep,
    settings: SettingsDep,
    since: Annotated[Time | None, Query(description="last seen at or after (RFC 3339)")] = None,
    level: Annotated[list[Level] | None, Query(description="current level (repeatable)")] = None,
    station: Annotated[StationId | None, Query(description="station of the latest pass")] = None,
    state: Annotated[
        list[AlarmState] | None,
        Query(description="repeatable; default: open and acknowledged"),
    ] = None,
    vehicle: Annotated[VehicleId | None, Query(description="vehicle id")] = None,
    limit: Annotated[int, Query(ge=1, le=1000)] = 100,
    offset: Offset = 0,
) -> Any:
    """Alarms, the most recently seen first. ``Accept: text/csv``: one row per alarm (every
    matching alarm, without pages)."""
    _naive(since=since)
    where: list[Any] = [Alarm.state.in_(state or ["open", "acknowledged"])]
    if since is not None:
        where.append(Alarm.last_seen_at >= since)
    if level:
        where.append(Alarm.level.in_(level))
    if station is not None:
        where.append(Alarm.station_id == station)
    if vehicle is not None:
        where.append(Vehicle.external_id == vehicle)
    base = (
        select(Alarm, Wheel, Vehicle)
        .join(Wheel, Wheel.id == Alarm.wheel_id)
        .join(Vehicle, Vehicle.id == Wheel.vehicle_id)
        .where(*where)
        .order_by(Alarm.last_seen_at.desc(), Alarm.id.desc())
    )
    names = _names(session)
    csv = wants_csv(request)
    rows = session.execute(base if csv else base.limit(limit).offset(offset)).all()
    items = [alarm_out(a, w, v, names) for a, w, v in rows]
    if csv:
        return csv_response(items, ALARM_COLUMNS, "alarms.csv")
    total = session.scalar(
        select(func.count())
        .select_from(Alarm)
        .join(Wheel, Wheel.id == Alarm.wheel_id)
        .join(Vehicle, Vehicle.id == Wheel.vehicle_id)
        .where(*where)
    )
    total = int(total or 0)
    next_url = None
    if offset + len(items) < total:
        next_url = next_link(request, settings.public_url, offset=offset + limit, limit=limit)
    page = {"items": items, "total": total, "limit": limit, "offset": offset, "next": next_url}
    return JSONResponse(jsonable_encoder(page))


def _alarm(session: Session, alarm_id: int, lock: bool = False) -> tuple[Alarm, Wheel, Vehicle]:
    query = select(Alarm).where(Alarm.id == alarm_id)
    alarm = session.scalars(query.with_for_update(key_share=True) if lock else query).first()
    if alarm is None:
        raise error(status.HTTP_404_NOT_FOUND, "not_found", f"no alarm {alarm_id}")
    wheel = session.get(Wheel, alarm.wheel_id)
    assert wheel is not None
    vehicle = session.get(Vehicle, wheel.vehicle_id)
    assert vehicle is not None
    return alarm, wheel, vehicle


def _detail(session: Session, alarm: Alarm, wheel: Wheel, vehicle: Vehicle) -> dict[str, Any]:
    names = _names(session)
    events = session.scalars(
        select(AlarmEvent).where(AlarmEvent.alarm_id == alarm.id).order_by(AlarmEvent.id)
    ).all()
    return alarm_out(alarm, wheel, vehicle, names) | {
        "events": [
            {
                "at": e.at,
                "action": e.action,
                "level": e.level,
                "pass_id": e.pass_id,
                "by": names.get(e.api_key_id) if e.api_key_id else None,
                "note": e.note,
            }
            for e in events
        ]
    }


@router.get(
    "/alarms/{alarm_id:id}",
    summary="An alarm and its events",
    response_model=AlarmDetail,
    responses={**ERRORS, **NOT_FOUND},
)
def get_alarm(_: FleetReadDep, session: SessionDep, alarm_id: AlarmId) -> dict[str, Any]:
    """The alarm and every step of its life (opened, escalated, acknowledged, closed,
    reopened)."""
    return _detail(session, *_alarm(session, alarm_id))


def _audit(session: Session, principal: Any, action: str, alarm: Alarm) -> None:
    session.add(
        AuditEvent(
            api_key_id=principal.key_id,
            role=principal.role,
            action=action,
            pass_id=alarm.last_pass_id,
            detail={"alarm_id": alarm.id},
        )
    )


@router.post(
    "/alarms/{alarm_id:id}/acknowledge",
    summary="Acknowledge an alarm",
    response_model=AlarmDetail,
    responses={**ERRORS, **NOT_FOUND, **CONFLICT},
)
def acknowledge_alarm(
    principal: MaintenanceDep,
    session: SessionDep,
    alarm_id: AlarmId,
    body: AlarmAck | None = None,
) -> dict[str, Any]:
    """``open`` → ``acknowledged``, by this key, now (409 ``bad_state`` otherwise)."""
    alarm, wheel, vehicle = _alarm(session, alarm_id, lock=True)
    try:
        alarms.acknowledge(session, alarm, principal.key_id, body.note if body else None)
    except alarms.AlarmStateError as exc:
        raise error(status.HTTP_409_CONFLICT, "bad_state", str(exc)) from exc
    _audit(session, principal, "alarm.acknowledge", alarm)
    session.commit()
    return _detail(session, alarm, wheel, vehicle)


@router.post(
    "/alarms/{alarm_id:id}/close",
    summary="Close an alarm",
    response_model=AlarmDetail,
    responses={**ERRORS, **NOT_FOUND, **CONFLICT},
)
def close_alarm(
    principal: MaintenanceDep, session: SessionDep, alarm_id: AlarmId, body: AlarmClose
) -> dict[str, Any]:
    """``open`` or ``acknowledged`` → ``closed`` with a reason (409 ``bad_state`` if closed).
    A pass recorded later that still exceeds reopens it."""
    alarm, wheel, vehicle = _alarm(session, alarm_id, lock=True)
    try:
        alarms.close(session, alarm, principal.key_id, body.reason, body.note)
    except alarms.AlarmStateError as exc:
        raise error(status.HTTP_409_CONFLICT, "bad_state", str(exc)) from exc
    _audit(session, principal, "alarm.close", alarm)
    session.commit()
    return _detail(session, alarm, wheel, vehicle)


@router.get("/accuracy", summary="Field accuracy", response_model=Accuracy, responses=ERRORS)
def get_accuracy(
    _: FleetReadDep,
    session: SessionDep,
    station: Annotated[StationId | None, Query(description="station id")] = None,
    since: Annotated[Time | None, Query(description="measured at or after")] = None,
    until: Annotated[Time | None, Query(description="measured before")] = None,
    window_days: Annotated[
        float, Query(gt=0, le=365, description="how old an estimate may be at the measurement")
    ] = 30.0,
) -> dict[str, Any]:
    """Workshop measurements against each station's latest estimate of the same wheel (same
    history, at most ``window_days`` before): MAE, bias, RMSE and verdict agreement per
    station."""
    _naive(since=since, until=until)
    return vehicles.accuracy(
        session, station=station, since=since, until=until, window_days=window_days
    )
