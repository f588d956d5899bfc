"""``/healthz`` (the process answers) and ``/readyz`` (database at the newest schema, library)."""

from __future__ import annotations

import logging
from typing import Any

from fastapi import APIRouter, Request
from fastapi.responses import JSONResponse

from service.api.schemas import Health, Readiness
from service.pipeline.assessor import Unavailable, library_document
from service.store.migrate import current_revision, head_revision

router = APIRouter(tags=["health"])


@router.get("/healthz", response_model=Health)
def healthz() -> dict[str, str]:
    """Liveness: the process answers (no check of its dependencies)."""
    return {"status": "ok"}


def _database(request: Request) -> dict[str, Any]:
    try:
        with request.app.state.engine.connect() as conn:
            revision = current_revision(conn)
    except Exception as exc:
        return {"ok": False, "detail": f"unreachable: {type(exc).__name__}"}
    head = head_revision()
    if revision != head:
        return {"ok": False, "detail": f"revision {revision}, the code needs {head}"}
    return {"ok": True, "detail": f"revision {revision} (head)"}


def _library() -> dict[str, Any]:
    try:
        library_document()
    except Unavailable as exc:
        return {"ok": False, "detail": exc.message}
    except Exception as exc:  # the reason (and the library's path) goes to the log only
        logging.getLogger("scalewatch.api").warning("the library cannot load: %s", exc)
        return {"ok": False, "detail": f"cannot load: {type(exc).__name__}"}
    return {"ok": True, "detail": "loaded"}


@router.get("/readyz", response_model=Readiness, responses={503: {"model": Readiness}})
def readyz(request: Request) -> JSONResponse:
    """Readiness: the database answers at the newest schema and the library loads (else 503)."""
    checks = {"database": _database(request), "library": _library()}
    ready = all(check["ok"] for check in checks.values())
    body = {"status": "ready" if ready else "not_ready", "checks": checks}
    return JSONResponse(body, status_code=200 if ready else 503)
