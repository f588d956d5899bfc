"""The one seam between the service and the detector's assessment, policy and library.

Everything the service asks of the detector goes through here, imported lazily so that the
service starts (and stores uploads) whatever the detector provides:

- :func:`assess` — ``detector.assessment.assess_pass(pass_, vehicle_type=...)``: one dict per
  wheel with the fields of :data:`service.models.ASSESSMENT_FIELDS`. Any failure becomes an
  :class:`AssessmentFailed` with a stable code, which the job keeps.
- :func:`policy_document` — the operating policy (``detector.rules.load_policy``).
- :func:`library_document` — the signature library (``detector.library``).

The last two raise :class:`Unavailable` while the detector lacks them (HTTP 503).
"""

from __future__ import annotations

import dataclasses
import importlib
import logging
import math
import os
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from detector.passes import Pass
from service.models import ASSESSMENT_FIELDS

REQUIRED_FIELDS = ("vehicle", "axle", "side", "defect", "level")


class AssessmentFailed(Exception):
    """The assessment of a pass failed: a stable ``code`` and a message, kept by the job."""

    def __init__(self, code: str, message: str) -> None:
        self.code = code
        self.message = message
        super().__init__(f"{code}: {message}")


class Unavailable(Exception):
    """A part of the detector the service needs is not there (yet)."""

    def __init__(self, code: str, message: str) -> None:
        self.code = code
        self.message = message
        super().__init__(f"{code}: {message}")


def _assess_function() -> Callable[..., list[dict[str, Any]]]:
    try:
        module = importlib.import_module("detector.assessment")
    except ImportError as exc:
        raise AssessmentFailed(
            "assessor_unavailable", f"the detector has no assessment (detector.assessment): {exc}"
        ) from exc
    function = getattr(module, "assess_pass", None)
    if not callable(function):
        raise AssessmentFailed("assessor_unavailable", "detector.assessment has no assess_pass")
    return function


def assess(pass_: Pass, *, vehicle_type: str | None = None) -> list[dict[str, Any]]:
    """The per-wheel assessment of a pass, each row checked to carry the stored fields.

    Raises
    ------
    AssessmentFailed
        ``assessor_unavailable``; the assessor's own code when its exception has one
        (``code`` attribute, as :class:`~detector.errors.RecordingError`); ``assessor_error``
        for any other exception; ``invalid_assessment`` for rows without the required fields.
    """
    function = _assess_function()
    try:
        rows = function(pass_, vehicle_type=vehicle_type)
    except Exception as exc:
        code = getattr(exc, "code", None)
        code = str(getattr(code, "value", code)) if code is not None else "assessor_error"
        message = getattr(exc, "message", None) or f"{type(exc).__name__}: {exc}"
        raise AssessmentFailed(code, str(message)) from exc
    return [_checked_row(i, row) for i, row in enumerate(rows)]


def warm_up() -> float | None:
    """Import the detector and load its library and policy now, so that the first pass a worker
    takes costs what every later one does. Returns the seconds it took, or None (logged) when
    the detector cannot be loaded: the jobs then fail with the reason, as without a warm-up."""
    started = time.perf_counter()
    try:
        module = importlib.import_module("detector.assessment")
        module.estimator()
        importlib.import_module("detector.rules").load_policy()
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
    try:
        rules = importlib.import_module("detector.rules")
        load = rules.load_policy
    except (ImportError, AttributeError) as exc:
        raise Unavailable(
            "policy_unavailable", f"the detector has no policy yet (detector.rules): {exc}"
        ) from exc
    policy = load()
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
    from detector.assessment import LIBRARY_ENV
    from simulator.library import LibraryError, default_library_path, read_manifest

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


FALLBACK_LIMITS_MM = {"passenger": 0.5, "freight": 1.0}


def limit_mm(vehicle_type: str) -> float:
    """The operating limit of a vehicle type [mm], from the policy in force (the strictest for
    ``locomotive`` and ``unknown`` where the policy gives none); DESIGN.md's limits without one."""
    try:
        rules = importlib.import_module("detector.rules")
        return float(rules.load_policy().limit_mm(vehicle_type))
    except Exception:
        return FALLBACK_LIMITS_MM.get(vehicle_type, min(FALLBACK_LIMITS_MM.values()))
