"""``/api/v1/me``, ``/api/v1/overview``, ``/api/v1/wheels/{id}/assessment``: the dashboard."""

from __future__ import annotations

from datetime import datetime
from typing import Any

from pydantic import BaseModel, Field

from service.api.schemas.common import Level, Role, StationHealthWord, T, examples
from service.api.schemas.passes import PassSummary


class Me(BaseModel):
    """The key that calls: what the dashboard may offer with it."""

    model_config = examples(
        {"key_id": 3, "role": "read", "name": "duty desk", "prefix": "sw_Ab12Cd"}
    )
    key_id: int
    role: Role
    name: str | None
    prefix: str


class StationOverview(BaseModel):
    """A station over the overview's window, and its health."""

    model_config = examples(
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

    model_config = examples(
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

    model_config = examples(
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
