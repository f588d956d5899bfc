"""What the dashboard shows, in as few queries as it can: the overview and a wheel's assessment.

The overview (:func:`overview`) is one answer for the duty engineer's screen, polled every few
seconds: every station with its health over the window, the passes of the window (newest
first, with each pass's worst level and strictest speed limit), and the open and acknowledged
alarms with the estimate's interval and the rule that set the restriction. Its ``version``
changes whenever anything it shows could have changed, so a client redraws only then.

*The window.* A pass belongs to the last ``hours`` when it was recorded *or* received in them:
a station that was offline and uploads late still shows its passes to the people on duty.

*Station health*, from what the service sees of a station's passes in the window (the pad-load
channels themselves are the detector's, reported on each wheel as ``unknown`` with its reason):

- ``silent``: no pass recorded or received in the window;
- ``failing``: its newest passes (up to three) all failed to be read or assessed, or its newest
  assessed pass had too few working sensors to judge the wheels
  (:mod:`service.fleet.station_health`);
- ``degraded``: some passes failed, or at least a quarter of its assessed wheels are
  ``unknown`` (dead or noisy channels, a revolution not covered), or a pad-load channel was
  faulty in one of its last ``channel_window`` assessed passes (the station health's rule);
- ``ok``: otherwise.

``health_reason`` says which, for people.
"""

from __future__ import annotations

import hashlib
from collections import defaultdict
from datetime import datetime, timedelta
from typing import Any

from sqlalchemy import case, func, or_, select
from sqlalchemy.orm import Session

from service.fleet.report import pass_summary
from service.fleet.station_health import channel_status
from service.fleet.vehicles import limit_mm, worst
from service.store.db import utcnow
from service.store.models import (
    ASSESSMENT_FIELDS,
    Alarm,
    ApiKey,
    Assessment,
    Pass,
    Station,
    Vehicle,
    Wheel,
    WheelsetEvent,
)

UNKNOWN_SHARE_DEGRADED = 0.25
FAILING_AFTER = 3
ALARM_FIELDS = (
    "id state level worst_level height_mm speed_limit_kmh station_id first_pass_id "
    "last_pass_id opened_at last_seen_at acknowledged_at closed_at close_reason note reopened "
    "updated_at"
).split()


def _in_window(session: Session, since: datetime) -> Any:
    """Passes recorded or received since ``since``. Ids grow with the time of receipt, so the
    passes received since are those above the newest one received before: found walking the
    primary key down from the newest pass (no scan of the older ones)."""
    before = session.scalar(
        select(Pass.id).where(Pass.created_at < since).order_by(Pass.id.desc()).limit(1)
    )
    return or_(Pass.recorded_at >= since, Pass.id > (before or 0))


def _station_health(entry: dict[str, Any], newest: list[str]) -> tuple[str, str]:
    if entry["passes"] == 0:
        return "silent", f"no pass in the last {entry['_hours']:g} h"
    if len(newest) >= min(FAILING_AFTER, entry["passes"]) and all(s == "failed" for s in newest):
        if len(newest) == 1:
            return "failing", "its newest pass failed"
        return "failing", f"its {len(newest)} newest passes failed"
    reasons = []
    if entry["failed"]:
        reasons.append(f"{entry['failed']} of {entry['passes']} passes failed")
    if entry["wheels"] and entry["unknown_wheels"] / entry["wheels"] >= UNKNOWN_SHARE_DEGRADED:
        reasons.append(f"{entry['unknown_wheels']} of {entry['wheels']} wheels unknown")
    if reasons:
        return "degraded", "; ".join(reasons)
    count = entry["passes"]
    return "ok", f"{count} pass{'' if count == 1 else 'es'}, none failed"


def _with_channels(
    session: Session, entry: dict[str, Any], health: tuple[str, str], channel_window: int
) -> tuple[str, str]:
    """The health by the passes, made worse by the station's channels where they say so."""
    word, reason = health
    if word in ("silent", "failing") or not entry["processed"]:
        return word, reason
    channels = channel_status(session, entry["id"], channel_window)
    if channels is None:
        return word, reason
    if channels[0] == "failing":
        return channels
    if word == "degraded":
        return word, f"{reason}; {channels[1]}"
    return channels


