"""The fleet as maintenance sees it: vehicles, wheels, their histories, workshop events, accuracy.

A wheel's *history* is the series of its current assessments (the newest successful job of each
pass) in the order the passes were recorded. A wheelset ``replaced`` or ``reprofiled`` at time T
starts a new history: passes recorded from T on; the earlier ones stay, as earlier histories
(``history`` 0, 1, … in time order). A workshop ``measured`` event keeps the measured height
beside our estimates; :func:`accuracy` compares them, per station.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Sequence
from datetime import datetime, timedelta
from typing import Any

from sqlalchemy import or_, select
from sqlalchemy.dialects import postgresql, sqlite
from sqlalchemy.orm import Session

from detector.rules import load_policy
from service.fleet import alarms
from service.fleet.report import LEVEL_RANK
from service.store.models import Alarm, Assessment, Pass, Vehicle, Wheel, WheelsetEvent

DAYS_PER_MONTH = 365.25 / 12
MIN_TREND_POINTS = 3
MIN_TREND_SPAN_DAYS = 1.0
CLOSE_REASON = {"replaced": "wheelset_replaced", "reprofiled": "wheelset_reprofiled"}
FALLBACK_LIMITS_MM = {"passenger": 0.5, "freight": 1.0}


def limit_mm(vehicle_type: str) -> float:
    """The operating limit of a vehicle type [mm], from the policy in force (the strictest for
    ``locomotive`` and ``unknown`` where the policy gives none); DESIGN.md's limits where the
    policy cannot be read or does not know the type."""
    try:
        return float(load_policy().limit_mm(vehicle_type))  # type: ignore[arg-type]
    except Exception:
        return FALLBACK_LIMITS_MM.get(vehicle_type, min(FALLBACK_LIMITS_MM.values()))


def vehicle_url(vehicle: Vehicle) -> str:
    return f"/api/v1/vehicles/{vehicle.external_id or vehicle.id}"


def wheel_url(wheel_id: int) -> str:
    return f"/api/v1/wheels/{wheel_id}"


def alarm_url(alarm_id: int) -> str:
    return f"/api/v1/alarms/{alarm_id}"


def find_vehicle(session: Session, ident: str) -> Vehicle | None:
    """A vehicle by its id (the UIC number the stations report), else by the service's number."""
    vehicle = session.scalars(select(Vehicle).where(Vehicle.external_id == ident)).first()
    if vehicle is None and ident.isascii() and ident.isdigit() and len(ident) < 10:
        vehicle = session.get(Vehicle, int(ident))
    return vehicle


def worst(levels: Sequence[str | None]) -> str | None:
    known = [level for level in levels if level]
    return min(known, key=lambda level: LEVEL_RANK.get(level, 1)) if known else None


def _history_rows(session: Session, wheel_id: int) -> list[tuple[Assessment, Pass]]:
    return [
        (a, p)
        for a, p in session.execute(
            select(Assessment, Pass)
            .join(Pass, Pass.id == Assessment.pass_id)
            .where(Assessment.wheel_id == wheel_id, Assessment.current.is_(True))
            .order_by(Pass.recorded_at, Pass.id)
        ).all()
    ]


def _boundaries(session: Session, wheel: Wheel) -> list[datetime]:
    """The times at which this wheel's histories started (replaced / reprofiled), in order."""
    return sorted(
        session.scalars(
            select(WheelsetEvent.at).where(
                WheelsetEvent.vehicle_id == wheel.vehicle_id,
                WheelsetEvent.axle == wheel.axle,
                WheelsetEvent.kind.in_(("replaced", "reprofiled")),
                or_(WheelsetEvent.side.is_(None), WheelsetEvent.side == wheel.side),
            )
        ).all()
    )


def _history_index(boundaries: list[datetime], at: datetime) -> int:
    return sum(1 for b in boundaries if b <= at)


def _reading(a: Assessment, p: Pass, history: int) -> dict[str, Any]:
    return {
        "pass_id": p.id,
        "pass_url": f"/api/v1/passes/{p.id}",
        "recorded_at": p.recorded_at,
        "station_id": p.station_id,
        "direction": p.direction,
        "history": history,
        "defect": a.defect,
        "level": a.level,
        "height_mm": a.height_mm,
        "height_interval_mm": a.height_interval_mm,
        "p_exceeds": a.p_exceeds,
        "speed_limit_kmh": a.speed_limit_kmh,
        "speed_kmh": a.speed_kmh,
        "static_load_kn": a.static_load_kn,
        "impact_force_kn": a.impact_force_kn,
        "reason": a.reason,
        "library_version": a.library_version,
        "policy_version": a.policy_version,
    }


