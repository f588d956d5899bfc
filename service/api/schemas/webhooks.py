"""``/api/v1/webhooks``: receivers and their deliveries."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any, Literal

from pydantic import AfterValidator, AnyHttpUrl, BaseModel, Field, UrlConstraints

from service.api.fields import Name
from service.api.schemas.common import T, examples
from service.store.models import URL_LENGTH


def _url_fits(url: AnyHttpUrl) -> AnyHttpUrl:
    if len(str(url)) > URL_LENGTH:
        raise ValueError(f"is longer than {URL_LENGTH} characters once normalised")
    return url


WebhookUrl = Annotated[AnyHttpUrl, UrlConstraints(max_length=URL_LENGTH), AfterValidator(_url_fits)]
"""A receiver's URL, no longer than the column that keeps it."""


WebhookEvent = Literal["alarm.exceeds", "alarm.reopened", "station.status"]


DeliveryStatus = Literal["pending", "delivered", "failed"]


class WebhookCreate(BaseModel):
    model_config = examples(
        {"url": "https://maintenance.example.org/hooks/scalewatch", "description": "depot"}
    )
    url: WebhookUrl
    secret: Name | None = Field(None, min_length=16, description="empty: one is generated")
    events: list[WebhookEvent] | None = Field(
        None,
        description="empty: every alarm event (station.status only where it is named)",
    )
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
    model_config = examples(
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