def _stations(
    session: Session, window: Any, hours: float, channel_window: int = 3
) -> list[dict[str, Any]]:
    stations: dict[str, dict[str, Any]] = {}
    for row in session.scalars(select(Station).order_by(Station.id)):
        stations[row.id] = {
            "id": row.id,
            "name": row.name,
            "last_pass_at": row.last_pass_at,
            "last_received_at": None,
            "passes": 0,
            "processed": 0,
            "failed": 0,
            "pending": 0,
            "wheels": 0,
            "unknown_wheels": 0,
            "_hours": hours,
        }
    counts = session.execute(
        select(Pass.station_id, Pass.status, func.count(), func.max(Pass.created_at))
        .where(window)
        .group_by(Pass.station_id, Pass.status)
    ).all()
    for station_id, status, count, received in counts:
        entry = stations.get(station_id)
        if entry is None:
            continue
        entry["passes"] += count
        key = {"processed": "processed", "failed": "failed"}.get(status, "pending")
        entry[key] += count
        if received is not None and (
            entry["last_received_at"] is None or received > entry["last_received_at"]
        ):
            entry["last_received_at"] = received
    in_window = select(Pass.id).where(window).scalar_subquery()
    wheels = session.execute(
        select(Pass.station_id, Assessment.level, func.count())
        .select_from(Assessment)
        .join(Pass, Pass.id == Assessment.pass_id)
        .where(Assessment.pass_id.in_(in_window), Assessment.current.is_(True))
        .group_by(Pass.station_id, Assessment.level)
    ).all()
    for station_id, level, count in wheels:
        entry = stations.get(station_id)
        if entry is not None:
            entry["wheels"] += count
            entry["unknown_wheels"] += count if level == "unknown" else 0
    out = []
    for entry in stations.values():
        newest: list[str] = []
        if entry["passes"]:
            newest = list(
                session.scalars(
                    select(Pass.status)
                    .where(window, Pass.station_id == entry["id"])
                    .where(Pass.status.in_(("processed", "failed")))
                    .order_by(Pass.recorded_at.desc(), Pass.id.desc())
                    .limit(FAILING_AFTER)
                )
            )
        entry["health"], entry["health_reason"] = _with_channels(
            session, entry, _station_health(entry, newest), channel_window
        )
        del entry["_hours"]
        out.append(entry)
    rank = {"failing": 0, "degraded": 1, "silent": 2, "ok": 3}
    out.sort(key=lambda s: (rank[s["health"]], s["id"]))
    return out


def _passes(session: Session, window: Any, limit: int) -> dict[str, Any]:
    total = session.scalar(select(func.count()).select_from(Pass).where(window)) or 0
    rows = session.scalars(
        select(Pass).where(window).order_by(Pass.recorded_at.desc(), Pass.id.desc()).limit(limit)
    ).all()
    ids = [r.id for r in rows]
    levels: dict[int, list[str]] = defaultdict(list)
    limits: dict[int, list[float]] = defaultdict(list)
    if ids:
        for pass_id, level, count, slowest in session.execute(
            select(
                Assessment.pass_id,
                Assessment.level,
                func.count(),
                func.min(Assessment.speed_limit_kmh),
            )
            .where(Assessment.pass_id.in_(ids), Assessment.current.is_(True))
            .group_by(Assessment.pass_id, Assessment.level)
        ).all():
            levels[pass_id].extend([level] * int(count))
            if slowest is not None:
                limits[pass_id].append(float(slowest))
    items = []
    for row in rows:
        counts: dict[str, int] = defaultdict(int)
        for level in levels[row.id]:
            counts[level] += 1
        items.append(
            pass_summary(row)
            | {
                "wheels": len(levels[row.id]),
                "levels": dict(counts),
                "worst_level": worst(levels[row.id]),
                "speed_limit_kmh": min(limits[row.id]) if limits[row.id] else None,
                "vehicles": len(row.consist or []),
            }
        )
    return {"total": int(total), "limit": limit, "items": items}


def _alarms(session: Session, limit: int) -> dict[str, Any]:
    states = ("open", "acknowledged")
    names = {k.id: k.name or f"{k.prefix}…" for k in session.scalars(select(ApiKey))}
    by_level = dict(
        session.execute(
            select(Alarm.level, func.count()).where(Alarm.state.in_(states)).group_by(Alarm.level)
        ).all()
    )
    by_state = dict(
        session.execute(
            select(Alarm.state, func.count()).where(Alarm.state.in_(states)).group_by(Alarm.state)
        ).all()
    )
    rank = case(
        (Alarm.level == "exceeds", 0),
        (Alarm.level == "unknown", 1),
        (Alarm.level == "watch", 2),
        else_=3,
    )
    order = (rank, Alarm.last_seen_at.desc(), Alarm.id.desc())
    ids = list(  # sort the ids alone, then load the rows of the page
        session.scalars(
            select(Alarm.id).where(Alarm.state.in_(states)).order_by(*order).limit(limit)
        )
    )
    rows = session.execute(  # columns, not ORM objects: hundreds of rows at every poll
        select(
            *(getattr(Alarm, name) for name in ALARM_FIELDS),
            Alarm.acknowledged_by,
            Wheel.id.label("wheel_id"),
            Wheel.axle,
            Wheel.side,
            Vehicle.id.label("vehicle_pk"),
            Vehicle.external_id,
            Vehicle.vehicle_type,
        )
        .select_from(Alarm)
        .join(Wheel, Wheel.id == Alarm.wheel_id)
        .join(Vehicle, Vehicle.id == Wheel.vehicle_id)
        .where(Alarm.id.in_(ids))
        .order_by(*order)
    ).all()
    details: dict[tuple[int, int], Any] = {}
    if ids:
        for found in session.execute(
            select(
                Assessment.wheel_id,
                Assessment.pass_id,
                Assessment.height_interval_mm,
                Assessment.defect,
                Assessment.rule,
                Assessment.reason,
            )
            .select_from(Alarm)
            .join(  # each alarm's wheel in its last pass: one search of the pass-wheel index
                Assessment,
                (Assessment.pass_id == Alarm.last_pass_id)
                & (Assessment.wheel_id == Alarm.wheel_id),
            )
            .where(Alarm.id.in_(ids), Assessment.current.is_(True))
        ).all():
            details[(found.wheel_id, found.pass_id)] = found
    items = []
    for alarm in rows:
        assessment = details.get((alarm.wheel_id, alarm.last_pass_id or 0))
        items.append(
            {name: getattr(alarm, name) for name in ALARM_FIELDS}
            | {
                "url": f"/api/v1/alarms/{alarm.id}",
                "wheel_id": alarm.wheel_id,
                "vehicle_id": alarm.external_id,
                "vehicle_key": alarm.external_id or str(alarm.vehicle_pk),
                "vehicle_type": alarm.vehicle_type,
                "axle": alarm.axle,
                "side": alarm.side,
                "height_interval_mm": assessment.height_interval_mm if assessment else None,
                "defect": assessment.defect if assessment else None,
                "rule": assessment.rule if assessment else None,
                "reason": assessment.reason if assessment else None,
                "acknowledged_by": names.get(alarm.acknowledged_by)
                if alarm.acknowledged_by
                else None,
            }
        )
    return {
        "total": int(sum(by_state.values())),
        "open": int(by_state.get("open", 0)),
        "acknowledged": int(by_state.get("acknowledged", 0)),
        "by_level": {k: int(v) for k, v in by_level.items()},
        "limit": limit,
        "items": items,
    }


