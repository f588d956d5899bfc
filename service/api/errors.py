"""Every error in one shape: ``{"detail": {"code": ..., "message": ...}}`` (docs/api.md#errors).

The routes raise :func:`service.api.deps.error` with their own code. What FastAPI and Starlette
answer by themselves gets the same shape here:

- a request that fails validation (a path, query, header or body field out of bounds, a body
  that is not JSON): 422 ``invalid_request``, the message naming each field and the reason;
- a body that cannot be parsed at all: 400 ``bad_request``;
- an unknown path: 404 ``not_found``; a method the path does not have: 405
  ``method_not_allowed`` with ``Allow`` listing the methods it has.

:func:`document_errors` makes the OpenAPI description say so: every operation's 422 is the
``ErrorBody`` schema (not FastAPI's list of validation errors), and every operation documents
``4XX`` with it.
"""

from __future__ import annotations

import re
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

from service.api.fields import PATTERN_REASONS

CODES = {
    400: "bad_request",
    401: "unauthenticated",
    403: "forbidden",
    404: "not_found",
    405: "method_not_allowed",
    406: "not_acceptable",
    409: "conflict",
    413: "too_large",
    415: "unsupported_media_type",
    422: "invalid_request",
    429: "rate_limited",
}
"""The code of an error raised without one (by Starlette, FastAPI or a library)."""

OPERATIONS = ("get", "put", "post", "delete", "patch", "head", "options")
MAX_REPORTED = 5
"""Validation errors named in one message at most (the rest are counted)."""


def _where(loc: tuple[Any, ...] | list[Any]) -> str:
    parts = [str(p) for p in loc]
    if parts and parts[0] in ("path", "query", "header", "cookie", "body"):
        place, rest = parts[0], parts[1:]
        return f"{'.'.join(rest) or place} ({place})" if rest else place
    return ".".join(parts) or "request"


def _reason(error: dict[str, Any]) -> str:
    if error.get("type") == "string_pattern_mismatch":
        pattern = (error.get("ctx") or {}).get("pattern")
        if pattern in PATTERN_REASONS:
            return PATTERN_REASONS[pattern]
    if error.get("type") == "json_invalid":
        return f"is not valid JSON ({(error.get('ctx') or {}).get('error', 'cannot be parsed')})"
    message = str(error.get("msg", "is invalid")).removeprefix("Value error, ")
    if message[:2].isupper():  # an acronym: "JSON ..."
        return message
    return message[0].lower() + message[1:] if message else "is invalid"


def validation_message(errors: list[dict[str, Any]]) -> str:
    """One line naming every field that failed and why (the first :data:`MAX_REPORTED`)."""
    lines = []
    for e in errors[:MAX_REPORTED]:
        loc = e.get("loc", ())
        where = "body" if e.get("type") == "json_invalid" else _where(loc)
        lines.append(f"{where}: {_reason(e)}")
    if len(errors) > MAX_REPORTED:
        lines.append(f"and {len(errors) - MAX_REPORTED} more")
    return "; ".join(lines) or "the request is invalid"


def body(code: str, message: str) -> dict[str, Any]:
    return {"detail": {"code": code, "message": message}}


async def _validation_error(request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, RequestValidationError)
    errors = [dict(e) for e in exc.errors()]
    return JSONResponse(body("invalid_request", validation_message(errors)), status_code=422)


def _template(path: str) -> re.Pattern[str]:
    parts = re.split(r"(\{[^}]+\})", path)
    return re.compile("".join("[^/]+" if p.startswith("{") else re.escape(p) for p in parts))


def _allowed_methods(request: Request) -> list[str]:
    """The documented methods of the request's path: those of a path without parameters if one
    matches (``/passes/batch`` is not ``/passes/{pass_id}``), else of every template that
    matches (empty for a path the OpenAPI description does not have)."""
    exact: set[str] = set()
    templated: set[str] = set()
    path = request.url.path
    for template, item in request.app.openapi().get("paths", {}).items():
        if "{" not in template:
            if template != path:
                continue
            found = exact
        elif _template(template).fullmatch(path):
            found = templated
        else:
            continue
        methods = {m.upper() for m in item if m in OPERATIONS}
        found.update(methods | ({"HEAD"} if "GET" in methods else set()))
    return sorted(exact or templated)


async def _http_error(request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, StarletteHTTPException)
    headers = dict(exc.headers or {})
    detail = exc.detail
    if isinstance(detail, dict) and {"code", "message"} <= set(detail):
        content = {"detail": detail}
    else:
        code = CODES.get(exc.status_code, f"http_{exc.status_code}")
        content = body(code, str(detail))
    if exc.status_code == 405:
        allowed = _allowed_methods(request)
        if allowed:
            headers["Allow"] = ", ".join(allowed)
    return JSONResponse(content, status_code=exc.status_code, headers=headers or None)


ERROR_REF = "#/components/schemas/ErrorBody"
ANY_4XX = {
    "description": "a refused request: the code says why (docs/api.md#errors); "
    "invalid_request names the field",
    "content": {"application/json": {"schema": {"$ref": ERROR_REF}}},
}


def document_errors(spec: dict[str, Any]) -> dict[str, Any]:
    """The OpenAPI description with every 422 and ``4XX`` answered by ``ErrorBody``."""
    for item in spec.get("paths", {}).values():
        for method, operation in item.items():
            if method not in OPERATIONS:
                continue
            responses = operation.setdefault("responses", {})
            for answer in responses.values():
                for media in (answer.get("content") or {}).values():
                    schema = media.get("schema") or {}
                    if schema.get("$ref") == "#/components/schemas/HTTPValidationError":
                        media["schema"] = {"$ref": ERROR_REF}
                        answer["description"] = ANY_4XX["description"]
            responses.setdefault("4XX", ANY_4XX)
    schemas = spec.get("components", {}).get("schemas", {})
    for name in ("HTTPValidationError", "ValidationError"):
        schemas.pop(name, None)
    return spec


def install(app: FastAPI) -> None:
    """Answer validation errors and HTTP errors in the API's error shape, and document it."""
    app.add_exception_handler(RequestValidationError, _validation_error)
    app.add_exception_handler(StarletteHTTPException, _http_error)
    build = app.openapi

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:
            app.openapi_schema = document_errors(build())
        return app.openapi_schema

    app.openapi = openapi  # type: ignore[method-assign]
