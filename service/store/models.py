"""The service's tables (SQLAlchemy 2 ``Mapped`` models); the schema itself comes from Alembic.

Every time is an aware UTC datetime (:class:`~service.store.db.UTCDateTime`). Enumerations are
strings with check constraints (no native enums), so that SQLite and PostgreSQL share one set of
migrations. The migration ``migrations/versions/*_service_core.py`` creates exactly these tables;
a test compares the two.

- ``stations``: a wayside station, created by its first pass.
- ``passes``: one recorded train (one raw file, unique by sha256) and its processing status.
- ``pass_vehicles``: the consist of a processed pass, in the order the vehicles passed.
- ``vehicles`` and ``wheels``: the fleet. A vehicle with an id (``external_id``) is the same row
  across passes, so its wheels have a history; a vehicle without one gets a row per pass.
- ``assessments``: one per wheel per job, with every field of the per-wheel assessment.
- ``jobs``: the work queue (leases with expiry and heartbeat).
- ``api_keys``: hashed keys and their role. ``idempotency_keys``: ``Idempotency-Key`` replays.
- ``audit_events``: who did what (uploads, duplicates, retries, keys).
- ``pass_health`` and ``channel_health``: the station's own health in a pass (migration
  ``0005``): the pass's quality as the detector saw it, and every pad-load channel's state.
"""

from __future__ import annotations

import re
from datetime import datetime
from typing import Any

from sqlalchemy import (
    JSON,
    BigInteger,
    Boolean,
    CheckConstraint,
    Float,
    ForeignKey,
    Index,
    Integer,
    String,
    Text,
    UniqueConstraint,
    true,
)
from sqlalchemy.orm import Mapped, mapped_column

from detector.fields import ASSESSMENT_FIELDS as FIELDS
from service.store.db import Base, UTCDateTime, utcnow

PASS_STATUSES = ("queued", "processing", "processed", "failed")
JOB_STATUSES = ("queued", "running", "succeeded", "failed")
ROLES = ("read", "ingest", "maintenance", "admin")
LEVELS = ("ok", "watch", "exceeds", "unknown")
DIRECTIONS = ("increasing", "decreasing")
SIDES = ("left", "right")
RAW_FORMATS = ("mcap", "json")
WHEELSET_EVENT_KINDS = ("replaced", "reprofiled", "measured")
ALARM_STATES = ("open", "acknowledged", "closed")
ALARM_CLOSE_REASONS = (
    "wheelset_replaced",
    "wheelset_reprofiled",
    "false_alarm",
    "repaired",
    "other",
)
DELIVERY_STATUSES = ("pending", "delivered", "failed")
CHANNEL_STATES = ("ok", "inverted", "dead", "saturated", "low_response", "drifting", "noisy")
"""A channel's state in a pass: ``ok``, or its worst flag as the detector names it
(:data:`detector.health.ChannelFlag`), in this order of precedence."""

# Lengths of the text columns that hold what clients send: the one place the API's bounds
# (service/api/fields.py) and ingestion's checks of a recording's identifiers come from.
STATION_ID_LENGTH = 100
TRAIN_ID_LENGTH = 200
VEHICLE_ID_LENGTH = 100
NAME_LENGTH = 200
"""Key names, station names, webhook descriptions and secrets."""
IDEMPOTENCY_KEY_LENGTH = 200
URL_LENGTH = 2000
NOTE_LENGTH = 2000
"""Notes are ``Text`` columns; the API keeps them to this many characters."""
INTEGER_MAX = 2**31 - 1
"""The largest value of an ``Integer`` column (PostgreSQL ``INTEGER``): every id."""
BIGINT_MAX = 2**63 - 1
"""The largest value of a ``BigInteger`` column."""
JSON_INTEGER_MAX = 2**53 - 1
"""The largest integer every JSON client reads exactly (a double's): the bound of the
``BigInteger`` values the API accepts (well below :data:`BIGINT_MAX`)."""
CONTROL_CHARACTERS = "\\x00-\\x1f\\x7f-\\x9f"
"""What no identifier may hold (C0, DEL, C1), as the body of a regex character class."""
CONTROL_CHARACTER = re.compile(f"[{CONTROL_CHARACTERS}]")


