"""``/api/v1/keys``: API keys, as created and as listed."""

from __future__ import annotations

from datetime import datetime

from pydantic import BaseModel, Field

from service.api.fields import Name
from service.api.schemas.common import Role, T, examples
from service.store.models import INTEGER_MAX, JSON_INTEGER_MAX


class KeyCreate(BaseModel):
    model_config = examples({"role": "ingest", "name": "station LT-VLN-017"})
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
    model_config = examples(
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
