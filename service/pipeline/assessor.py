"""The service's calls into the detector's assessment, policy and library.

- :func:`assess` — ``detector.assessment.assess_pass(pass_, vehicle_type=...)``: one dict per
  wheel with the fields of :data:`service.store.models.ASSESSMENT_FIELDS`. Any failure becomes an
  :class:`AssessmentFailed` with a stable code, which the job keeps.
- :func:`assess_with_health` — the same rows and the station's health in the pass (every pad-load
  channel's state and figures, the pass's quality), from one analysis; a wheel judged on a rail
  where a channel was faulty says so at the end of its ``reason`` (its verdict unchanged).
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

from detector.analysis import PassAnalysis, analyse
from detector.assessment import LIBRARY_ENV, assess_analysis, estimator, unanalysable
from detector.errors import PassAnalysisError
from detector.health import ChannelHealth
from detector.passes import Pass
from detector.rules import VEHICLE_TYPES, load_policy
from service.store.models import ASSESSMENT_FIELDS
from simulator.library import LibraryError, default_library_path, read_manifest

REQUIRED_FIELDS = ("vehicle", "axle", "side", "defect", "level")
STATE_ORDER = ("inverted", "dead", "saturated", "low_response", "drifting", "noisy")
"""A channel's state is its first flag in this order (``ok`` without one): the worst first."""
NOT_WORKING = frozenset({"noisy", "low_response"})
"""Flags of a channel the analysis uses but judges no impact with (:func:`detector.analyse`)."""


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


@dataclasses.dataclass(frozen=True)
class Assessed:
    """A pass assessed: the per-wheel ``rows`` and the station's ``health`` in the pass (a
    JSON-ready dict: ``analysed``, ``error``, ``flags``, ``notes``, ``quiet_before_m``,
    ``quiet_after_m``, ``covered_m``, ``wheels_not_covered``, ``noise_floor_n`` and
    ``channels``, one dict per pad-load channel)."""

    rows: list[dict[str, Any]]
    health: dict[str, Any]


def assess(pass_: Pass, *, vehicle_type: str | None = None) -> list[dict[str, Any]]:
    """The per-wheel assessment of a pass, each row checked to carry the stored fields
    (:func:`assess_with_health`'s rows).

    Raises
    ------
    AssessmentFailed
        The assessor's own code when its exception has one (``code`` attribute, as
        :class:`~detector.errors.RecordingError`); ``assessor_error`` for any other exception;
        ``invalid_assessment`` for rows without the required fields.
    """
    return assess_with_health(pass_, vehicle_type=vehicle_type).rows


def assess_with_health(pass_: Pass, *, vehicle_type: str | None = None) -> Assessed:
    """:func:`assess`, and the station's health in the pass from the same analysis
    (``detector.analyse`` then ``detector.assessment.assess_analysis``: what ``assess_pass``
    does). A pass that cannot be analysed gives the ``unanalysable`` rows (every wheel
    ``unknown``) and a health that says why (``analysed`` false, no channels)."""
    try:
        if vehicle_type is not None and vehicle_type not in VEHICLE_TYPES:
            raise ValueError(
                f"vehicle_type: '{vehicle_type}' is not one of {', '.join(VEHICLE_TYPES)}"
            )
        try:
            analysis = analyse(pass_)
        except PassAnalysisError as exc:
            reason = f"not assessed: the pass could not be analysed ({exc})"
            rows = [_checked_row(i, r) for i, r in enumerate(unanalysable(pass_, reason))]
            return Assessed(rows, unanalysed_health(str(exc)))
        rows = assess_analysis(analysis, vehicle_type=vehicle_type)
    except AssessmentFailed:
        raise
    except Exception as exc:
        code = getattr(exc, "code", None)
        code = str(getattr(code, "value", code)) if code is not None else "assessor_error"
        message = getattr(exc, "message", None) or f"{type(exc).__name__}: {exc}"
        raise AssessmentFailed(code, str(message)) from exc
    checked = [_checked_row(i, row) for i, row in enumerate(rows)]
    return Assessed(note_faulty_channels(checked, analysis), pass_health(analysis))


def channel_state(flags: tuple[str, ...] | list[str]) -> str:
    """``ok``, or the channel's worst flag (:data:`STATE_ORDER`)."""
    return next((name for name in STATE_ORDER if name in flags), "ok")


def channel_name(sleeper: int, rail: str) -> str:
    """How people name a channel: ``sleeper 4 left``."""
    return f"sleeper {sleeper} {rail}"


def _channel(c: ChannelHealth) -> dict[str, Any]:
    return {
        "sleeper": int(c.sleeper),
        "rail": str(c.rail),
        "state": channel_state(c.flags),
        "flags": list(c.flags),
        "used": bool(c.used),
        "working": bool(c.used and not NOT_WORKING & set(c.flags)),
        "noise_n": jsonable(round(c.noise_n, 3)),
        "offset_n": jsonable(round(c.offset_n, 3)),
        "drift_n_per_s": jsonable(round(c.drift_n_per_s, 4)),
        "relative_response": jsonable(round(c.relative_response, 4)),
        "saturated_fraction": jsonable(round(c.saturated_fraction, 6)),
        "message": c.message,
    }


def pass_health(analysis: PassAnalysis) -> dict[str, Any]:
    """The station's health in an analysed pass (:class:`Assessed`'s ``health``)."""
    covered: dict[str, float] = {}
    for wheel in analysis.wheels:
        covered.setdefault(wheel.rail, round(float(wheel.covered_m), 3))
    not_covered = sum(1 for w in analysis.wheels if w.covered_m < w.circumference_m)
    return {
        "analysed": True,
        "error": None,
        "flags": list(analysis.flags),
        "notes": list(analysis.notes),
        "quiet_before_m": jsonable(round(analysis.quiet_before_m, 3)),
        "quiet_after_m": jsonable(round(analysis.quiet_after_m, 3)),
        "covered_m": covered,
        "wheels_not_covered": not_covered,
        "noise_floor_n": {
            k: jsonable(round(v, 3)) for k, v in analysis.health.noise_floor_n.items()
        },
        "channels": [_channel(c) for c in analysis.health.channels],
    }


def unanalysed_health(error: str) -> dict[str, Any]:
    """The health of a pass the detector could not take apart (``error``: why)."""
    return {
        "analysed": False,
        "error": error,
        "flags": [],
        "notes": [],
        "quiet_before_m": None,
        "quiet_after_m": None,
        "covered_m": None,
        "wheels_not_covered": 0,
        "noise_floor_n": None,
        "channels": [],
    }


def note_faulty_channels(
    rows: list[dict[str, Any]], analysis: PassAnalysis
) -> list[dict[str, Any]]:
    """Each wheel judged on a rail where a channel was faulty in this pass says so at the end of
    its reason: ``(sleeper 4 left dead during this pass)``. Rows pair with ``analysis.wheels``
    one to one (``assess_analysis``'s order); level, restriction and every other field stay."""
    if len(rows) != len(analysis.wheels):
        return rows
    faulty: dict[str, list[str]] = {}
    for c in analysis.health.channels:
        if c.flags:
            faulty.setdefault(c.rail, []).append(
                f"{channel_name(c.sleeper, c.rail)} {' and '.join(c.flags)}"
            )
    out = []
    for row, wheel in zip(rows, analysis.wheels, strict=True):
        found = faulty.get(wheel.rail)
        if found:
            note = f"{'; '.join(found)} during this pass"
            reason = row.get("reason")
            row = {**row, "reason": f"{reason} ({note})" if reason else f"Judged with {note}."}
        out.append(row)
    return out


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
