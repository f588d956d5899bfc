"""Request and response bodies of the HTTP API, with the examples that OpenAPI shows."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any, Literal

from pydantic import AfterValidator, AnyHttpUrl, BaseModel, ConfigDict, Field, UrlConstraints

from service.api.fields import Name, Note, StationId, Time
from service.models import INTEGER_MAX, JSON_INTEGER_MAX, URL_LENGTH

Level = Literal["ok", "watch", "exceeds", "unknown"]
PassStatus = Literal["queued", "processing", "processed", "failed"]
JobStatus = Literal["queued", "running", "succeeded", "failed"]
Role = Literal["read", "ingest", "maintenance", "admin"]

T = "2025-03-01T12:00:00.250000Z"


def _url_fits(url: AnyHttpUrl) -> AnyHttpUrl:
    if len(str(url)) > URL_LENGTH:
        raise ValueError(f"is longer than {URL_LENGTH} characters once normalised")
    return url


WebhookUrl = Annotated[AnyHttpUrl, UrlConstraints(max_length=URL_LENGTH), AfterValidator(_url_fits)]
"""A receiver's URL, no longer than the column that keeps it."""


def _examples(*examples: dict[str, Any]) -> ConfigDict:
    return ConfigDict(json_schema_extra={"examples": list(examples)})


class Error(BaseModel):
    """What went wrong: a stable code and a message for a person."""

    model_config = _examples(
        {"code": "truncated", "message": "the file ends at byte 5120 inside a record"}
    )
    code: str
    message: str


class ErrorBody(BaseModel):
    model_config = _examples({"detail": {"code": "not_found", "message": "no pass 42"}})
    detail: Error


class JobOut(BaseModel):
    """A job of the queue."""

    model_config = _examples(
        {
            "id": 7,
            "pass_id": 42,
            "kind": "assess",
            "status": "failed",
            "attempts": 1,
            "max_attempts": 3,
            "error_code": "assessor_error",
            "error_message": "ValueError: no axle found",
            "created_at": T,
            "started_at": T,
            "finished_at": T,
            "heartbeat_at": T,
            "lease_expires_at": None,
            "url": "/api/v1/jobs/7",
        }
    )
    id: int
    pass_id: int
    kind: str
    status: JobStatus
    attempts: int
    max_attempts: int
    error_code: str | None
    error_message: str | None
    created_at: datetime
    started_at: datetime | None
    finished_at: datetime | None
    heartbeat_at: datetime | None
    lease_expires_at: datetime | None
    url: str


class PassAccepted(BaseModel):
    """The answer to an upload: the pass, its status and where its job is."""

    model_config = _examples(
        {
            "id": 42,
            "status": "queued",
            "sha256": "9f2c…",
            "duplicate": False,
            "url": "/api/v1/passes/42",
            "job_id": 7,
            "job_url": "/api/v1/jobs/7",
        }
    )
    id: int
    status: PassStatus
    sha256: str
    duplicate: bool = Field(description="true when the same file was already stored (200)")
    url: str
    job_id: int | None
    job_url: str | None


class PassSummary(BaseModel):
    """A stored pass, without its wheels."""

    model_config = _examples(
        {
            "id": 42,
            "station_id": "LT-VLN-017",
            "recorded_at": T,
            "direction": "increasing",
            "train_id": "IC 123",
            "status": "processed",
            "error_code": None,
            "error_message": None,
            "sha256": "9f2c…",
            "size_bytes": 183_224,
            "raw_format": "mcap",
            "duration_s": 12.5,
            "sample_rate_hz": 10000.0,
            "n_sensors": 12,
            "created_at": T,
            "processed_at": T,
            "url": "/api/v1/passes/42",
        }
    )
    id: int
    station_id: str
    recorded_at: datetime
    direction: str
    train_id: str | None
    status: PassStatus
    error_code: str | None
    error_message: str | None
    sha256: str
    size_bytes: int
    raw_format: str
    duration_s: float
    sample_rate_hz: float
    n_sensors: int
    created_at: datetime
    processed_at: datetime | None
    url: str


class PassPage(BaseModel):
    """One page of passes, newest recording first."""

    items: list[PassSummary]
    total: int
    limit: int
    offset: int
    next: str | None = Field(description="URL of the next page, or null on the last")


