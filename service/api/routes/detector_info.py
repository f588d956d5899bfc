"""``/api/v1/policy`` and ``/api/v1/library``: what the detector judges with.

The library answers 503 with ``library_unavailable`` and the reason while its files cannot be
read (the server's log has the path).
"""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, status

from service.api.deps import ERRORS, ReadDep, error
from service.api.schemas import ErrorBody
from service.pipeline.assessor import Unavailable, library_document, policy_document

router = APIRouter(tags=["detector"])

UNAVAILABLE: dict[int | str, dict[str, Any]] = {
    503: {
        "model": ErrorBody,
        "description": "the signature library cannot be read",
        "content": {
            "application/json": {
                "example": {
                    "detail": {
                        "code": "library_unavailable",
                        "message": "the signature library 'library-default' cannot be read "
                        "(LibraryError); the server's log has the details",
                    }
                }
            }
        },
    }
}


@router.get("/policy", responses=ERRORS)
def get_policy(_: ReadDep) -> dict[str, Any]:
    """The operating policy in force: limits, speed tables, physics rule, its version."""
    return policy_document()


@router.get("/library", responses={**ERRORS, **UNAVAILABLE})
def get_library(_: ReadDep) -> dict[str, Any]:
    """The signature library in use: its version, grid and provenance."""
    try:
        return library_document()
    except Unavailable as exc:
        raise error(status.HTTP_503_SERVICE_UNAVAILABLE, exc.code, exc.message) from exc
