"""Dependencies of the routes: settings, database sessions, and API-key authentication.

``Authorization: Bearer KEY``: no key (or an unknown or revoked one) is 401, a key whose role
does not allow the route is 403. The key is looked up by its hash; it is never logged. A key in
the URL (``?api_key=`` and the like) is refused, 400 ``key_in_url`` (:mod:`service.api.redact`).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Awaitable, Callable, Iterator
from dataclasses import dataclass
from typing import Annotated, Any

from fastapi import Depends, HTTPException, Request, status
from fastapi.concurrency import run_in_threadpool
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from sqlalchemy.orm import Session, sessionmaker

from service.api.auth import find_key, hash_key, role_allows
from service.api.redact import key_parameter
from service.api.schemas import ErrorBody
from service.pipeline.ingest import Principal
from service.settings import Settings

KEY_CACHE_S = 2.0
"""How long a looked-up key is trusted before it is looked up again (a revoked key is refused
within this time)."""


@dataclass(frozen=True)
class KeyInfo:
    id: int
    role: str
    rate_limit_per_minute: int | None
    max_upload_bytes: int | None


class RateLimiter:
    """Token buckets per API key: ``limit`` requests a minute, bursts up to ``limit``."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.buckets: dict[int, tuple[float, float]] = {}

    def take(self, key_id: int, limit: int) -> float:
        """Take one token; 0 if there was one, else the seconds until there is."""
        now = time.monotonic()
        rate = limit / 60.0
        with self.lock:
            tokens, at = self.buckets.get(key_id, (float(limit), now))
            tokens = min(float(limit), tokens + (now - at) * rate)
            if tokens >= 1.0:
                self.buckets[key_id] = (tokens - 1.0, now)
                return 0.0
            self.buckets[key_id] = (tokens, now)
            return (1.0 - tokens) / rate


def _cached_key(request: Request, digest: str) -> tuple[bool, KeyInfo | None]:
    """``(True, key)`` for a hash looked up less than ``KEY_CACHE_S`` ago (the key None if it
    was unknown or revoked), ``(False, None)`` when it has to be looked up."""
    cache: dict[str, tuple[float, KeyInfo | None]] = request.app.state.key_cache
    hit = cache.get(digest)
    if hit is not None and time.monotonic() - hit[0] < KEY_CACHE_S:
        return True, hit[1]
    return False, None


def find_key_cached(request: Request, key: str) -> KeyInfo | None:
    """The live key for ``key`` (by its hash), cached for ``KEY_CACHE_S``."""
    cache: dict[str, tuple[float, KeyInfo | None]] = request.app.state.key_cache
    digest = hash_key(key)
    now = time.monotonic()
    known, info = _cached_key(request, digest)
    if known:
        return info
    with get_sessions(request)() as session:
        row = find_key(session, key)
        info = (
            KeyInfo(row.id, row.role, row.rate_limit_per_minute, row.max_upload_bytes)
            if row is not None
            else None
        )
    if len(cache) > 10_000:
        cache.clear()
    cache[digest] = (now, info)
    return info


bearer = HTTPBearer(auto_error=False, description="an API key: `Authorization: Bearer KEY`")


def error(status_code: int, code: str, message: str, **headers: str) -> HTTPException:
    """An HTTP error with the body ``{"detail": {"code": ..., "message": ...}}``."""
    return HTTPException(status_code, {"code": code, "message": message}, headers or None)


def get_settings(request: Request) -> Settings:
    return request.app.state.settings


def get_sessions(request: Request) -> sessionmaker[Session]:
    return request.app.state.sessions


def get_session(request: Request) -> Iterator[Session]:
    with get_sessions(request)() as session:
        yield session


SettingsDep = Annotated[Settings, Depends(get_settings)]
SessionDep = Annotated[Session, Depends(get_session)]
SessionsDep = Annotated[sessionmaker[Session], Depends(get_sessions)]


def require(*roles: str) -> Callable[..., Awaitable[Principal]]:
    """A dependency that admits keys whose role allows one of ``roles`` (admin: every role)."""
    role = " or ".join(f"'{r}'" for r in roles)

    async def check(
        request: Request,
        credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(bearer)],
    ) -> Principal:
        # async: a key looked up in the last KEY_CACHE_S is checked on the event loop, without a
        # trip to the thread pool; only a lookup in the database goes there
        in_url = key_parameter(request.url.query)
        if in_url is not None:
            raise error(
                status.HTTP_400_BAD_REQUEST,
                "key_in_url",
                f"an API key is never accepted in the URL (?{in_url}=): URLs end up in logs "
                "and histories; send it as 'Authorization: Bearer KEY' (and revoke a key that "
                "was sent in a URL)",
            )
        challenge = {"WWW-Authenticate": "Bearer"}
        if credentials is None or credentials.scheme.lower() != "bearer":
            raise error(
                status.HTTP_401_UNAUTHORIZED,
                "unauthenticated",
                "send an API key as 'Authorization: Bearer KEY'",
                **challenge,
            )
        known, key = _cached_key(request, hash_key(credentials.credentials))
        if not known:
            key = await run_in_threadpool(find_key_cached, request, credentials.credentials)
        if key is None:
            raise error(
                status.HTTP_401_UNAUTHORIZED,
                "invalid_key",
                "the API key is unknown or revoked",
                **challenge,
            )
        if not any(role_allows(key.role, r) for r in roles):
            raise error(
                status.HTTP_403_FORBIDDEN,
                "forbidden",
                f"this route needs the role {role} (or 'admin'); the key has '{key.role}'",
            )
        settings = get_settings(request)
        limit = key.rate_limit_per_minute or settings.rate_limit_per_minute
        if limit:
            wait_s = request.app.state.limiter.take(key.id, limit)
            if wait_s > 0:
                request.app.state.metrics.rate_limited.inc()
                raise error(
                    status.HTTP_429_TOO_MANY_REQUESTS,
                    "rate_limited",
                    f"this key may make {limit} requests a minute; retry in {wait_s:.1f} s",
                    **{"Retry-After": str(max(1, math.ceil(wait_s)))},
                )
        cap = settings.max_upload_bytes
        if key.max_upload_bytes:
            cap = min(cap, key.max_upload_bytes)
        return Principal(key_id=key.id, role=key.role, max_upload_bytes=cap)

    return check


ReadDep = Annotated[Principal, Depends(require("read"))]
IngestDep = Annotated[Principal, Depends(require("ingest"))]
AdminDep = Annotated[Principal, Depends(require("admin"))]
MaintenanceDep = Annotated[Principal, Depends(require("maintenance"))]
LookupDep = Annotated[Principal, Depends(require("read", "ingest"))]
FleetReadDep = Annotated[Principal, Depends(require("read", "maintenance"))]
"""The maintenance routes' GETs: a ``read`` key or a ``maintenance`` key."""

ERRORS: dict[int | str, dict[str, Any]] = {
    400: {
        "model": ErrorBody,
        "description": "a body that cannot be parsed (bad_request), or an API key in the URL "
        "(key_in_url)",
    },
    401: {"model": ErrorBody, "description": "no API key, or an unknown or revoked one"},
    403: {"model": ErrorBody, "description": "the key's role does not allow this route"},
    422: {
        "model": ErrorBody,
        "description": "a parameter or the body is out of bounds (invalid_request: the message "
        "names the field and the reason), or the route's own check refused it",
    },
}
"""OpenAPI responses every authenticated route shares."""
