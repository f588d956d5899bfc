"""The bounded types of what clients send: identifiers, free text, ids, pages, times.

Every identifier and text the API accepts (in a body, a query, a path or a header) has the length
of the database column it is compared with or stored in (:mod:`service.store.models`, the one place
the lengths come from) and no control character. Every integer of a path or a query fits the
column it is compared with (ids: PostgreSQL ``INTEGER``, 1…2³¹−1). A value out of bounds is
422 ``invalid_request`` naming the field and the reason (:mod:`service.api.errors`), before any
query runs: neither database sees it, so neither can answer it with a server error.

- identifiers (station, train, vehicle ids; names, secrets, descriptions; ``Idempotency-Key``):
  1 to the column's length characters, none of them a control character (C0 ``U+0000``–
  ``U+001F``, ``DEL``, C1 ``U+0080``–``U+009F``);
- free text (notes): up to :data:`~service.store.models.NOTE_LENGTH` characters, control characters
  refused except tab, line feed and carriage return;
- ids in a path: 1…2³¹−1, else 422 (an id that cannot exist is a malformed request, not a
  missing resource); a segment that is not an integer is not the route (404, or the route
  whose fixed path it is: ``/passes/batch``);
- ``offset``: 0…2³¹−1;
- times: RFC 3339; one that cannot be written in UTC (``0001-01-01T00:00:00+01:00``) is 422.
"""

from __future__ import annotations

import re
from datetime import UTC, datetime
from typing import Annotated, Any

from fastapi import Path, Query, Request
from pydantic import AfterValidator, BeforeValidator, StringConstraints
from starlette.convertors import Convertor, register_url_convertor

from service.store.models import (
    CONTROL_CHARACTERS,
    IDEMPOTENCY_KEY_LENGTH,
    INTEGER_MAX,
    NAME_LENGTH,
    NOTE_LENGTH,
    STATION_ID_LENGTH,
    TRAIN_ID_LENGTH,
    VEHICLE_ID_LENGTH,
)

CONTROL = CONTROL_CHARACTERS
"""The control characters no identifier may hold (C0, DEL, C1), as a regex class body."""
TEXT_CONTROL = "\\x00-\\x08\\x0b\\x0c\\x0e-\\x1f\\x7f-\\x9f"
"""The control characters no free text may hold: :data:`CONTROL` less tab, LF and CR."""
IDENTIFIER_PATTERN = f"^[^{CONTROL}]+$"
TEXT_PATTERN = f"^[^{TEXT_CONTROL}]*$"
SHA256_PATTERN = "^[0-9a-fA-F]{64}$"

PATTERN_REASONS = {
    IDENTIFIER_PATTERN: "holds a control character (U+0000–U+001F, U+007F–U+009F); "
    "identifiers are printable text",
    TEXT_PATTERN: "holds a control character (U+0000–U+001F, U+007F–U+009F other than tab, "
    "line feed and carriage return)",
    SHA256_PATTERN: "is not a SHA-256: 64 hexadecimal digits",
}
"""Why a value that does not match one of these patterns is refused (the 422's message)."""


def identifier(max_length: int) -> StringConstraints:
    """The constraints of an identifier stored in a column of ``max_length`` characters."""
    return StringConstraints(min_length=1, max_length=max_length, pattern=IDENTIFIER_PATTERN)


StationId = Annotated[str, identifier(STATION_ID_LENGTH)]
TrainId = Annotated[str, identifier(TRAIN_ID_LENGTH)]
VehicleId = Annotated[str, identifier(VEHICLE_ID_LENGTH)]
Name = Annotated[str, identifier(NAME_LENGTH)]
"""A key's name, a webhook's description or secret."""
IdempotencyKey = Annotated[str, identifier(IDEMPOTENCY_KEY_LENGTH)]
Note = Annotated[str, StringConstraints(max_length=NOTE_LENGTH, pattern=TEXT_PATTERN)]
Sha256 = Annotated[str, StringConstraints(pattern=SHA256_PATTERN)]


def _in_utc(value: datetime) -> datetime:
    """An aware time that can be written in UTC (a naive one is left to the route, which
    answers ``naive_time``)."""
    if value.tzinfo is not None:
        try:
            value.astimezone(UTC)
        except OverflowError:
            raise ValueError("is outside the years 1…9999 once written in UTC") from None
    return value


RFC3339_START = re.compile(r"[0-9]{4}-[0-9]{2}-[0-9]{2}[Tt ]")


def _rfc3339(value: object) -> object:
    """Only a date-time string: not a number (which pydantic would take for Unix seconds),
    not a date alone."""
    if isinstance(value, datetime):
        return value
    if not isinstance(value, str) or RFC3339_START.match(value) is None:
        raise ValueError("is not an RFC 3339 time (e.g. 2025-03-01T12:00:00Z)")
    return value


Time = Annotated[datetime, BeforeValidator(_rfc3339), AfterValidator(_in_utc)]
"""An RFC 3339 time that has a UTC equivalent."""


class IdConvertor(Convertor[str]):
    """``{name:id}`` in a route's path: a segment that is an integer, of any sign and size.

    A segment that is not (``/passes/batch``, ``/passes/abc``) is not this route (another
    route's, or 404); an integer is handed on as it is, so that its range is checked with the
    other parameters (422 ``invalid_request`` outside 1…2³¹−1)."""

    regex = "-?[0-9]+"

    def convert(self, value: str) -> str:
        return value

    def to_string(self, value: str) -> str:
        return str(value)


register_url_convertor("id", IdConvertor())


def path_id(what: str) -> Any:
    """A path parameter that is an id of a ``what``: 1…2³¹−1."""
    return Path(ge=1, le=INTEGER_MAX, description=f"the {what}'s id")


PassId = Annotated[int, path_id("pass")]
JobId = Annotated[int, path_id("job")]
KeyId = Annotated[int, path_id("key")]
WheelId = Annotated[int, path_id("wheel")]
AlarmId = Annotated[int, path_id("alarm")]
WebhookId = Annotated[int, path_id("webhook")]
VehiclePath = Annotated[
    str,
    Path(
        min_length=1,
        max_length=VEHICLE_ID_LENGTH,
        pattern=IDENTIFIER_PATTERN,
        description="the vehicle's id as the stations report it (or the service's number of "
        "a vehicle without one)",
    ),
]
Sha256Path = Annotated[
    str, Path(pattern=SHA256_PATTERN, description="the file's SHA-256 (64 hex digits)")
]
Offset = Annotated[int, Query(ge=0, le=INTEGER_MAX, description="items to skip")]


def next_link(request: Request, public_url: str, **params: int) -> str:
    """The link to another page of a list: the request's path and query with ``params``
    replaced, under the configured public URL (``SCALEWATCH_PUBLIC_URL``), else relative. The
    Host header never goes into it."""
    url = request.url.include_query_params(**params)
    return f"{public_url}{url.path}?{url.query}"
