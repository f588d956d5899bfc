"""Webhooks: alarm events POSTed to the integrators' receivers, signed, retried, logged.

A delivery is a row of ``webhook_deliveries`` (an outbox), queued in the same transaction as the
alarm change that caused it (:mod:`service.fleet.alarms`): a new ``exceeds`` (``alarm.exceeds``) or
a reopened alarm (``alarm.reopened``); and, to the webhooks that name it, ``station.status``: a
station's status (:mod:`service.fleet.station_health`) changed with an assessed pass, queued in
the transaction that stored it. Workers send them (:func:`deliver_due`, in a thread of its
own beside the job loop), so a receiver that is down or slow never holds up ingestion or assessment.
A delivery that is not answered with a 2xx is retried after ``webhook_retry_base_s``, then twice,
four times… as long, up to ``webhook_max_attempts``, then marked ``failed``; every attempt is kept
in its log.

Targets: only where the operator's policy allows (:mod:`service.integrations.webhook_targets`:
https, public addresses, the allow-list), checked at registration and again at every attempt, the
connection made to the address that was checked; redirects are never followed (a 3xx is a failed
attempt). A delivery whose target is refused at delivery time is not sent and is ``failed`` at once.

Signature (as Stripe does it): the header ``Scalewatch-Signature: t=<unix time>,v1=<hex>``,
where ``<hex>`` is HMAC-SHA256, keyed with the webhook's secret, of ``"<unix time>." + body``.
A receiver checks the HMAC and refuses a time too far from its own clock (a replay).
"""

from __future__ import annotations

import hashlib
import hmac
import json
import logging
import secrets
import time
from dataclasses import dataclass
from datetime import datetime, timedelta
from typing import Any

import httpx
from sqlalchemy import select
from sqlalchemy.orm import Session, sessionmaker

from service.integrations.webhook_targets import (
    PinnedTransport,
    Resolver,
    TargetPolicy,
    TargetRefused,
    system_resolver,
)
from service.store.db import utcnow
from service.store.models import Alarm, Vehicle, Webhook, WebhookDelivery, Wheel

log = logging.getLogger("scalewatch.webhooks")

EVENTS = ("alarm.exceeds", "alarm.reopened")
"""The events of a webhook registered without a list: the alarm events."""
STATION_EVENTS = ("station.status",)
"""Sent only to webhooks that name them: a station's status changed with an assessed pass."""
ALL_EVENTS = EVENTS + STATION_EVENTS
SIGNATURE_HEADER = "Scalewatch-Signature"
MAX_BACKOFF_S = 3600.0


def new_secret() -> str:
    return "whsec_" + secrets.token_urlsafe(24)


def signature(secret: str, timestamp: int, body: bytes) -> str:
    """The hex HMAC-SHA256 of ``"<timestamp>." + body`` keyed with ``secret``."""
    message = str(timestamp).encode() + b"." + body
    return hmac.new(secret.encode(), message, hashlib.sha256).hexdigest()


def signature_header(secret: str, body: bytes, timestamp: int | None = None) -> str:
    timestamp = int(time.time()) if timestamp is None else timestamp
    return f"t={timestamp},v1={signature(secret, timestamp, body)}"


def verify(secret: str, header: str, body: bytes, tolerance_s: float = 300) -> bool:
    """Whether ``header`` signs ``body`` with ``secret`` at a time within ``tolerance_s``."""
    try:
        parts = dict(item.split("=", 1) for item in header.split(","))
        timestamp = int(parts["t"])
    except (ValueError, KeyError):
        return False
    if abs(time.time() - timestamp) > tolerance_s:
        return False
    return hmac.compare_digest(parts.get("v1", ""), signature(secret, timestamp, body))


def _payload(session: Session, alarm: Alarm, event: str) -> dict[str, Any]:
    wheel = session.get(Wheel, alarm.wheel_id)
    vehicle = session.get(Vehicle, wheel.vehicle_id) if wheel else None
    return {
        "event": event,
        "occurred_at": utcnow().isoformat().replace("+00:00", "Z"),
        "alarm": {
            "id": alarm.id,
            "url": f"/api/v1/alarms/{alarm.id}",
            "state": alarm.state,
            "level": alarm.level,
            "height_mm": alarm.height_mm,
            "speed_limit_kmh": alarm.speed_limit_kmh,
            "station_id": alarm.station_id,
            "pass_id": alarm.last_pass_id,
            "recorded_at": alarm.last_seen_at.isoformat().replace("+00:00", "Z"),
            "reopened": alarm.reopened,
            "wheel_id": alarm.wheel_id,
            "vehicle_id": vehicle.external_id if vehicle else None,
            "vehicle_type": vehicle.vehicle_type if vehicle else None,
            "axle": wheel.axle if wheel else None,
            "side": wheel.side if wheel else None,
        },
    }


def _wanting(session: Session, event: str) -> list[Webhook]:
    return [
        h
        for h in session.scalars(select(Webhook).where(Webhook.active.is_(True))).all()
        if event in (h.events or EVENTS)
    ]


def enqueue(session: Session, alarm: Alarm, event: str) -> int:
    """Queue ``event`` of ``alarm`` for every active webhook that wants it (not committed)."""
    hooks = _wanting(session, event)
    if not hooks:
        return 0
    return _add(session, hooks, event, _payload(session, alarm, event), alarm.id)