class WheelReport(BaseModel):
    """One wheel's assessment: every field of ``scalewatch assess --json --signatures``."""

    model_config = _examples(
        {
            "vehicle": 2,
            "vehicle_id": "505200700012",
            "axle": 3,
            "side": "left",
            "defect": "scale",
            "height_mm": 1.21,
            "height_interval_mm": [1.02, 1.43],
            "p_exceeds": {"0.5": 1.0, "1.0": 0.93},
            "level": "exceeds",
            "speed_limit_kmh": 100.0,
            "rule": "table",
            "policy_version": "2025.1",
            "library_version": "lib-2025-03",
            "residual": 0.08,
            "static_load_kn": 98.4,
            "speed_kmh": 61.2,
            "peak_pad_force_kn": 142.0,
            "impact_force_kn": 231.0,
            "dynamic_ratio": 2.35,
            "reason": None,
            "signature": [0.1, 0.4, 1.0, 0.3],
            "best_match": [0.1, 0.42, 0.97, 0.31],
            "wheel_id": 311,
        }
    )
    vehicle: int
    vehicle_id: str | None
    axle: int
    side: str
    defect: str
    height_mm: float | None
    height_interval_mm: list[float] | None
    p_exceeds: dict[str, float] | None
    level: Level
    speed_limit_kmh: float | None
    rule: str | None
    policy_version: str | None
    library_version: str | None
    residual: float | None
    static_load_kn: float | None
    speed_kmh: float | None
    peak_pad_force_kn: float | None
    impact_force_kn: float | None
    dynamic_ratio: float | None
    reason: str | None
    signature: Any | None
    best_match: Any | None
    wheel_id: int


class AxleReport(BaseModel):
    axle: int
    worst_level: Level | None
    wheels: list[WheelReport]


class VehicleReport(BaseModel):
    """A vehicle of the train, in the order the vehicles passed."""

    position: int = Field(description="1 = the first vehicle to pass the station")
    vehicle_id: str | None
    vehicle_type: str
    orientation: str
    worst_level: Level | None
    speed_limit_kmh: float | None = Field(description="strictest restriction of its wheels")
    axles: list[AxleReport]


class ReportSummary(BaseModel):
    wheels: int
    levels: dict[str, int]
    worst_level: Level | None
    speed_limit_kmh: float | None
    library_version: str | None
    policy_version: str | None


class AssessmentVersion(BaseModel):
    """One assessment of a pass (its first, or a reassessment)."""

    job_id: int
    kind: str
    finished_at: datetime | None
    current: bool = Field(description="the one the report shows")
    library_version: str | None
    policy_version: str | None
    levels: dict[str, int]
    wheels: list[WheelReport]


class PassReport(PassSummary):
    """The per-train report: the pass, its job, and vehicles → axles → wheels."""

    consist: list[dict[str, Any]] | None
    job: JobOut | None
    summary: ReportSummary
    sort: Literal["consist", "severity"]
    vehicles: list[VehicleReport]
    assessments: list[AssessmentVersion] | None = Field(
        None, description="with ?history=true: every assessment of the pass, newest first"
    )


class PassFound(BaseModel):
    model_config = _examples(
        {"id": 42, "status": "processed", "sha256": "9f2c…", "url": "/api/v1/passes/42"}
    )
    id: int
    status: PassStatus
    sha256: str
    url: str


class ReassessQuery(BaseModel):
    model_config = _examples({"station": "LT-VLN-017", "since": "2025-03-01T00:00:00Z"})
    station: StationId | None = None
    since: Time | None = Field(None, description="recorded at or after")
    until: Time | None = Field(None, description="recorded before")


class Reassessed(BaseModel):
    queued: int
    skipped: int = Field(description="passes with a job already queued or running")
    job_ids: list[int]


class KeyCreate(BaseModel):
    model_config = _examples({"role": "ingest", "name": "station LT-VLN-017"})
    role: Role
    name: Name | None = None
    rate_limit_per_minute: int | None = Field(
        None, ge=1, le=INTEGER_MAX, description="requests a minute (empty: the service's limit)"
    )
    max_upload_bytes: int | None = Field(
        None,
        ge=1,
        le=JSON_INTEGER_MAX,
        description="largest body (empty: the service's cap; never above it)",
    )


class KeyOut(BaseModel):
    id: int
    role: Role
    name: str | None
    prefix: str = Field(description="first characters of the key, to tell keys apart")
    created_at: datetime
    revoked_at: datetime | None
    rate_limit_per_minute: int | None = None
    max_upload_bytes: int | None = None


