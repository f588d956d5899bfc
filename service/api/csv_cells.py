"""CSV cells that a spreadsheet cannot run: OWASP's rule against CSV (formula) injection.

A spreadsheet reads a cell that begins with ``=``, ``+``, ``-`` or ``@`` as a formula (and a
tab or carriage return before one of them is skipped), so a station id, vehicle id or note
sent by a client could run a formula on the machine of whoever opens an export. Every CSV the
service writes (the API's ``text/csv`` answers, ``scalewatch assess --csv``) passes its cells
through :func:`safe_cell`: such a cell is prefixed with a single quote (``'``), which the
spreadsheet shows as text, while a cell that is exactly a decimal number (``-1.5``,
``+3``, ``-2.5e-3``) is left as it is: a number cannot be a formula, and a negative height or
offset stays a number. The csv module quotes a cell with a separator, a quote or a line break
as usual.

References: OWASP, "CSV Injection", https://owasp.org/www-community/attacks/CSV_Injection
"""

from __future__ import annotations

import re

FORMULA_STARTS = ("=", "+", "-", "@", "\t", "\r")
"""The characters that make a spreadsheet read a cell as a formula (OWASP)."""

_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")


def safe_cell(text: str) -> str:
    """``text`` as a CSV cell a spreadsheet shows as it is: prefixed with ``'`` when it begins
    with a formula character (:data:`FORMULA_STARTS`) and is not a plain decimal number."""
    if text.startswith(FORMULA_STARTS) and _NUMBER.fullmatch(text) is None:
        return "'" + text
    return text
