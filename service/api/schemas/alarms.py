"""``/api/v1/alarms`` and ``/api/v1/accuracy``: alarms, their lifecycle, the field accuracy."""

from __future__ import annotations

from datetime import datetime

from pydantic import BaseModel, Field

from service.api.fields import Note
from service.api.schemas.common import AlarmState, CloseReason, Level, Side, T, examples


class AlarmOut(BaseModel):
    """A wheel at watch, exceeds or unknown, and where its lifecycle stands."""

    model_config = examples(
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
    model_config = examples({"note": "booked for the wheel lathe"})
    note: Note | None = None


class AlarmClose(BaseModel):
    model_config = examples({"reason": "false_alarm", "note": "checked by hand: clean tread"})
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
