"""``/api/v1/passes/batch`` and ``/api/v1/assess``: a batch of recordings, and an assessment
without storage."""

from __future__ import annotations

from datetime import datetime
from typing import Any

from pydantic import BaseModel, Field

from service.api.schemas.common import examples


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
    model_config = examples(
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
