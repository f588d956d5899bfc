"""What the bodies of several resources share: the Error shape, the levels and states, the
examples helper."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict

Level = Literal["ok", "watch", "exceeds", "unknown"]


PassStatus = Literal["queued", "processing", "processed", "failed"]


JobStatus = Literal["queued", "running", "succeeded", "failed"]


Role = Literal["read", "ingest", "maintenance", "admin"]


StationHealthWord = Literal["ok", "degraded", "failing", "silent"]
"""A station's status (the dashboard's overview, ``/stations/{id}/health``)."""


T = "2025-03-01T12:00:00.250000Z"


def examples(*examples: dict[str, Any]) -> ConfigDict:
    return ConfigDict(json_schema_extra={"examples": list(examples)})


class Error(BaseModel):
    """What went wrong: a stable code and a message for a person."""

    model_config = examples(
        {"code": "truncated", "message": "the file ends at byte 5120 inside a record"}
    )
    code: str
    message: str


class ErrorBody(BaseModel):
    model_config = examples({"detail": {"code": "not_found", "message": "no pass 42"}})
    detail: Error


AlarmState = Literal["open", "acknowledged", "closed"]


CloseReason = Literal[
    "wheelset_replaced", "wheelset_reprofiled", "false_alarm", "repaired", "other"
]


EventKind = Literal["replaced", "reprofiled", "measured"]


Side = Literal["left", "right"]