class KeyCreated(KeyOut):
    model_config = _examples(
        {
            "id": 3,
            "role": "ingest",
            "name": "station LT-VLN-017",
            "prefix": "sw_Q2x9aLm",
            "created_at": T,
            "revoked_at": None,
            "key": "sw_Q2x9aLm…",
        }
    )
    key: str = Field(description="the key itself, shown this once only")


class Health(BaseModel):
    model_config = _examples({"status": "ok"})
    status: str


class Readiness(BaseModel):
    model_config = _examples(
        {
            "status": "ready",
            "checks": {
                "database": {"ok": True, "detail": "revision 0001 (head)"},
                "library": {"ok": True, "detail": "loaded"},
            },
        }
    )
    status: Literal["ready", "not_ready"]
    checks: dict[str, dict[str, Any]]


# --- maintenance: vehicles, wheels, events, alarms, accuracy -----------------------------

AlarmState = Literal["open", "acknowledged", "closed"]
CloseReason = Literal[
    "wheelset_replaced", "wheelset_reprofiled", "false_alarm", "repaired", "other"
]
EventKind = Literal["replaced", "reprofiled", "measured"]
Side = Literal["left", "right"]


class AlarmBrief(BaseModel):
    id: int
    state: AlarmState
    level: Level
    url: str


class WheelReading(BaseModel):
    """One pass of a wheel: where and when, and our estimate."""

    model_config = _examples(
        {
            "pass_id": 42,
            "pass_url": "/api/v1/passes/42",
            "recorded_at": T,
            "station_id": "LT-VLN-017",
            "direction": "increasing",
            "history": 0,
            "defect": "scale",
            "level": "watch",
            "height_mm": 0.42,
            "height_interval_mm": [0.35, 0.49],
            "p_exceeds": {"0.5": 0.08},
            "speed_limit_kmh": None,
            "speed_kmh": 61.2,
            "static_load_kn": 58.1,
            "impact_force_kn": 121.0,
            "reason": None,
            "library_version": "lib-2025-03",
            "policy_version": "default@2025.1",
        }
    )
    pass_id: int
    pass_url: str
    recorded_at: datetime
    station_id: str
    direction: str
    history: int = Field(description="0 = the first history; +1 per wheelset replaced/reprofiled")
    defect: str
    level: Level
    height_mm: float | None
    height_interval_mm: list[float] | None
    p_exceeds: dict[str, float] | None
    speed_limit_kmh: float | None
    speed_kmh: float | None
    static_load_kn: float | None
    impact_force_kn: float | None
    reason: str | None
    library_version: str | None
    policy_version: str | None


class WheelOut(BaseModel):
    """A wheel, its latest reading in its current history, and its alarm."""

    id: int
    url: str
    vehicle_id: str | None
    vehicle_url: str
    vehicle_type: str
    axle: int
    side: Side
    history: int | None
    history_since: datetime | None = Field(description="when the current history started")
    latest: WheelReading | None
    alarm: AlarmBrief | None


class Trend(BaseModel):
    model_config = _examples(
        {"estimates": 5, "mm_per_month": 0.43, "mm_per_100_passes": 10.0, "reason": None}
    )
    estimates: int
    mm_per_month: float | None
    mm_per_100_passes: float | None
    reason: str | None = Field(description="why a slope is missing")


class StationSeen(BaseModel):
    station_id: str
    passes: int
    last_seen_at: datetime | None


class Seen(BaseModel):
    passes: int
    first_seen_at: datetime | None
    last_seen_at: datetime | None
    passes_per_month: float | None
    stations: list[StationSeen]


class EarlierHistory(BaseModel):
    history: int
    until: datetime
    passes: int


class WheelHistory(WheelOut):
    """A wheel's estimates across passes (the current history), its trend, where it was seen."""

    trend: Trend
    seen: Seen
    items: list[WheelReading]
    earlier_histories: list[EarlierHistory]


class VehicleOut(BaseModel):
    """A vehicle: every wheel, the worst level, the strictest restriction, when last seen."""

    model_config = _examples(
        {
            "id": 9,
            "vehicle_id": "505200700012",
            "url": "/api/v1/vehicles/505200700012",
            "vehicle_type": "passenger",
            "last_seen_at": T,
            "last_station_id": "LT-VLN-017",
            "worst_level": "exceeds",
            "speed_limit_kmh": 100.0,
            "open_alarms": 1,
            "wheels": [],
        }
    )
    id: int
    vehicle_id: str | None
    url: str
    vehicle_type: str
    last_seen_at: datetime | None
    last_station_id: str | None
    worst_level: Level | None
    speed_limit_kmh: float | None
    open_alarms: int
    wheels: list[WheelOut]