def _in(column: str, values: tuple[str, ...]) -> str:
    return f"{column} IN ({', '.join(repr(v) for v in values)})"


class Station(Base):
    __tablename__ = "stations"

    id: Mapped[str] = mapped_column(String(STATION_ID_LENGTH), primary_key=True)
    name: Mapped[str | None] = mapped_column(String(NAME_LENGTH))
    layout: Mapped[dict[str, Any] | None] = mapped_column(JSON)
    library: Mapped[str | None] = mapped_column(String(200))
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)
    last_pass_at: Mapped[datetime | None] = mapped_column(UTCDateTime)


class ApiKey(Base):
    __tablename__ = "api_keys"
    __table_args__ = (CheckConstraint(_in("role", ROLES), name="role"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    key_hash: Mapped[str] = mapped_column(String(64), unique=True)
    prefix: Mapped[str] = mapped_column(String(16))
    role: Mapped[str] = mapped_column(String(20))
    name: Mapped[str | None] = mapped_column(String(NAME_LENGTH))
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)
    revoked_at: Mapped[datetime | None] = mapped_column(UTCDateTime)
    rate_limit_per_minute: Mapped[int | None] = mapped_column(Integer)
    """Requests a minute this key may make (empty: ``SCALEWATCH_RATE_LIMIT_PER_MINUTE``)."""
    max_upload_bytes: Mapped[int | None] = mapped_column(BigInteger)
    """Largest body this key may send (empty: ``SCALEWATCH_MAX_UPLOAD_BYTES``; never above)."""


class Pass(Base):
    __tablename__ = "passes"
    __table_args__ = (
        CheckConstraint(_in("status", PASS_STATUSES), name="status"),
        CheckConstraint(_in("direction", DIRECTIONS), name="direction"),
        CheckConstraint(_in("raw_format", RAW_FORMATS), name="raw_format"),
        Index("ix_passes_station_recorded", "station_id", "recorded_at"),
        Index("ix_passes_recorded_at", "recorded_at"),
        Index("ix_passes_status", "status"),
        Index("ix_passes_processed_at", "processed_at"),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    station_id: Mapped[str] = mapped_column(ForeignKey("stations.id"))
    recorded_at: Mapped[datetime] = mapped_column(UTCDateTime)
    start_time_ns: Mapped[int] = mapped_column(BigInteger)
    direction: Mapped[str] = mapped_column(String(20))
    train_id: Mapped[str | None] = mapped_column(String(TRAIN_ID_LENGTH))
    consist: Mapped[list[dict[str, Any]] | None] = mapped_column(JSON)
    sha256: Mapped[str] = mapped_column(String(64), unique=True)
    size_bytes: Mapped[int] = mapped_column(BigInteger)
    raw_format: Mapped[str] = mapped_column(String(10))
    raw_path: Mapped[str] = mapped_column(String(500))
    duration_s: Mapped[float] = mapped_column(Float)
    sample_rate_hz: Mapped[float] = mapped_column(Float)
    n_sensors: Mapped[int] = mapped_column(Integer)
    status: Mapped[str] = mapped_column(String(20), default="queued")
    error_code: Mapped[str | None] = mapped_column(String(100))
    error_message: Mapped[str | None] = mapped_column(Text)
    uploaded_by: Mapped[int | None] = mapped_column(ForeignKey("api_keys.id"))
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)
    processed_at: Mapped[datetime | None] = mapped_column(UTCDateTime)


class Vehicle(Base):
    __tablename__ = "vehicles"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    external_id: Mapped[str | None] = mapped_column(String(VEHICLE_ID_LENGTH), unique=True)
    vehicle_type: Mapped[str] = mapped_column(String(20), default="unknown")
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)
    last_seen_at: Mapped[datetime | None] = mapped_column(UTCDateTime)


