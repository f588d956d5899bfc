"""Alarms: a wheel at ``watch``, ``exceeds`` or ``unknown``, and its lifecycle.

An alarm belongs to one wheel and one of its histories (``UNIQUE (wheel_id, generation)``: a
wheelset replaced or reprofiled starts a new history, and so a new alarm). It is updated in the same
transaction that stores a pass's assessments (:func:`service.pipeline.jobs.complete`), under a lock
of the wheel's row, so that two passes of the same wheel stored at once give one alarm, never two
and never none (the unique constraint is the last guard).

States: ``open`` → ``acknowledged`` (by whom, when) → ``closed`` (with a reason). A pass recorded
after the alarm was closed that still ``exceeds`` reopens it; an acknowledged alarm that escalates
to ``exceeds`` is open again. Every step is an :class:`~service.store.models.AlarmEvent`; a new
``exceeds`` and a reopening also queue the webhook deliveries (:mod:`service.integrations.webhooks`)
in the same transaction.
"""

from __future__ import annotations

from collections.abc import Sequence
from datetime import datetime
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from service.integrations import webhooks
from service.store.db import utcnow
from service.store.models import Alarm, AlarmEvent, Pass, Wheel

ALARM_LEVELS = ("watch", "exceeds", "unknown")
SEVERITY = {"ok": 0, "watch": 1, "unknown": 2, "exceeds": 3}


class AlarmStateError(Exception):
    """A lifecycle step that the alarm's state does not allow (HTTP 409)."""


def _event(
    session: Session,
    alarm: Alarm,
    action: str,
    *,
    pass_id: int | None = None,
    key_id: int | None = None,
    note: str | None = None,
    at: datetime | None = None,
) -> AlarmEvent:
    event = AlarmEvent(
        alarm_id=alarm.id,
        at=at or utcnow(),
        action=action,
        level=alarm.level,
        pass_id=pass_id,
        api_key_id=key_id,
        note=note,
    )
    session.add(event)
    return event


def _notify(session: Session, alarm: Alarm, event: str) -> None:
    webhooks.enqueue(session, alarm, event)


def _apply_reading(alarm: Alarm, pass_row: Pass, row: dict[str, Any]) -> None:
    alarm.level = row["level"]
    alarm.height_mm = row.get("height_mm")
    alarm.speed_limit_kmh = row.get("speed_limit_kmh")
    alarm.station_id = pass_row.station_id
    alarm.last_pass_id = pass_row.id
    alarm.last_seen_at = pass_row.recorded_at


def update_for_pass(
    session: Session, pass_row: Pass, readings: Sequence[tuple[int, dict[str, Any]]]
) -> None:
    """Open, update or reopen the alarms of a pass's wheels (``(wheel_id, assessment row)``).

    Not committed: the caller's transaction stores the assessments and the alarms together.
    """
    now = utcnow()
    # One lock order (wheel id), and FOR NO KEY UPDATE on PostgreSQL: the assessments just
    # inserted hold KEY SHARE locks on their wheels, which a plain FOR UPDATE would wait on
    # (two passes of the same wheel would deadlock).
    for wheel_id, row in sorted(readings, key=lambda item: item[0]):
        wheel = session.scalars(
            select(Wheel).where(Wheel.id == wheel_id).with_for_update(key_share=True)
        ).one()
        if wheel.generation_since is not None and pass_row.recorded_at < wheel.generation_since:
            continue  # a pass of an earlier history of this wheel
        level = row["level"]
        alarm = session.scalars(
            select(Alarm)
            .where(Alarm.wheel_id == wheel_id, Alarm.generation == wheel.generation)
            .with_for_update(key_share=True)
        ).first()
        if alarm is None:
            if level not in ALARM_LEVELS:
                continue
            alarm = Alarm(
                wheel_id=wheel_id,
                generation=wheel.generation,
                state="open",
                worst_level=level,
                first_pass_id=pass_row.id,
                opened_at=now,
                updated_at=now,
            )
            _apply_reading(alarm, pass_row, row)
            session.add(alarm)
            session.flush()
            _event(session, alarm, "opened", pass_id=pass_row.id, at=now)
            if level == "exceeds":
                _notify(session, alarm, "alarm.exceeds")
            continue
        if alarm.state == "closed":
            closed_at = alarm.closed_at or now
            if level == "exceeds" and pass_row.recorded_at > closed_at:
                _apply_reading(alarm, pass_row, row)
                alarm.state = "open"
                alarm.worst_level = "exceeds"
                alarm.reopened += 1
                alarm.acknowledged_at = alarm.acknowledged_by = None
                alarm.closed_at = alarm.closed_by = alarm.close_reason = None
                alarm.updated_at = now
                _event(session, alarm, "reopened", pass_id=pass_row.id, at=now)
                _notify(session, alarm, "alarm.reopened")
            continue
        escalated = level == "exceeds" and alarm.worst_level != "exceeds"
        if pass_row.recorded_at >= alarm.last_seen_at:
            _apply_reading(alarm, pass_row, row)
        if SEVERITY.get(level, 0) > SEVERITY.get(alarm.worst_level, 0):
            alarm.worst_level = level
        alarm.updated_at = now
        if escalated:
            if alarm.state == "acknowledged":
                alarm.state = "open"
            _event(session, alarm, "escalated", pass_id=pass_row.id, at=now)
            _notify(session, alarm, "alarm.exceeds")


def acknowledge(session: Session, alarm: Alarm, key_id: int, note: str | None) -> None:
    """``open`` → ``acknowledged`` (not committed)."""
    if alarm.state != "open":
        raise AlarmStateError(
            f"alarm {alarm.id} is {alarm.state}; only an open one is acknowledged"
        )
    now = utcnow()
    alarm.state = "acknowledged"
    alarm.acknowledged_at = now
    alarm.acknowledged_by = key_id
    alarm.note = note if note is not None else alarm.note
    alarm.updated_at = now
    _event(session, alarm, "acknowledged", key_id=key_id, note=note, at=now)


def close(
    session: Session,
    alarm: Alarm,
    key_id: int | None,
    reason: str,
    note: str | None,
    at: datetime | None = None,
) -> None:
    """``open`` or ``acknowledged`` → ``closed`` with a reason (not committed)."""
    if alarm.state == "closed":
        raise AlarmStateError(f"alarm {alarm.id} is already closed")
    now = at or utcnow()
    alarm.state = "closed"
    alarm.closed_at = now
    alarm.closed_by = key_id
    alarm.close_reason = reason
    alarm.note = note if note is not None else alarm.note
    alarm.updated_at = utcnow()
    _event(session, alarm, "closed", key_id=key_id, note=note or reason, at=now)
