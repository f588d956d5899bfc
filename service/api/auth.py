"""API keys: generation, hashing, lookup and roles.

A key is ``sw_`` followed by 43 URL-safe characters (256 random bits). Only its SHA-256 is
stored (a key of that entropy needs no slow hash), with its first characters (``prefix``) so that
a person can tell keys apart; the key itself is shown once, when it is created, and never
logged.

Roles: ``read`` (every GET), ``ingest`` (upload passes), ``maintenance`` (the maintenance
routes), ``admin`` (keys, retries, and everything the others may do).
"""

from __future__ import annotations

import hashlib
import secrets

from sqlalchemy import select
from sqlalchemy.orm import Session

from service.store.models import ROLES, ApiKey, AuditEvent

KEY_PREFIX = "sw_"
PREFIX_CHARS = 10


def generate_key() -> str:
    """A new random API key."""
    return KEY_PREFIX + secrets.token_urlsafe(32)


def hash_key(key: str) -> str:
    """The stored form of a key: its SHA-256, hex."""
    return hashlib.sha256(key.encode()).hexdigest()


def role_allows(held: str, needed: str) -> bool:
    """Whether a key of role ``held`` may use a route that needs ``needed`` (admin: all)."""
    return held == needed or held == "admin"


def create_key(session: Session, role: str, name: str | None = None) -> tuple[ApiKey, str]:
    """Store a new key of ``role``; return its row and the key (shown once). Commits."""
    if role not in ROLES:
        raise ValueError(f"unknown role {role!r}; one of {', '.join(ROLES)}")
    key = generate_key()
    row = ApiKey(key_hash=hash_key(key), prefix=key[:PREFIX_CHARS], role=role, name=name)
    session.add(row)
    session.flush()
    session.add(
        AuditEvent(api_key_id=row.id, role=role, action="key.create", detail={"name": name})
    )
    session.commit()
    return row, key


def find_key(session: Session, key: str) -> ApiKey | None:
    """The live (not revoked) key row for ``key``, or None."""
    row = session.scalars(select(ApiKey).where(ApiKey.key_hash == hash_key(key))).first()
    if row is None or row.revoked_at is not None:
        return None
    return row
