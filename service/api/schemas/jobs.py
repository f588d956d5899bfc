"""``/api/v1/jobs``: a job of the queue."""

from __future__ import annotations

from datetime import datetime

from pydantic import BaseModel

from service.api.schemas.common import JobStatus, T, examples


class JobOut(BaseModel):
    """A job of the queue."""

    model_config = examples(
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