class EventIn(BaseModel):
    """A wheelset event from the workshop."""

    model_config = _examples(
        {
            "kind": "measured",
            "axle": 3,
            "side": "left",
            "measured_height_mm": 1.1,
            "at": T,
            "note": "gauge 17",
        },
        {"kind": "replaced", "axle": 3, "at": T, "note": "wheelset 4411 fitted"},
    )
    kind: EventKind
    axle: int = Field(ge=1, le=64)
    side: Side | None = Field(
        None, description="the wheel (required for measured); empty: both wheels of the axle"
    )
    at: Time | None = Field(None, description="when the work was done; empty: now")
    measured_height_mm: float | None = Field(
        None, ge=0, le=50, description="the measured scale height (kind measured only)"
    )
    note: Note | None = None


class EventOut(BaseModel):
    id: int
    vehicle_id: str | None
    axle: int
    side: Side | None
    kind: EventKind
    at: datetime
    measured_height_mm: float | None
    note: str | None
    created_at: datetime


class AlarmOut(BaseModel):
    """A wheel at watch, exceeds or unknown, and where its lifecycle stands."""

    model_config = _examples(
        {
            "id": 5,
            "url": "/api/v1/alarms/5",
            "wheel_id": 311,
            "wheel_url": "/api/v1/wheels/311",
            "vehicle_id": "505200700012",
            "vehicle_type": "passenger",
            "axle": 3,
            "side": "left",
            "history": 0,
            "state": "acknowledged",
            "level": "exceeds",
            "worst_level": "exceeds",
            "height_mm": 1.21,
            "speed_limit_kmh": 100.0,
            "station_id": "LT-VLN-017",
            "first_pass_id": 40,
            "last_pass_id": 42,
            "opened_at": T,
            "last_seen_at": T,
            "acknowledged_at": T,
            "acknowledged_by": "depot Vilnius",
            "closed_at": None,
            "closed_by": None,
            "close_reason": None,
            "note": "booked for the wheel lathe",
            "reopened": 0,
            "updated_at": T,
        }
    )
    id: int
    url: str
    wheel_id: int
    wheel_url: str
    vehicle_id: str | None
    vehicle_type: str
    axle: int
    side: Side
    history: int
    state: AlarmState
    level: Level
    worst_level: Level
    height_mm: float | None
    speed_limit_kmh: float | None
    station_id: str | None
    first_pass_id: int | None
    last_pass_id: int | None
    opened_at: datetime
    last_seen_at: datetime
    acknowledged_at: datetime | None
    acknowledged_by: str | None = Field(description="the key's name (or its prefix)")
    closed_at: datetime | None
    closed_by: str | None
    close_reason: CloseReason | None
    note: str | None
    reopened: int = Field(description="how often a new exceeding pass reopened it")
    updated_at: datetime


class AlarmEventOut(BaseModel):
    at: datetime
    action: str
    level: str | None
    pass_id: int | None
    by: str | None
    note: str | None


class AlarmDetail(AlarmOut):
    events: list[AlarmEventOut]


class AlarmPage(BaseModel):
    items: list[AlarmOut]
    total: int
    limit: int
    offset: int
    next: str | None


class AlarmAck(BaseModel):
    model_config = _examples({"note": "booked for the wheel lathe"})
    note: Note | None = None


class AlarmClose(BaseModel):
    model_config = _examples({"reason": "false_alarm", "note": "checked by hand: clean tread"})
    reason: CloseReason
    note: Note | None = None


class AccuracyStats(BaseModel):
    measurements: int
    mae_mm: float | None
    bias_mm: float | None = Field(description="mean of estimate − measured")
    rmse_mm: float | None
    verdict_agreement: float | None = Field(description="share of equal exceeds verdicts")
    verdicts: dict[str, int]


class StationAccuracy(AccuracyStats):
    station_id: str


class AccuracyPair(BaseModel):
    station_id: str
    event_id: int
    vehicle_id: str | None
    axle: int
    side: str
    wheel_id: int
    measured_at: datetime
    measured_height_mm: float
    pass_id: int
    recorded_at: datetime
    estimate_mm: float
    level: Level
    error_mm: float
    limit_mm: float
    verdict: str


class Accuracy(BaseModel):
    """Field accuracy: workshop measurements against our estimates, per station."""

    window_days: float
    overall: AccuracyStats
    stations: list[StationAccuracy]
    pairs: list[AccuracyPair]


