"""``/api/v1/webhooks`` (admin): receivers of alarm events, and their delivery logs."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Query, Request, Response, status
from sqlalchemy import select

from service.api.deps import ERRORS, AdminDep, SessionDep, SettingsDep, error
from service.api.fields import WebhookId
from service.api.schemas import (
    DeliveryOut,
    DeliveryStatus,
    ErrorBody,
    WebhookCreate,
    WebhookCreated,
    WebhookOut,
)
from service.integrations import webhooks
from service.integrations.webhook_targets import TargetRefused
from service.store.models import AuditEvent, Webhook, WebhookDelivery

router = APIRouter(prefix="/webhooks", tags=["webhooks"])
NOT_FOUND: dict[int | str, dict[str, Any]] = {404: {"model": ErrorBody}}


def _out(hook: Webhook) -> dict[str, Any]:
    names = ("id", "url", "events", "description", "active", "created_at")
    return {n: getattr(hook, n) for n in names} | {
        "deliveries_url": f"/api/v1/webhooks/{hook.id}/deliveries"
    }


def _hook(session: SessionDep, webhook_id: int) -> Webhook:
    hook = session.get(Webhook, webhook_id)
    if hook is None:
        raise error(status.HTTP_404_NOT_FOUND, "not_found", f"no webhook {webhook_id}")
    return hook


@router.post(
    "",
    summary="Register a webhook",
    status_code=status.HTTP_201_CREATED,
    response_model=WebhookCreated,
    responses={
        **ERRORS,
        422: {
            "model": ErrorBody,
            "description": "a URL the operator's policy refuses (its code names the reason)",
        },
    },
)
def create_webhook(
    principal: AdminDep, session: SessionDep, settings: SettingsDep, body: WebhookCreate
) -> dict[str, Any]:
    """A receiver URL and the secret its deliveries are signed with (generated when not given;
    the answer shows it, once). Every new ``exceeds`` alarm (``alarm.exceeds``) and every
    reopened alarm (``alarm.reopened``) is POSTed to it, signed, with retries; a station's
    status change (``station.status``) too where ``events`` names it.

    The URL must be one the operator allows (422 otherwise, its code naming the reason):
    ``https`` (``http`` only with ``SCALEWATCH_WEBHOOK_ALLOW_HTTP``), no credentials, a host
    that resolves only to public addresses or is on ``SCALEWATCH_WEBHOOK_ALLOW``
    (``scheme_not_allowed``, ``credentials_in_url``, ``host_not_allowed``,
    ``address_not_allowed``, ``host_unresolvable``, ``bad_url``)."""
    url = str(body.url)
    try:
        settings.webhook_policy.check_url(url)
    except TargetRefused as exc:
        raise error(422, exc.code, f"url: {exc.message}") from None
    hook = Webhook(
        url=url,
        secret=body.secret or webhooks.new_secret(),
        events=list(body.events or webhooks.EVENTS),
        description=body.description,
        active=True,
        created_by=principal.key_id,
    )
    session.add(hook)
    session.flush()
    session.add(
        AuditEvent(
            api_key_id=principal.key_id,
            role=principal.role,
            action="webhook.create",
            detail={"webhook_id": hook.id, "url": hook.url},
        )
    )
    session.commit()
    return _out(hook) | {"secret": hook.secret}


@router.get("", summary="Webhooks", response_model=list[WebhookOut], responses=ERRORS)
def list_webhooks(_: AdminDep, session: SessionDep) -> list[dict[str, Any]]:
    """Every webhook (without its secret)."""
    return [_out(h) for h in session.scalars(select(Webhook).order_by(Webhook.id))]


@router.get(
    "/{webhook_id:id}",
    summary="A webhook",
    response_model=WebhookOut,
    responses={**ERRORS, **NOT_FOUND},
)
def get_webhook(_: AdminDep, session: SessionDep, webhook_id: WebhookId) -> dict[str, Any]:
    return _out(_hook(session, webhook_id))


@router.delete(
    "/{webhook_id:id}",
    summary="Stop a webhook",
    status_code=status.HTTP_204_NO_CONTENT,
    responses={**ERRORS, **NOT_FOUND},
)
def delete_webhook(principal: AdminDep, session: SessionDep, webhook_id: WebhookId) -> Response:
    """No more deliveries to it: those still pending are marked failed, never sent (its log
    stays readable)."""
    hook = _hook(session, webhook_id)
    hook.active = False
    for pending in session.scalars(
        select(WebhookDelivery).where(
            WebhookDelivery.webhook_id == hook.id, WebhookDelivery.status == "pending"
        )
    ):
        pending.status = "failed"
        pending.last_error = "the webhook was deleted before this delivery was sent"
    session.add(
        AuditEvent(
            api_key_id=principal.key_id,
            role=principal.role,
            action="webhook.delete",
            detail={"webhook_id": hook.id},
        )
    )
    session.commit()
    return Response(status_code=status.HTTP_204_NO_CONTENT)


@router.get(
    "/{webhook_id:id}/deliveries",
    summary="The delivery log of a webhook",
    response_model=list[DeliveryOut],
    responses={**ERRORS, **NOT_FOUND},
)
def list_deliveries(
    request: Request,
    _: AdminDep,
    session: SessionDep,
    webhook_id: WebhookId,
    status_: Annotated[DeliveryStatus | None, Query(alias="status")] = None,
    limit: Annotated[int, Query(ge=1, le=1000)] = 100,
) -> list[dict[str, Any]]:
    """Its deliveries, newest first: event, payload, status, every attempt (time, HTTP status
    or error, duration)."""
    _hook(session, webhook_id)
    query = select(WebhookDelivery).where(WebhookDelivery.webhook_id == webhook_id)
    if status_ is not None:
        query = query.where(WebhookDelivery.status == status_)
    rows = session.scalars(query.order_by(WebhookDelivery.id.desc()).limit(limit)).all()
    names = (
        "id event alarm_id status attempts next_attempt_at last_status_code last_error "
        "attempt_log created_at delivered_at"
    ).split()
    return [{n: getattr(d, n) for n in names} | {"payload": d.payload} for d in rows]
