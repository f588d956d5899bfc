"""API keys never in a URL, and never in the access log.

A key goes in the ``Authorization`` header only. A request that carries one in its query
(``?api_key=``, ``?key=``, ``?token=``, ``?access_token=``, ``?apikey=``) is refused (400
``key_in_url``, :func:`service.api.deps.require`), but by then the URL is already on its way to
the access log: :class:`AccessLogRedaction` rewrites those parameters' values, and anything that
looks like a key, to ``[redacted]`` before uvicorn's access logger writes the line.
"""

from __future__ import annotations

import logging
import re
from urllib.parse import parse_qsl, urlencode

KEY_PARAMETERS = frozenset({"api_key", "apikey", "key", "token", "access_token"})
"""Query parameters that would carry a credential (refused, and redacted in the log)."""
KEY_LIKE = re.compile(r"sw_[A-Za-z0-9_-]{20,}")
"""An API key (:mod:`service.api.auth`), wherever it appears in a logged URL."""
REDACTED = "[redacted]"


def key_parameter(query: str) -> str | None:
    """The first credential parameter of a query string, or None."""
    for name, _ in parse_qsl(query, keep_blank_values=True):
        if name.lower() in KEY_PARAMETERS:
            return name
    return None


def redact_url(url: str) -> str:
    """``url`` (a path and query) with every credential in it replaced by ``[redacted]``."""
    path, sep, query = url.partition("?")
    if sep:
        pairs = parse_qsl(query, keep_blank_values=True)
        if any(name.lower() in KEY_PARAMETERS for name, _ in pairs):
            query = urlencode(
                [(n, REDACTED if n.lower() in KEY_PARAMETERS else v) for n, v in pairs],
                safe="[]",
            )
    return KEY_LIKE.sub("sw_" + REDACTED, path + sep + query)


class AccessLogRedaction(logging.Filter):
    """A filter of ``uvicorn.access``: its records' URL argument redacted (:func:`redact_url`).

    uvicorn logs ``'%s - "%s %s HTTP/%s" %d'`` with the client, the method, the path with its
    query, the HTTP version and the status."""

    def filter(self, record: logging.LogRecord) -> bool:
        args = record.args
        if isinstance(args, tuple) and len(args) >= 3 and isinstance(args[2], str):
            record.args = (*args[:2], redact_url(args[2]), *args[3:])
        return True


def install_access_log_redaction() -> None:
    """Add :class:`AccessLogRedaction` to uvicorn's access logger (once per process)."""
    logger = logging.getLogger("uvicorn.access")
    if not any(isinstance(f, AccessLogRedaction) for f in logger.filters):
        logger.addFilter(AccessLogRedaction())