# --- integrators: webhooks, batches, assessment without storage ---------------------------

WebhookEvent = Literal["alarm.exceeds", "alarm.reopened"]
DeliveryStatus = Literal["pending", "delivered", "failed"]


class WebhookCreate(BaseModel):
    model_config = _examples(
        {"url": "https://maintenance.example.org/hooks/scalewatch", "description": "depot"}
    )
    url: WebhookUrl
    secret: Name | None = Field(None, min_length=16, description="empty: one is generated")
    events: list[WebhookEvent] | None = Field(None, description="empty: every event")
    description: Name | None = None


class WebhookOut(BaseModel):
    id: int
    url: str
    events: list[WebhookEvent]
    description: str | None
    active: bool
    created_at: datetime
    deliveries_url: str


class WebhookCreated(WebhookOut):
    secret: str = Field(description="the signing secret (shown this once)")


class DeliveryOut(BaseModel):
    model_config = _examples(
        {
            "id": 12,
            "event": "alarm.exceeds",
            "alarm_id": 5,
            "status": "delivered",
            "attempts": 2,
            "next_attempt_at": T,
            "last_status_code": 200,
            "last_error": None,
            "attempt_log": [
                {
                    "attempt": 1,
                    "at": T,
                    "status_code": 500,
                    "error": "HTTP 500",
                    "duration_ms": 4.1,
                },
                {"attempt": 2, "at": T, "status_code": 200, "error": None, "duration_ms": 3.2},
            ],
            "created_at": T,
            "delivered_at": T,
            "payload": '{"event":"alarm.exceeds","alarm":{"id":5}}',
        }
    )
    id: int
    event: str
    alarm_id: int | None
    status: DeliveryStatus
    attempts: int
    next_attempt_at: datetime
    last_status_code: int | None
    last_error: str | None
    attempt_log: list[dict[str, Any]]
    created_at: datetime
    delivered_at: datetime | None
    payload: str


class FileResult(BaseModel):
    """What became of one file of a batch."""

    name: str
    status: int = Field(
        description="as for a single upload: 202 stored, 200 already stored, 413 or 422 refused"
    )
    code: str | None = Field(description="the error code of a refused file")
    message: str | None
    id: int | None
    sha256: str | None
    duplicate: bool
    url: str | None


class BatchResult(BaseModel):
    model_config = _examples(
        {
            "files": 2,
            "accepted": 1,
            "duplicates": 0,
            "rejected": 1,
            "results": [
                {
                    "name": "a.mcap",
                    "status": 202,
                    "code": None,
                    "message": None,
                    "id": 42,
                    "sha256": "9f2c…",
                    "duplicate": False,
                    "url": "/api/v1/passes/42",
                },
                {
                    "name": "../b.mcap",
                    "status": 422,
                    "code": "unsafe_path",
                    "message": "'../b.mcap': a path with '..'",
                    "id": None,
                    "sha256": None,
                    "duplicate": False,
                    "url": None,
                },
            ],
        }
    )
    files: int
    accepted: int
    duplicates: int
    rejected: int
    results: list[FileResult]


class AssessOut(BaseModel):
    """The per-wheel assessment of a pass, nothing stored."""

    station_id: str
    recorded_at: datetime
    direction: str
    train_id: str | None
    wheels: list[dict[str, Any]]


# --- the dashboard ------------------------------------------------------------------------


class Me(BaseModel):
    """The key that calls: what the dashboard may offer with it."""

    model_config = _examples(
        {"key_id": 3, "role": "read", "name": "duty desk", "prefix": "sw_Ab12Cd"}
    )
    key_id: int
    role: Role
    name: str | None
    prefix: str


StationHealthWord = Literal["ok", "degraded", "failing", "silent"]


class StationOverview(BaseModel):
    """A station over the overview's window, and its health."""

    model_config = _examples(
        {
            "id": "LT-VLN-017",
            "name": None,
            "last_pass_at": T,
            "last_received_at": T,
            "passes": 31,
            "processed": 29,
            "failed": 1,
            "pending": 1,
            "wheels": 1480,
            "unknown_wheels": 12,
            "health": "degraded",
            "health_reason": "1 of 31 passes failed",
        }
    )
    id: str
    name: str | None
    last_pass_at: datetime | None = Field(description="the newest recording it sent")
    last_received_at: datetime | None = Field(description="the newest upload in the window")
    passes: int
    processed: int
    failed: int
    pending: int = Field(description="queued or being processed")
    wheels: int = Field(description="wheels assessed in the window")
    unknown_wheels: int
    health: StationHealthWord
    health_reason: str