class PassVehicle(Base):
    __tablename__ = "pass_vehicles"
    __table_args__ = (UniqueConstraint("pass_id", "position"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    pass_id: Mapped[int] = mapped_column(ForeignKey("passes.id", ondelete="CASCADE"))
    position: Mapped[int] = mapped_column(Integer)
    vehicle_id: Mapped[int] = mapped_column(ForeignKey("vehicles.id"), index=True)
    vehicle_type: Mapped[str] = mapped_column(String(20), default="unknown")
    orientation: Mapped[str] = mapped_column(String(20), default="unknown")
    axles: Mapped[int | None] = mapped_column(Integer)


class Wheel(Base):
    __tablename__ = "wheels"
    __table_args__ = (
        UniqueConstraint("vehicle_id", "axle", "side"),
        CheckConstraint(_in("side", SIDES), name="side"),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    vehicle_id: Mapped[int] = mapped_column(ForeignKey("vehicles.id"))
    axle: Mapped[int] = mapped_column(Integer)
    side: Mapped[str] = mapped_column(String(10))
    generation: Mapped[int] = mapped_column(Integer, default=0, server_default="0")
    """Incremented by each ``replaced`` or ``reprofiled`` event: a new history starts."""
    generation_since: Mapped[datetime | None] = mapped_column(UTCDateTime)
    """When the current history started (the event's time); passes recorded before belong to
    earlier histories."""


class Job(Base):
    __tablename__ = "jobs"
    __table_args__ = (
        CheckConstraint(_in("status", JOB_STATUSES), name="status"),
        Index("ix_jobs_status_run_after", "status", "run_after"),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    kind: Mapped[str] = mapped_column(String(20), default="assess")
    pass_id: Mapped[int] = mapped_column(ForeignKey("passes.id", ondelete="CASCADE"), index=True)
    status: Mapped[str] = mapped_column(String(20), default="queued")
    attempts: Mapped[int] = mapped_column(Integer, default=0)
    max_attempts: Mapped[int] = mapped_column(Integer, default=3)
    run_after: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)
    lease_owner: Mapped[str | None] = mapped_column(String(200))
    lease_token: Mapped[str | None] = mapped_column(String(64))
    lease_expires_at: Mapped[datetime | None] = mapped_column(UTCDateTime)
    heartbeat_at: Mapped[datetime | None] = mapped_column(UTCDateTime)
    error_code: Mapped[str | None] = mapped_column(String(100))
    error_message: Mapped[str | None] = mapped_column(Text)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)
    started_at: Mapped[datetime | None] = mapped_column(UTCDateTime)
    finished_at: Mapped[datetime | None] = mapped_column(UTCDateTime)
    duration_s: Mapped[float | None] = mapped_column(Float)
    """Processing time of the attempt that finished the job [s]."""


class Assessment(Base):
    """One wheel's assessment by one job: every field of ``assess_pass``'s per-wheel result.

    ``(job_id, vehicle, axle, side)`` is unique: a job completed twice (a worker that lost its
    lease, a retry) never stores two assessments of a wheel. A later job of the same pass (a
    reassessment) adds its own rows; the report shows the newest job's.
    """

    __tablename__ = "assessments"
    __table_args__ = (
        UniqueConstraint("job_id", "vehicle", "axle", "side"),
        CheckConstraint(_in("level", LEVELS), name="level"),
        CheckConstraint(_in("side", SIDES), name="side"),
        Index("ix_assessments_pass_job", "pass_id", "job_id"),
        Index("ix_assessments_wheel_current", "wheel_id", "current"),
        # the overview's counts by level of many passes, read from the index alone (the rows
        # hold the signatures), and one wheel's row of a pass found without a scan
        Index(
            "ix_assessments_pass_wheel",
            "pass_id",
            "wheel_id",
            "current",
            "level",
            "speed_limit_kmh",
        ),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    pass_id: Mapped[int] = mapped_column(ForeignKey("passes.id", ondelete="CASCADE"))
    job_id: Mapped[int] = mapped_column(ForeignKey("jobs.id", ondelete="CASCADE"))
    wheel_id: Mapped[int] = mapped_column(ForeignKey("wheels.id"), index=True)
    vehicle: Mapped[int] = mapped_column(Integer)
    vehicle_id: Mapped[str | None] = mapped_column(String(VEHICLE_ID_LENGTH))
    axle: Mapped[int] = mapped_column(Integer)
    side: Mapped[str] = mapped_column(String(10))
    defect: Mapped[str] = mapped_column(String(20))
    height_mm: Mapped[float | None] = mapped_column(Float)
    height_interval_mm: Mapped[list[float] | None] = mapped_column(JSON)
    p_exceeds: Mapped[dict[str, float] | None] = mapped_column(JSON)
    level: Mapped[str] = mapped_column(String(20))
    speed_limit_kmh: Mapped[float | None] = mapped_column(Float)
    rule: Mapped[str | None] = mapped_column(Text)
    policy_version: Mapped[str | None] = mapped_column(String(100))
    library_version: Mapped[str | None] = mapped_column(String(100))
    residual: Mapped[float | None] = mapped_column(Float)
    static_load_kn: Mapped[float | None] = mapped_column(Float)
    speed_kmh: Mapped[float | None] = mapped_column(Float)
    peak_pad_force_kn: Mapped[float | None] = mapped_column(Float)
    impact_force_kn: Mapped[float | None] = mapped_column(Float)
    dynamic_ratio: Mapped[float | None] = mapped_column(Float)
    reason: Mapped[str | None] = mapped_column(Text)
    signature: Mapped[Any | None] = mapped_column(JSON)
    best_match: Mapped[Any | None] = mapped_column(JSON)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)
    current: Mapped[bool] = mapped_column(Boolean, default=True, server_default=true())
    """True for the assessments of the pass's newest successful job; a reassessment keeps the
    earlier rows (``current`` false) as versions."""


# the per-wheel fields of the detector's assessment, stored as columns of the same names
ASSESSMENT_FIELDS = FIELDS


class IdempotencyKey(Base):
    __tablename__ = "idempotency_keys"
    __table_args__ = (UniqueConstraint("api_key_id", "key"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    api_key_id: Mapped[int] = mapped_column(ForeignKey("api_keys.id"))
    key: Mapped[str] = mapped_column(String(IDEMPOTENCY_KEY_LENGTH))
    request_sha256: Mapped[str] = mapped_column(String(64))
    pass_id: Mapped[int] = mapped_column(ForeignKey("passes.id", ondelete="CASCADE"))
    status_code: Mapped[int] = mapped_column(Integer)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)


class AuditEvent(Base):
    __tablename__ = "audit_events"
    __table_args__ = (Index("ix_audit_events_at", "at"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)
    api_key_id: Mapped[int | None] = mapped_column(ForeignKey("api_keys.id"))
    role: Mapped[str | None] = mapped_column(String(20))
    action: Mapped[str] = mapped_column(String(50))
    pass_id: Mapped[int | None] = mapped_column(ForeignKey("passes.id", ondelete="SET NULL"))
    remote_addr: Mapped[str | None] = mapped_column(String(100))
    detail: Mapped[dict[str, Any] | None] = mapped_column(JSON)


class WheelsetEvent(Base):
    """What the workshop did or measured: a wheelset replaced or reprofiled (both wheels of an
    axle), or a wheel measured (its scale height in mm)."""

    __tablename__ = "wheelset_events"
    __table_args__ = (
        CheckConstraint(_in("kind", WHEELSET_EVENT_KINDS), name="kind"),
        CheckConstraint("side IS NULL OR " + _in("side", SIDES), name="side"),
        Index("ix_wheelset_events_vehicle_at", "vehicle_id", "at"),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    vehicle_id: Mapped[int] = mapped_column(ForeignKey("vehicles.id"))
    axle: Mapped[int] = mapped_column(Integer)
    side: Mapped[str | None] = mapped_column(String(10))
    kind: Mapped[str] = mapped_column(String(20))
    at: Mapped[datetime] = mapped_column(UTCDateTime)
    measured_height_mm: Mapped[float | None] = mapped_column(Float)
    note: Mapped[str | None] = mapped_column(Text)
    created_by: Mapped[int | None] = mapped_column(ForeignKey("api_keys.id"))
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)


class Alarm(Base):
    """A wheel at ``watch``, ``exceeds`` or ``unknown``, and what maintenance did about it.

    One alarm per wheel and history (``UNIQUE (wheel_id, generation)``): passes of the same wheel
    arriving together update the same row. ``open`` → ``acknowledged`` → ``closed``; a new pass
    that still exceeds reopens a closed alarm.
    """

    __tablename__ = "alarms"
    __table_args__ = (
        UniqueConstraint("wheel_id", "generation"),
        CheckConstraint(_in("state", ALARM_STATES), name="state"),
        CheckConstraint(_in("level", LEVELS), name="level"),
        CheckConstraint(_in("worst_level", LEVELS), name="worst_level"),
        CheckConstraint(
            "close_reason IS NULL OR " + _in("close_reason", ALARM_CLOSE_REASONS),
            name="close_reason",
        ),
        Index("ix_alarms_state_level", "state", "level"),
        Index("ix_alarms_last_seen_at", "last_seen_at"),
        Index("ix_alarms_updated_at", "updated_at"),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    wheel_id: Mapped[int] = mapped_column(ForeignKey("wheels.id"))
    generation: Mapped[int] = mapped_column(Integer, default=0)
    state: Mapped[str] = mapped_column(String(20), default="open")
    level: Mapped[str] = mapped_column(String(20))
    worst_level: Mapped[str] = mapped_column(String(20))
    height_mm: Mapped[float | None] = mapped_column(Float)
    speed_limit_kmh: Mapped[float | None] = mapped_column(Float)
    station_id: Mapped[str | None] = mapped_column(String(STATION_ID_LENGTH), index=True)
    first_pass_id: Mapped[int | None] = mapped_column(ForeignKey("passes.id", ondelete="SET NULL"))
    last_pass_id: Mapped[int | None] = mapped_column(ForeignKey("passes.id", ondelete="SET NULL"))
    opened_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)
    last_seen_at: Mapped[datetime] = mapped_column(UTCDateTime)
    acknowledged_at: Mapped[datetime | None] = mapped_column(UTCDateTime)
    acknowledged_by: Mapped[int | None] = mapped_column(ForeignKey("api_keys.id"))
    closed_at: Mapped[datetime | None] = mapped_column(UTCDateTime)
    closed_by: Mapped[int | None] = mapped_column(ForeignKey("api_keys.id"))
    close_reason: Mapped[str | None] = mapped_column(String(40))
    note: Mapped[str | None] = mapped_column(Text)
    reopened: Mapped[int] = mapped_column(Integer, default=0)
    updated_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)


class AlarmEvent(Base):
    """One step of an alarm's life: opened, escalated, acknowledged, closed, reopened."""

    __tablename__ = "alarm_events"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    alarm_id: Mapped[int] = mapped_column(ForeignKey("alarms.id", ondelete="CASCADE"), index=True)
    at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)
    action: Mapped[str] = mapped_column(String(30))
    level: Mapped[str | None] = mapped_column(String(20))
    pass_id: Mapped[int | None] = mapped_column(ForeignKey("passes.id", ondelete="SET NULL"))
    api_key_id: Mapped[int | None] = mapped_column(ForeignKey("api_keys.id"))
    note: Mapped[str | None] = mapped_column(Text)


class Webhook(Base):
    """A receiver of alarm events: a URL and the secret its deliveries are signed with."""

    __tablename__ = "webhooks"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    url: Mapped[str] = mapped_column(String(URL_LENGTH))
    secret: Mapped[str] = mapped_column(String(NAME_LENGTH))
    events: Mapped[list[str]] = mapped_column(JSON)
    description: Mapped[str | None] = mapped_column(String(NAME_LENGTH))
    active: Mapped[bool] = mapped_column(Boolean, default=True, server_default=true())
    created_by: Mapped[int | None] = mapped_column(ForeignKey("api_keys.id"))
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)


class WebhookDelivery(Base):
    """One event for one webhook (the outbox): queued with the alarm change that caused it,
    sent by a worker, retried with back-off; every attempt is kept in ``attempt_log``."""

    __tablename__ = "webhook_deliveries"
    __table_args__ = (
        CheckConstraint(_in("status", DELIVERY_STATUSES), name="status"),
        Index("ix_webhook_deliveries_status_next", "status", "next_attempt_at"),
        Index("ix_webhook_deliveries_webhook", "webhook_id", "id"),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    webhook_id: Mapped[int] = mapped_column(ForeignKey("webhooks.id", ondelete="CASCADE"))
    event: Mapped[str] = mapped_column(String(50))
    alarm_id: Mapped[int | None] = mapped_column(ForeignKey("alarms.id", ondelete="SET NULL"))
    payload: Mapped[str] = mapped_column(Text)
    status: Mapped[str] = mapped_column(String(20), default="pending")
    attempts: Mapped[int] = mapped_column(Integer, default=0)
    next_attempt_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)
    last_status_code: Mapped[int | None] = mapped_column(Integer)
    last_error: Mapped[str | None] = mapped_column(Text)
    attempt_log: Mapped[list[dict[str, Any]]] = mapped_column(JSON, default=list)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)
    delivered_at: Mapped[datetime | None] = mapped_column(UTCDateTime)


