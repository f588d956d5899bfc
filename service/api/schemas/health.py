"""``/healthz`` and ``/readyz``."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel

from service.api.schemas.common import examples


class Health(BaseModel):
    model_config = examples({"status": "ok"})
    status: str


class Readiness(BaseModel):
    model_config = examples(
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