class OverviewPass(PassSummary):
    """A pass of the window, with the verdict of its wheels."""

    wheels: int
    levels: dict[str, int] = Field(description="wheels per level")
    worst_level: Level | None
    speed_limit_kmh: float | None = Field(description="the strictest restriction of the train")
    vehicles: int = Field(description="vehicles of the recorded consist")


class OverviewPasses(BaseModel):
    total: int = Field(description="passes recorded or received in the window")
    limit: int
    items: list[OverviewPass]


class OverviewAlarm(BaseModel):
    """An open or acknowledged alarm, with its estimate's interval and the rule."""

    model_config = _examples(
        {
            "id": 5,
            "url": "/api/v1/alarms/5",
            "wheel_id": 311,
            "vehicle_id": "505200700012",
            "vehicle_key": "505200700012",
            "vehicle_type": "passenger",
            "axle": 3,
            "side": "left",
            "state": "open",
            "level": "exceeds",
            "worst_level": "exceeds",
            "height_mm": 1.21,
            "height_interval_mm": [1.05, 1.38],
            "speed_limit_kmh": 100.0,
            "defect": "scale",
            "rule": "passenger: 1.0 < h ≤ 2.0 mm → 100 km/h",
            "reason": None,
            "station_id": "LT-VLN-017",
            "first_pass_id": 40,
            "last_pass_id": 42,
            "opened_at": T,
            "last_seen_at": T,
            "acknowledged_at": None,
            "acknowledged_by": None,
            "closed_at": None,
            "close_reason": None,
            "note": None,
            "reopened": 0,
            "updated_at": T,
        }
    )
    id: int
    url: str
    wheel_id: int
    vehicle_id: str | None
    vehicle_key: str = Field(description="the id to ask /vehicles/{id} with")
    vehicle_type: str
    axle: int
    side: str
    state: str
    level: Level
    worst_level: Level
    height_mm: float | None
    height_interval_mm: list[float] | None
    speed_limit_kmh: float | None
    defect: str | None
    rule: str | None
    reason: str | None
    station_id: str | None
    first_pass_id: int | None
    last_pass_id: int | None
    opened_at: datetime
    last_seen_at: datetime
    acknowledged_at: datetime | None
    acknowledged_by: str | None
    closed_at: datetime | None
    close_reason: str | None
    note: str | None
    reopened: int
    updated_at: datetime


class OverviewAlarms(BaseModel):
    total: int
    open: int
    acknowledged: int
    by_level: dict[str, int]
    limit: int
    items: list[OverviewAlarm]


class Overview(BaseModel):
    """Everything the dashboard's overview shows (docs/dashboard.md)."""

    generated_at: datetime
    since: datetime
    hours: float
    version: str = Field(description="changes when anything below may have changed")
    stations: list[StationOverview]
    passes: OverviewPasses
    alarms: OverviewAlarms


class WheelsetEventBrief(BaseModel):
    id: int
    kind: str
    at: datetime
    side: str | None
    measured_height_mm: float | None
    note: str | None


class WheelAssessment(BaseModel):
    """A wheel's newest assessment (every field), its limit, and its wheelset's events."""

    model_config = _examples(
        {
            "id": 311,
            "url": "/api/v1/wheels/311",
            "vehicle_id": "505200700012",
            "vehicle_key": "505200700012",
            "vehicle_type": "passenger",
            "axle": 3,
            "side": "left",
            "limit_mm": 0.5,
            "assessment": {
                "pass_id": 42,
                "level": "exceeds",
                "height_mm": 1.21,
                "signature": [0.1, 0.4, 1.0, 0.3],
                "best_match": [0.1, 0.42, 0.97, 0.31],
                "rule": "passenger: 1.0 < h ≤ 2.0 mm → 100 km/h",
            },
            "events": [
                {
                    "id": 1,
                    "kind": "measured",
                    "at": T,
                    "side": "left",
                    "measured_height_mm": 1.1,
                    "note": None,
                }
            ],
        }
    )
    id: int
    url: str
    vehicle_id: str | None
    vehicle_key: str
    vehicle_type: str
    axle: int
    side: str
    limit_mm: float = Field(description="the operating limit of the vehicle type [mm]")
    assessment: dict[str, Any] | None = Field(
        description="every assessment field, and the pass it came from; null before any"
    )
    events: list[WheelsetEventBrief]
