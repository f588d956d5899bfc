"""CSV as well as JSON: ``Accept: text/csv`` on ``/alarms``, ``/vehicles/{id}``, ``/passes/{id}``.

One row per alarm or per wheel; nested values (intervals, probability maps) are written as JSON
in their cell, times in RFC 3339 (UTC, ``Z``), an absent value as an empty cell. A text that a
spreadsheet would read as a formula is written with a leading ``'`` (:mod:`service.api.csv_cells`).
"""

from __future__ import annotations

import csv
import io
import json
import re
from collections.abc import Iterable, Mapping, Sequence
from datetime import datetime
from typing import Any

from fastapi import Request
from fastapi.responses import Response

from service.api.csv_cells import safe_cell

CSV_TYPE = "text/csv"


def wants_csv(request: Request) -> bool:
    """Whether the client asked for CSV (``Accept: text/csv`` before any JSON type)."""
    accept = request.headers.get("accept", "").lower()
    if CSV_TYPE not in accept:
        return False
    json_at = accept.find("application/json")
    return json_at < 0 or accept.find(CSV_TYPE) < json_at


def cell(value: Any) -> str:
    """One CSV cell, neutralised against formula injection (:func:`service.api.csv_cells.safe_cell`:
    a text beginning with ``=``, ``+``, ``-``, ``@``, tab or CR gets a leading ``'``; a plain
    number such as ``-1.5`` stays a number)."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, datetime):
        return value.isoformat().replace("+00:00", "Z")
    if isinstance(value, list | dict | tuple):
        return safe_cell(json.dumps(value, separators=(",", ":")))
    return safe_cell(str(value))


def csv_response(
    rows: Iterable[Mapping[str, Any]], columns: Sequence[str], filename: str
) -> Response:
    """A ``text/csv`` answer with a header row of ``columns``."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\r\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow([cell(row.get(c)) for c in columns])
    safe_name = re.sub(r"[^A-Za-z0-9._-]", "_", filename)  # ids from clients: no quotes, no CR
    return Response(
        out.getvalue(),
        media_type="text/csv; charset=utf-8",
        headers={"Content-Disposition": f'attachment; filename="{safe_name}"'},
    )


CSV_CONTENT: dict[int | str, dict[str, Any]] = {
    200: {"content": {CSV_TYPE: {"schema": {"type": "string"}}}},
}
"""OpenAPI: the route also answers ``text/csv``."""
