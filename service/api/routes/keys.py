"""``/api/v1/keys``: API keys (admin). The key itself is shown once, when it is created."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Request, Response, status
from sqlalchemy import select

from service.api.auth import create_key
from service.api.deps import ERRORS, AdminDep, SessionDep, error
from service.api.fields import KeyId
from service.api.schemas import ErrorBody, KeyCreate, KeyCreated, KeyOut
from service.store.db import utcnow
from service.store.models import ApiKey, AuditEvent

router = APIRouter(prefix="/keys", tags=["keys"])


def _out(row: ApiKey) -> dict[str, Any]:
    names = (
        "id",
        "role",
        "name",
        "prefix",
        "created_at",
        "revoked_at",
        "rate_limit_per_minute",
        "max_upload_bytes",
    )
    return {name: getattr(row, name) for name in names}


@router.post("", status_code=status.HTTP_201_CREATED, response_model=KeyCreated, responses=ERRORS)
def new_key(principal: AdminDep, session: SessionDep, body: KeyCreate) -> dict[str, Any]:
    """Create a key of a role; the answer holds the key, which is not shown again."""
    row, key = create_key(session, body.role, body.name)
    row.rate_limit_per_minute = body.rate_limit_per_minute
    row.max_upload_bytes = body.max_upload_bytes
    session.add(
        AuditEvent(
            api_key_id=principal.key_id,
            role=principal.role,
            action="key.create",
            detail={"key_id": row.id, "role": row.role},
        )
    )
    session.commit()
    return _out(row) | {"key": key}


@router.get("", response_model=list[KeyOut], responses=ERRORS)
def list_keys(_: AdminDep, session: SessionDep) -> list[dict[str, Any]]:
    """Every key, without the keys themselves."""
    return [_out(row) for row in session.scalars(select(ApiKey).order_by(ApiKey.id))]


@router.delete(
    "/{key_id:id}",
    status_code=status.HTTP_204_NO_CONTENT,
    responses={**ERRORS, 404: {"model": ErrorBody}},
)
def revoke_key(
    request: Request, principal: AdminDep, session: SessionDep, key_id: KeyId
) -> Response:
    """Revoke a key: it is refused (401) from now on."""
    row = session.get(ApiKey, key_id)
    if row is None:
        raise error(status.HTTP_404_NOT_FOUND, "not_found", f"no key {key_id}")
    if row.revoked_at is None:
        row.revoked_at = utcnow()
        session.add(
            AuditEvent(
                api_key_id=principal.key_id,
                role=principal.role,
                action="key.revoke",
                detail={"key_id": key_id},
            )
        )
        session.commit()
    request.app.state.key_cache.clear()
    return Response(status_code=status.HTTP_204_NO_CONTENT)