def enqueue_station_status(
    session: Session,
    *,
    station_id: str,
    status: str,
    previous: str,
    why: str,
    pass_id: int,
    recorded_at: datetime,
) -> int:
    """Queue ``station.status`` (a station's status changed with an assessed pass) for every
    active webhook that names it (not committed)."""
    event = "station.status"
    hooks = _wanting(session, event)
    if not hooks:
        return 0
    payload = {
        "event": event,
        "occurred_at": utcnow().isoformat().replace("+00:00", "Z"),
        "station": {
            "id": station_id,
            "url": f"/api/v1/stations/{station_id}/health",
            "status": status,
            "previous": previous,
            "why": why,
            "pass_id": pass_id,
            "recorded_at": recorded_at.isoformat().replace("+00:00", "Z"),
        },
    }
    return _add(session, hooks, event, payload, None)


def _add(
    session: Session,
    hooks: list[Webhook],
    event: str,
    payload: dict[str, Any],
    alarm_id: int | None,
) -> int:
    body = json.dumps(payload, separators=(",", ":"))
    now = utcnow()
    for hook in hooks:
        session.add(
            WebhookDelivery(
                webhook_id=hook.id,
                event=event,
                alarm_id=alarm_id,
                payload=body,
                status="pending",
                attempts=0,
                next_attempt_at=now,
                attempt_log=[],
                created_at=now,
            )
        )
    return len(hooks)


@dataclass(frozen=True)
class _Due:
    id: int
    url: str
    secret: str
    event: str
    payload: str
    attempt: int


def _send(
    due: _Due, timeout_s: float, policy: TargetPolicy, resolver: Resolver
) -> tuple[int | None, str | None, bool]:
    """POST one delivery: ``(HTTP status or None, the problem or None, whether the target is
    refused)``. The target is checked again here (:class:`PinnedTransport`: the DNS may have
    changed since registration, or the operator's allow-list); a refused one is not sent."""
    body = due.payload.encode()
    headers = {
        "Content-Type": "application/json",
        "User-Agent": "scalewatch-webhooks/1",
        "Scalewatch-Event": due.event,
        "Scalewatch-Delivery": str(due.id),
        SIGNATURE_HEADER: signature_header(due.secret, body),
    }
    try:
        with (
            httpx.Client(
                transport=PinnedTransport(policy, resolver),
                timeout=httpx.Timeout(timeout_s),
                follow_redirects=False,
                trust_env=False,
            ) as client,
            client.stream("POST", due.url, content=body, headers=headers) as answer,
        ):
            code = answer.status_code
    except TargetRefused as exc:
        return None, f"{exc.code}: {exc.message}", exc.permanent
    except (httpx.HTTPError, httpx.InvalidURL, OSError, ValueError) as exc:
        return None, f"{type(exc).__name__}: {exc}", False
    if 200 <= code < 300:
        return code, None, False
    if 300 <= code < 400:
        return code, f"HTTP {code} (redirects are not followed)", False
    return code, f"HTTP {code}", False


def deliver_due(
    sessions: sessionmaker[Session],
    *,
    timeout_s: float,
    retry_base_s: float,
    max_attempts: int,
    batch: int = 20,
    policy: TargetPolicy | None = None,
    resolver: Resolver = system_resolver,
) -> int:
    """Send the deliveries that are due; the number attempted.

    Every target is checked against ``policy`` (default: https to public addresses only) at
    each attempt: a delivery whose target is now refused is not sent and is ``failed`` at once,
    its reason in ``last_error`` (a host that does not resolve is retried).

    Each is first leased (its next attempt moved past the send's timeout) in a short
    transaction, so that two workers never send the same delivery at once; then sent without
    any transaction open; then its outcome stored.
    """
    policy = policy or TargetPolicy()
    now = utcnow()
    with sessions() as session:
        rows = session.execute(
            select(WebhookDelivery, Webhook)
            .join(Webhook, Webhook.id == WebhookDelivery.webhook_id)
            .where(
                WebhookDelivery.status == "pending",
                WebhookDelivery.next_attempt_at <= now,
                Webhook.active.is_(True),  # a deleted webhook gets nothing more
            )
            .order_by(WebhookDelivery.next_attempt_at, WebhookDelivery.id)
            .limit(batch)
            .with_for_update(skip_locked=True, of=WebhookDelivery)
        ).all()
        due = []
        for delivery, hook in rows:
            delivery.attempts += 1
            delivery.next_attempt_at = now + timedelta(seconds=2 * timeout_s + 30)
            due.append(
                _Due(
                    delivery.id,
                    hook.url,
                    hook.secret,
                    delivery.event,
                    delivery.payload,
                    delivery.attempts,
                )
            )
        session.commit()
    for item in due:
        started = time.monotonic()
        code, problem, refused = _send(item, timeout_s, policy, resolver)
        elapsed_ms = round(1000 * (time.monotonic() - started), 1)
        ok = code is not None and 200 <= code < 300
        with sessions() as session:
            stored = session.get(WebhookDelivery, item.id)
            if stored is None:
                continue
            at = utcnow()
            stored.last_status_code = code
            stored.last_error = None if ok else problem
            stored.attempt_log = [
                *(stored.attempt_log or []),
                {
                    "attempt": item.attempt,
                    "at": at.isoformat().replace("+00:00", "Z"),
                    "status_code": code,
                    "error": None if ok else problem,
                    "duration_ms": elapsed_ms,
                },
            ]
            if ok:
                stored.status = "delivered"
                stored.delivered_at = at
            elif refused or item.attempt >= max_attempts:
                stored.status = "failed"
            else:
                backoff = min(retry_base_s * 2 ** (item.attempt - 1), MAX_BACKOFF_S)
                stored.next_attempt_at = at + timedelta(seconds=backoff)
            session.commit()
        if not ok:
            log.warning("webhook delivery %d, attempt %d: %s", item.id, item.attempt, problem)
    return len(due)