class PassHealth(Base):
    """The station's health in one pass, as its newest successful job's analysis saw it.

    ``analysed`` false: the pass could not be taken apart (``error`` says why; no channels). The
    quality fields are the detector's (:class:`detector.analysis.PassAnalysis`): its pass flags
    (``short_quiet_recording``), its notes, the quiet recording before and after the train, the
    observable zone of each rail (``covered_m``) and how many wheels' revolutions it did not
    cover, each rail's noise floor of the dynamic part.
    """

    __tablename__ = "pass_health"
    __table_args__ = (Index("ix_pass_health_station_recorded", "station_id", "recorded_at"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    pass_id: Mapped[int] = mapped_column(ForeignKey("passes.id", ondelete="CASCADE"), unique=True)
    job_id: Mapped[int] = mapped_column(ForeignKey("jobs.id", ondelete="CASCADE"))
    station_id: Mapped[str] = mapped_column(String(STATION_ID_LENGTH))
    recorded_at: Mapped[datetime] = mapped_column(UTCDateTime)
    analysed: Mapped[bool] = mapped_column(Boolean)
    error: Mapped[str | None] = mapped_column(Text)
    flags: Mapped[list[str]] = mapped_column(JSON, default=list)
    notes: Mapped[list[str]] = mapped_column(JSON, default=list)
    quiet_before_m: Mapped[float | None] = mapped_column(Float)
    quiet_after_m: Mapped[float | None] = mapped_column(Float)
    covered_m: Mapped[dict[str, float] | None] = mapped_column(JSON)
    wheels_not_covered: Mapped[int] = mapped_column(Integer, default=0)
    noise_floor_n: Mapped[dict[str, float] | None] = mapped_column(JSON)
    channels: Mapped[int] = mapped_column(Integer, default=0)
    working_channels: Mapped[int] = mapped_column(Integer, default=0)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)


class ChannelHealthRow(Base):
    """One pad-load channel in one pass (:class:`detector.health.ChannelHealth`): its state,
    the detector's flags and figures, and whether the analysis used it (``used``) and judged
    impacts with it (``working``: used, neither noisy nor low in response)."""

    __tablename__ = "channel_health"
    __table_args__ = (
        UniqueConstraint("pass_id", "sleeper", "rail"),
        CheckConstraint(_in("rail", SIDES), name="rail"),
        CheckConstraint(_in("state", CHANNEL_STATES), name="state"),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    pass_id: Mapped[int] = mapped_column(ForeignKey("passes.id", ondelete="CASCADE"))
    sleeper: Mapped[int] = mapped_column(Integer)
    rail: Mapped[str] = mapped_column(String(10))
    state: Mapped[str] = mapped_column(String(20))
    flags: Mapped[list[str]] = mapped_column(JSON, default=list)
    used: Mapped[bool] = mapped_column(Boolean)
    working: Mapped[bool] = mapped_column(Boolean)
    noise_n: Mapped[float | None] = mapped_column(Float)
    offset_n: Mapped[float | None] = mapped_column(Float)
    drift_n_per_s: Mapped[float | None] = mapped_column(Float)
    relative_response: Mapped[float | None] = mapped_column(Float)
    saturated_fraction: Mapped[float | None] = mapped_column(Float)
    message: Mapped[str | None] = mapped_column(Text)
