"""``/api/v1/vehicles`` and ``/api/v1/wheels``: vehicles, wheel histories, wheelset events."""

from __future__ import annotations

from datetime import datetime

from pydantic import BaseModel, Field

from service.api.fields import Note, Time
from service.api.schemas.common import AlarmState, EventKind, Level, Side, T, examples


class AlarmBrief(BaseModel):
    id: int
    state: AlarmState
    level: Level
    url: str


class WheelReading(BaseModel):
    """One pass of a wheel: where and when, and our estimate."""

    model_config = examples(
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
    model_config = examples(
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

    model_config = examples(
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

    model_config = examples(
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