def _slope(xs: Sequence[float], ys: Sequence[float]) -> float:
    """The least-squares slope of y on x."""
    mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
    sxx = sum((x - mx) ** 2 for x in xs)
    return sum((x - mx) * (y - my) for x, y in zip(xs, ys, strict=True)) / sxx


def trend(readings: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """How fast the estimate grows: least-squares slopes in mm per month and per 100 passes.

    The passes are numbered in the order they were recorded (every pass of the history counts,
    with or without an estimate); only passes with an estimate enter the fit. At least
    ``MIN_TREND_POINTS`` estimates are needed, and for the slope in time a span of at least a day.
    """
    points = [
        (i, r["recorded_at"], float(r["height_mm"]))
        for i, r in enumerate(readings)
        if r.get("height_mm") is not None
    ]
    out: dict[str, Any] = {
        "estimates": len(points),
        "mm_per_month": None,
        "mm_per_100_passes": None,
        "reason": None,
    }
    if len(points) < MIN_TREND_POINTS:
        out["reason"] = f"{len(points)} estimates; a trend needs {MIN_TREND_POINTS}"
        return out
    heights = [h for _, _, h in points]
    index = [float(i) for i, _, _ in points]
    if len(set(index)) > 1:
        out["mm_per_100_passes"] = 100.0 * _slope(index, heights)
    t0 = points[0][1]
    days = [(t - t0).total_seconds() / 86_400 for _, t, _ in points]
    if days[-1] - days[0] >= MIN_TREND_SPAN_DAYS:
        out["mm_per_month"] = DAYS_PER_MONTH * _slope(days, heights)
    else:
        out["reason"] = f"the estimates span less than {MIN_TREND_SPAN_DAYS:g} day"
    return out


def _seen(readings: Sequence[dict[str, Any]]) -> dict[str, Any]:
    stations: dict[str, dict[str, Any]] = {}
    for r in readings:
        entry = stations.setdefault(
            r["station_id"], {"station_id": r["station_id"], "passes": 0, "last_seen_at": None}
        )
        entry["passes"] += 1
        entry["last_seen_at"] = r["recorded_at"]
    first = readings[0]["recorded_at"] if readings else None
    last = readings[-1]["recorded_at"] if readings else None
    per_month = None
    if first is not None and last is not None and (last - first).total_seconds() > 0:
        months = (last - first).total_seconds() / 86_400 / DAYS_PER_MONTH
        per_month = len(readings) / months if months >= 1 else None
    return {
        "passes": len(readings),
        "first_seen_at": first,
        "last_seen_at": last,
        "passes_per_month": per_month,
        "stations": sorted(stations.values(), key=lambda s: -s["passes"]),
    }


def _alarm_brief(alarm: Alarm | None) -> dict[str, Any] | None:
    if alarm is None:
        return None
    return {
        "id": alarm.id,
        "state": alarm.state,
        "level": alarm.level,
        "url": alarm_url(alarm.id),
    }


def _current_alarm(session: Session, wheel: Wheel) -> Alarm | None:
    return session.scalars(
        select(Alarm).where(Alarm.wheel_id == wheel.id, Alarm.generation == wheel.generation)
    ).first()


def wheel_history(session: Session, wheel: Wheel, include_earlier: bool = False) -> dict[str, Any]:
    """The wheel, its history (the current one, or all with ``include_earlier``), trend, seen."""
    boundaries = _boundaries(session, wheel)
    current = len(boundaries)
    everything = [
        _reading(a, p, _history_index(boundaries, p.recorded_at))
        for a, p in _history_rows(session, wheel.id)
    ]
    own = [r for r in everything if r["history"] == current]
    return wheel_summary(session, wheel, own, current) | {
        "trend": trend(own),
        "seen": _seen(own),
        "items": everything if include_earlier else own,
        "earlier_histories": [
            {
                "history": h,
                "until": boundaries[h],
                "passes": sum(1 for r in everything if r["history"] == h),
            }
            for h in range(current)
        ],
    }


def wheel_summary(
    session: Session,
    wheel: Wheel,
    readings: Sequence[dict[str, Any]] | None = None,
    history: int | None = None,
) -> dict[str, Any]:
    """A wheel, its latest reading in the current history and its alarm."""
    vehicle = session.get(Vehicle, wheel.vehicle_id)
    assert vehicle is not None
    if readings is None:
        boundaries = _boundaries(session, wheel)
        history = len(boundaries)
        since = boundaries[-1] if boundaries else None
        query = (
            select(Assessment, Pass)
            .join(Pass, Pass.id == Assessment.pass_id)
            .where(Assessment.wheel_id == wheel.id, Assessment.current.is_(True))
            .order_by(Pass.recorded_at.desc(), Pass.id.desc())
            .limit(1)
        )
        if since is not None:
            query = query.where(Pass.recorded_at >= since)
        latest_row = session.execute(query).first()
        latest = _reading(latest_row[0], latest_row[1], history) if latest_row else None
    else:
        latest = readings[-1] if readings else None
    return {
        "id": wheel.id,
        "url": wheel_url(wheel.id),
        "vehicle_id": vehicle.external_id,
        "vehicle_url": vehicle_url(vehicle),
        "vehicle_type": vehicle.vehicle_type,
        "axle": wheel.axle,
        "side": wheel.side,
        "history": history,
        "history_since": wheel.generation_since,
        "latest": latest,
        "alarm": _alarm_brief(_current_alarm(session, wheel)),
    }


def vehicle_report(session: Session, vehicle: Vehicle) -> dict[str, Any]:
    """Every wheel of a vehicle (its latest reading), the worst level, the strictest limit."""
    wheels = session.scalars(
        select(Wheel).where(Wheel.vehicle_id == vehicle.id).order_by(Wheel.axle, Wheel.side)
    ).all()
    summaries = [wheel_summary(session, w) for w in wheels]
    latest = [s["latest"] for s in summaries if s["latest"]]
    limits = [r["speed_limit_kmh"] for r in latest if r["speed_limit_kmh"] is not None]
    last = max(latest, key=lambda r: r["recorded_at"], default=None)
    return {
        "id": vehicle.id,
        "vehicle_id": vehicle.external_id,
        "url": vehicle_url(vehicle),
        "vehicle_type": vehicle.vehicle_type,
        "last_seen_at": vehicle.last_seen_at,
        "last_station_id": last["station_id"] if last else None,
        "worst_level": worst([r["level"] for r in latest]),
        "speed_limit_kmh": min(limits) if limits else None,
        "open_alarms": sum(1 for s in summaries if s["alarm"] and s["alarm"]["state"] != "closed"),
        "wheels": summaries,
    }


def _insert_wheel(session: Session, vehicle_id: int, axle: int, side: str) -> Wheel:
    module = postgresql if session.get_bind().dialect.name == "postgresql" else sqlite
    session.execute(
        module.insert(Wheel.__table__)
        .values(vehicle_id=vehicle_id, axle=axle, side=side, generation=0)
        .on_conflict_do_nothing()
    )
    return session.scalars(
        select(Wheel)
        .where(Wheel.vehicle_id == vehicle_id, Wheel.axle == axle, Wheel.side == side)
        .with_for_update(key_share=True)
    ).one()


def record_event(
    session: Session,
    vehicle: Vehicle,
    *,
    kind: str,
    axle: int,
    side: str | None,
    at: datetime,
    measured_height_mm: float | None,
    note: str | None,
    key_id: int | None,
) -> WheelsetEvent:
    """Store a wheelset event; ``replaced`` / ``reprofiled`` start a new history of the axle's
    wheels (both, or ``side``) and close their open alarms. Not committed."""
    event = WheelsetEvent(
        vehicle_id=vehicle.id,
        axle=axle,
        side=side,
        kind=kind,
        at=at,
        measured_height_mm=measured_height_mm,
        note=note,
        created_by=key_id,
    )
    session.add(event)
    if kind in CLOSE_REASON:
        for wheel_side in (side,) if side else ("left", "right"):
            wheel = _insert_wheel(session, vehicle.id, axle, wheel_side)
            alarm = _current_alarm(session, wheel)
            if alarm is not None and alarm.state != "closed":
                alarms.close(session, alarm, key_id, CLOSE_REASON[kind], note, at=at)
            wheel.generation += 1
            if wheel.generation_since is None or wheel.generation_since < at:
                wheel.generation_since = at
    session.flush()
    return event


def event_out(event: WheelsetEvent, vehicle: Vehicle) -> dict[str, Any]:
    names = "id axle side kind at measured_height_mm note created_at".split()
    return {name: getattr(event, name) for name in names} | {"vehicle_id": vehicle.external_id}


def _verdict(estimate_exceeds: bool, measured_exceeds: bool) -> str:
    if estimate_exceeds == measured_exceeds:
        return "both_exceed" if measured_exceeds else "both_within"
    return "false_alarm" if estimate_exceeds else "missed"


def _stats(pairs: Sequence[dict[str, Any]]) -> dict[str, Any]:
    n = len(pairs)
    errors = [p["error_mm"] for p in pairs]
    verdicts: dict[str, int] = {"both_exceed": 0, "both_within": 0, "missed": 0, "false_alarm": 0}
    for p in pairs:
        verdicts[p["verdict"]] += 1
    agree = verdicts["both_exceed"] + verdicts["both_within"]
    return {
        "measurements": n,
        "mae_mm": sum(abs(e) for e in errors) / n if n else None,
        "bias_mm": sum(errors) / n if n else None,
        "rmse_mm": math.sqrt(sum(e * e for e in errors) / n) if n else None,
        "verdict_agreement": agree / n if n else None,
        "verdicts": verdicts,
    }


def accuracy(
    session: Session,
    *,
    station: str | None = None,
    since: datetime | None = None,
    until: datetime | None = None,
    window_days: float = 30.0,
) -> dict[str, Any]:
    """Field accuracy: each workshop measurement against each station's latest estimate of the
    same wheel, in the same history, recorded at most ``window_days`` before the measurement.

    Per station: MAE, bias (estimate − measured) and RMSE in mm, and verdict agreement (the
    estimate's ``exceeds`` against the measured height above the vehicle type's limit).
    """
    query = select(WheelsetEvent, Vehicle).join(Vehicle, Vehicle.id == WheelsetEvent.vehicle_id)
    query = query.where(WheelsetEvent.kind == "measured")
    if since is not None:
        query = query.where(WheelsetEvent.at >= since)
    if until is not None:
        query = query.where(WheelsetEvent.at < until)
    pairs: list[dict[str, Any]] = []
    for event, vehicle in session.execute(query.order_by(WheelsetEvent.at)).all():
        wheel = session.scalars(
            select(Wheel).where(
                Wheel.vehicle_id == vehicle.id, Wheel.axle == event.axle, Wheel.side == event.side
            )
        ).first()
        if wheel is None or event.measured_height_mm is None:
            continue
        boundaries = [b for b in _boundaries(session, wheel) if b <= event.at]
        start = max([event.at - timedelta(days=window_days), *boundaries])
        rows = session.execute(
            select(Assessment, Pass)
            .join(Pass, Pass.id == Assessment.pass_id)
            .where(
                Assessment.wheel_id == wheel.id,
                Assessment.current.is_(True),
                Assessment.height_mm.is_not(None),
                Pass.recorded_at >= start,
                Pass.recorded_at <= event.at,
            )
            .order_by(Pass.recorded_at)
        ).all()
        latest: dict[str, tuple[Assessment, Pass]] = {}
        for a, p in rows:
            latest[p.station_id] = (a, p)
        limit = limit_mm(vehicle.vehicle_type)
        measured = float(event.measured_height_mm)
        for station_id, (a, p) in latest.items():
            if station is not None and station_id != station:
                continue
            estimate = float(a.height_mm or 0.0)
            pairs.append(
                {
                    "station_id": station_id,
                    "event_id": event.id,
                    "vehicle_id": vehicle.external_id,
                    "axle": wheel.axle,
                    "side": wheel.side,
                    "wheel_id": wheel.id,
                    "measured_at": event.at,
                    "measured_height_mm": measured,
                    "pass_id": p.id,
                    "recorded_at": p.recorded_at,
                    "estimate_mm": estimate,
                    "level": a.level,
                    "error_mm": estimate - measured,
                    "limit_mm": limit,
                    "verdict": _verdict(a.level == "exceeds", measured > limit),
                }
            )
    by_station: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for pair in pairs:
        by_station[pair["station_id"]].append(pair)
    return {
        "window_days": window_days,
        "overall": _stats(pairs),
        "stations": [{"station_id": s} | _stats(items) for s, items in sorted(by_station.items())],
        "pairs": pairs,
    }
