"""The service's calls into the detector's assessment, policy and library.

- :func:`assess` — ``detector.assessment.assess_pass(pass_, vehicle_type=...)``: one dict per
  wheel with the fields of :data:`service.store.models.ASSESSMENT_FIELDS`. Any failure becomes an
  :class:`AssessmentFailed` with a stable code, which the job keeps.
- :func:`warm_up` — the library and the policy loaded before a worker's first job.
- :func:`policy_document` — the operating policy (``detector.rules.load_policy``).
- :func:`library_document` — the signature library's manifest; :class:`Unavailable` (HTTP 503)
  while the library cannot be read.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import os
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from detector.assessment import LIBRARY_ENV, assess_pass, estimator
from detector.passes import Pass
from detector.rules import load_policy
from service.store.models import ASSESSMENT_FIELDS
from simulator.library import LibraryError, default_library_path, read_manifest

REQUIRED_FIELDS = ("vehicle", "axle", "side", "defect", "level")


class AssessmentFailed(Exception):
    """The assessment of a pass failed: a stable ``code`` and a message, kept by the job."""

    def __init__(self, code: str, message: str) -> None:
        self.code = code
        self.message = message
        super().__init__(f"{code}: {message}")


class Unavailable(Exception):
    """A part of the detector the service needs cannot be loaded (the signature library)."""

    def __init__(self, code: str, message: str) -> None:
        self.code = code
        self.message = message
        super().__init__(f"{code}: {message}")


def assess(pass_: Pass, *, vehicle_type: str | None = None) -> list[dict[str, Any]]:
    """The per-wheel assessment of a pass, each row checked to carry the stored fields.

    Raises
    ------
    AssessmentFailed
        The assessor's own code when its exception has one (``code`` attribute, as
        :class:`~detector.errors.RecordingError`); ``assessor_error`` for any other exception;
        ``invalid_assessment`` for rows without the required fields.
    """
    try:
        rows = assess_pass(pass_, vehicle_type=vehicle_type)
    except Exception as exc:
        code = getattr(exc, "code", None)
        code = str(getattr(code, "value", code)) if code is not None else "assessor_error"
        message = getattr(exc, "message", None) or f"{type(exc).__name__}: {exc}"
        raise AssessmentFailed(code, str(message)) from exc
    return [_checked_row(i, row) for i, row in enumerate(rows)]


def warm_up() -> float | None:
    """Load the detector's library and policy now, so that the first pass a worker takes costs
    what every later one does. Returns the seconds it took, or None (logged) when they cannot be
    loaded: the jobs then fail with the reason, as without a warm-up."""
    started = time.perf_counter()
    try:
        estimator()
        load_policy()
    except Exception:
        logging.getLogger("scalewatch.worker").warning(
            "worker: the detector could not be loaded ahead of the first job", exc_info=True
        )
        return None
    return time.perf_counter() - started


def _checked_row(index: int, row: Any) -> dict[str, Any]:
    if not isinstance(row, Mapping):
        raise AssessmentFailed("invalid_assessment", f"wheel {index}: not a mapping")
    missing = [name for name in REQUIRED_FIELDS if row.get(name) is None]
    if missing:
        raise AssessmentFailed(
            "invalid_assessment", f"wheel {index}: no {', '.join(missing)} in the assessment"
        )
    return {name: jsonable(row.get(name)) for name in ASSESSMENT_FIELDS}


def jsonable(value: Any) -> Any:
    """A JSON-friendly copy (numpy scalars and arrays, tuples, pydantic models, dataclasses)."""
    if value is None or isinstance(value, bool | str | int):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if hasattr(value, "model_dump"):
        return jsonable(value.model_dump(mode="json"))
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return jsonable(dataclasses.asdict(value))
    if hasattr(value, "tolist"):
        return jsonable(value.tolist())
    if isinstance(value, Mapping):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if hasattr(value, "item"):
        return jsonable(value.item())
    return str(value)


def policy_document() -> dict[str, Any]:
    """The operating policy in force, as JSON (``detector.rules.load_policy()``)."""
    policy = load_policy()
    document = jsonable(policy)
    if not isinstance(document, dict):
        document = {"policy": document}
    label = getattr(policy, "label", None)
    return {"label": label, **document} if isinstance(label, str) else document


def library_document() -> dict[str, Any]:
    """What the signature library the assessor uses is, as JSON: its manifest (name, entries,
    model hash, code version, when and how it was built, the grid, the sha256 of its arrays) —
    the library of ``$SCALEWATCH_LIBRARY``, else the shipped default library. Where it lies on
    the server's disk is not part of it (a client has no use for the path, an attacker has):
    ``name`` and ``arrays_sha256`` tell libraries apart."""
    env = os.environ.get(LIBRARY_ENV)
    path = Path(env) if env else default_library_path()
    try:
        manifest = read_manifest(path)
    except LibraryError as exc:
        logging.getLogger("scalewatch.api").warning(
            "the signature library at %s cannot be read: %s", path, exc
        )
        raise Unavailable(
            "library_unavailable",
            f"the signature library {path.name!r} cannot be read ({type(exc).__name__}); the "
            "server's log has the details",
        ) from exc
    return {k: v for k, v in manifest.items() if k != "arrays"}
