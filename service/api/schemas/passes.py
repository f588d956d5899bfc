"""``/api/v1/passes``: an upload's answer, the list of passes, a pass's report, reassessment."""

from __future__ import annotations

from datetime import datetime
from typing import Any, Literal

from pydantic import BaseModel, Field

from service.api.fields import StationId, Time
from service.api.schemas.common import Level, PassStatus, T, examples
from service.api.schemas.jobs import JobOut
from service.api.schemas.stations import PassHealthOut


class PassAccepted(BaseModel):
    """The answer to an upload: the pass, its status and where its job is."""

    model_config = examples(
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

    model_config = examples(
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

    model_config = examples(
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
    health: PassHealthOut | None = Field(
        None,
        description="the station's health in the pass: every pad-load channel's state and the "
        "pass's quality, as the assessment's analysis found them (none before it is assessed)",
    )
    assessments: list[AssessmentVersion] | None = Field(
        None, description="with ?history=true: every assessment of the pass, newest first"
    )


class PassFound(BaseModel):
    model_config = examples(
        {"id": 42, "status": "processed", "sha256": "9f2c…", "url": "/api/v1/passes/42"}
    )
    id: int
    status: PassStatus
    sha256: str
    url: str


class ReassessQuery(BaseModel):
    model_config = examples({"station": "LT-VLN-017", "since": "2025-03-01T00:00:00Z"})
    station: StationId | None = None
    since: Time | None = Field(None, description="recorded at or after")
    until: Time | None = Field(None, description="recorded before")


class Reassessed(BaseModel):
    queued: int
    skipped: int = Field(description="passes with a job already queued or running")
    job_ids: list[int]