def _version(session: Session) -> str:
    parts = [
        session.scalar(select(func.max(Pass.id))),
        session.scalar(select(func.count()).select_from(Pass).where(Pass.status == "processed")),
        session.scalar(select(func.count()).select_from(Pass).where(Pass.status == "failed")),
        session.scalar(select(func.max(Pass.processed_at))),
        session.scalar(select(func.max(Alarm.updated_at))),
        session.scalar(select(func.count()).select_from(Alarm)),
    ]
    return hashlib.sha256(repr(parts).encode()).hexdigest()[:16]


def overview(
    session: Session,
    *,
    hours: float = 24.0,
    pass_limit: int = 100,
    alarm_limit: int = 200,
    now: datetime | None = None,
    channel_window: int = 3,
) -> dict[str, Any]:
    """The overview (see the module's docstring); ``channel_window``:
    ``SCALEWATCH_STATION_HEALTH_PASSES``."""
    now = now or utcnow()
    since = now - timedelta(hours=hours)
    window = _in_window(session, since)
    return {
        "generated_at": now,
        "since": since,
        "hours": hours,
        "version": _version(session),
        "stations": _stations(session, window, hours, channel_window),
        "passes": _passes(session, window, pass_limit),
        "alarms": _alarms(session, alarm_limit),
    }


def wheel_assessment(session: Session, wheel: Wheel) -> dict[str, Any]:
    """A wheel's newest current assessment with every field (signature and best match, rule),
    the operating limit of its vehicle type, and the workshop's measurements of it."""
    vehicle = session.get(Vehicle, wheel.vehicle_id)
    assert vehicle is not None
    latest = session.execute(
        select(Assessment, Pass)
        .join(Pass, Pass.id == Assessment.pass_id)
        .where(Assessment.wheel_id == wheel.id, Assessment.current.is_(True))
        .order_by(Pass.recorded_at.desc(), Pass.id.desc())
        .limit(1)
    ).first()
    assessment = None
    if latest is not None:
        a, p = latest
        assessment = {name: getattr(a, name) for name in ASSESSMENT_FIELDS} | {
            "pass_id": p.id,
            "pass_url": f"/api/v1/passes/{p.id}",
            "recorded_at": p.recorded_at,
            "station_id": p.station_id,
        }
    events = session.scalars(
        select(WheelsetEvent)
        .where(
            WheelsetEvent.vehicle_id == vehicle.id,
            WheelsetEvent.axle == wheel.axle,
            or_(WheelsetEvent.side.is_(None), WheelsetEvent.side == wheel.side),
        )
        .order_by(WheelsetEvent.at, WheelsetEvent.id)
    ).all()
    return {
        "id": wheel.id,
        "url": f"/api/v1/wheels/{wheel.id}",
        "vehicle_id": vehicle.external_id,
        "vehicle_key": vehicle.external_id or str(vehicle.id),
        "vehicle_type": vehicle.vehicle_type,
        "axle": wheel.axle,
        "side": wheel.side,
        "limit_mm": limit_mm(vehicle.vehicle_type),
        "assessment": assessment,
        "events": [
            {
                "id": e.id,
                "kind": e.kind,
                "at": e.at,
                "side": e.side,
                "measured_height_mm": e.measured_height_mm,
                "note": e.note,
            }
            for e in events
        ],
    }
