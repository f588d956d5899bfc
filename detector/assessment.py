"""Assessment: every wheel of a recorded pass, from its loads to its verdict.

:func:`assess_pass` = :func:`detector.analyse` (axles, speed, loads, impacts, station health) →
:class:`detector.estimate.Estimator` (defect type and height with its uncertainty, by the
signature library) → :func:`detector.rules.assess` (level and speed restriction under the
policy, with the library's peak-force law for the physics rule). One dict per wheel with the
fields of ``scalewatch assess --json`` (docs/detector.md, "Assessment"; docs/api.md).
"""

from __future__ import annotations

import functools
import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from detector.analysis import PassAnalysis, WheelAnalysis, analyse
from detector.errors import PassAnalysisError
from detector.estimate import EstimateConfig, Estimator, WheelEstimate
from detector.fields import ASSESSMENT_FIELDS
from detector.passes import Pass
from detector.records import VehicleType
from detector.rules import (
    VEHICLE_TYPES,
    HeightEstimate,
    PhysicsModel,
    Policy,
    WheelInput,
    assess,
    load_policy,
)
from simulator.library import Library, load_default_library, load_library

LIBRARY_ENV = "SCALEWATCH_LIBRARY"
"""Environment variable naming the library directory to use when none is given."""

FIELDS = ASSESSMENT_FIELDS

_PENDING = "not yet classified"  # the analysis's placeholder reason for an impact to match


@functools.lru_cache(maxsize=4)
def _estimator_for(path: str) -> Estimator:
    return Estimator(load_library(path))


@functools.lru_cache(maxsize=1)
def _default_estimator() -> Estimator:
    return Estimator(load_default_library())


def estimator(library: Library | Estimator | str | Path | None = None) -> Estimator:
    """The estimator of ``library`` (a loaded library, a path, or None: ``$SCALEWATCH_LIBRARY``,
    else the shipped default library). Estimators of paths are cached."""
    if isinstance(library, Estimator):
        return library
    if isinstance(library, Library):
        return Estimator(library)
    if library is not None:
        return _estimator_for(str(Path(library).resolve()))
    env = os.environ.get(LIBRARY_ENV)
    if env:
        return _estimator_for(str(Path(env).resolve()))
    return _default_estimator()


def _interp2(
    heights: np.ndarray, speeds: np.ndarray, table: np.ndarray
) -> Callable[[float, float], float]:
    """f(h, v): linear in speed (clamped to the library's range), linear in height, extended
    linearly beyond the library's highest height (conservative for the physics rule)."""

    def f(h: float, v: float) -> float:
        if len(speeds) > 1:  # np.interp's formula, the bracket found once for every row
            vc = min(max(v, float(speeds[0])), float(speeds[-1]))
            i = min(int(np.searchsorted(speeds, vc, side="right")) - 1, len(speeds) - 2)
            slope = (table[:, i + 1] - table[:, i]) / (speeds[i + 1] - speeds[i])
            col = slope * (vc - speeds[i]) + table[:, i]
        else:
            col = table[:, 0]
        if h <= heights[-1]:
            return float(np.interp(h, heights, col))
        slope_h = (col[-1] - col[-2]) / (heights[-1] - heights[-2]) if len(col) > 1 else 0.0
        return float(col[-1] + max(slope_h, 0.0) * (h - heights[-1]))

    return f


def physics_model(est: Estimator, load_kn: float, defect: str) -> PhysicsModel:
    """The library's peak-contact-force law at this wheel load, for the physics rule: the
    largest over the unseen length, radius and impact position (conservative)."""
    model = est.model
    if defect == "flat" and len(model.flat_lengths):
        h, v, table = model.flat_peak_force_kn(load_kn)
    else:
        h, v, table = model.peak_force_kn(load_kn)
    return PhysicsModel(_interp2(h, v, table), (float(v[0]), float(v[-1])))


def _vehicle_type(wheel: WheelAnalysis, requested: str | None) -> VehicleType:
    kind = wheel.vehicle_type
    if kind == "unknown" and requested is not None:
        kind = requested
    if kind not in VEHICLE_TYPES:
        raise ValueError(f"vehicle_type: '{kind}' is not one of {', '.join(VEHICLE_TYPES)}")
    return kind


def _round(x: float | None, nd: int = 3) -> float | None:
    return None if x is None or not math.isfinite(x) else round(float(x), nd)


def _signature(wheel: WheelAnalysis, est: WheelEstimate | None) -> dict[str, Any] | None:
    if est is None or est.match is None:
        return None
    m = est.match
    return {
        "sleepers": list(m.sleepers),
        "sample_rate_hz": m.sample_rate_hz,
        "start_s": m.start_s,
        "dynamic_kn": np.round(m.measured_kn.astype(float), 2).tolist(),
    }


def assess_wheel(
    wheel: WheelAnalysis,
    analysis: PassAnalysis,
    est: Estimator,
    policy: Policy,
    *,
    vehicle_type: str | None = None,
    joint: dict[int, WheelEstimate] | None = None,
) -> dict[str, Any]:
    """The assessment row of one wheel (the fields of :data:`FIELDS`). ``joint``: the
    estimates of the pass's wheels whose strikes overlap another's, by index into
    ``analysis.wheels`` (:meth:`~detector.estimate.Estimator.joint_estimates`, made once per
    pass by :func:`assess_analysis`); None: found here."""
    vtype = _vehicle_type(wheel, vehicle_type)
    blocking = [r for r in wheel.reasons if _PENDING not in r]
    covered = wheel.covered_m >= wheel.circumference_m
    # judged by the strikes enough sensors saw (the estimate matches only those)
    impacts_ = wheel.wheel_impacts
    observable = not impacts_ or any(i.observable for i in impacts_)
    estimate: WheelEstimate | None = None
    if covered and observable:
        index = next((n for n, w in enumerate(analysis.wheels) if w is wheel), None)
        if joint is not None and index is not None and index in joint:
            estimate = joint[index]
        elif joint is not None and index is not None:  # overlaps nothing
            estimate = est.estimate_alone(wheel, analysis, radius_m=wheel.wheel_radius_m)
        else:
            estimate = est.estimate(wheel, analysis, radius_m=wheel.wheel_radius_m)
    defect = estimate.defect if estimate is not None else wheel.defect_type
    height: HeightEstimate | None = None
    if estimate is not None and defect in ("healthy", "scale", "flat"):
        height = HeightEstimate(
            point_mm=estimate.height_mm,
            low_mm=estimate.low_mm,
            high_mm=estimate.high_mm,
            p_exceeds=estimate.p_above,
            beyond_range=estimate.beyond_range,
        )
    notes = list(estimate.notes) if estimate is not None else []
    reason_in = "; ".join(blocking) if blocking else None
    if defect == "unclassified" and not blocking:
        reason_in = "; ".join(notes) or None
    physics = physics_model(est, wheel.static_load_kn, defect) if height is not None else None
    verdict = assess(
        WheelInput(vtype, defect, height, assessed=not blocking, reason=reason_in),  # type: ignore[arg-type]
        policy,
        physics,
    )
    impacts = wheel.wheel_impacts
    peak_pad = max((i.peak_pad_force_kn for i in impacts), default=None)
    force = estimate.impact_force_kn if estimate is not None and impacts else None
    if force is None and impacts:
        force = max(i.contact_force_kn for i in impacts)
    load = wheel.static_load_kn
    reason: str | None = None
    if verdict.level == "unknown":
        reason = verdict.inspection or verdict.explanation
    elif verdict.level != "ok" or defect not in ("healthy",):
        reason = verdict.explanation
    if reason and notes and verdict.level != "unknown":
        reason += " Notes: " + "; ".join(notes) + "."
    flagged = verdict.level != "ok" or defect != "healthy"
    return {
        "vehicle": wheel.vehicle,
        "vehicle_id": wheel.vehicle_id,
        "axle": wheel.axle,
        "side": wheel.side,
        "defect": defect,
        "height_mm": _round(estimate.height_mm) if estimate is not None else None,
        "height_interval_mm": (
            [_round(estimate.low_mm), _round(estimate.high_mm)] if estimate is not None else None
        ),
        "p_exceeds": (
            {k: _round(v, 4) for k, v in estimate.p_exceeds.items()}
            if estimate is not None
            else None
        ),
        "level": verdict.level,
        "speed_limit_kmh": verdict.speed_limit_kmh,
        "rule": verdict.rule,
        "policy_version": verdict.policy_version,
        "library_version": est.version,
        "residual": _round(estimate.residual, 4) if estimate is not None else None,
        "static_load_kn": _round(load, 2),
        "speed_kmh": _round(wheel.speed_m_s * 3.6, 2),
        "peak_pad_force_kn": _round(peak_pad, 2),
        "impact_force_kn": _round(force, 2),
        "dynamic_ratio": _round(force / load, 3) if force is not None and load > 0 else None,
        "reason": reason,
        "signature": _signature(wheel, estimate) if flagged else None,
        "best_match": estimate.match.as_dict() if flagged and estimate and estimate.match else None,
    }


def assess_analysis(
    analysis: PassAnalysis,
    *,
    vehicle_type: str | None = None,
    library: Library | Estimator | str | Path | None = None,
    policy: Policy | None = None,
) -> list[dict[str, Any]]:
    """:func:`assess_pass` of an analysis already made."""
    est = estimator(library)
    pol = policy or load_policy()
    joint = est.joint_estimates(analysis)  # strikes that overlap: matched together, once
    return [
        assess_wheel(w, analysis, est, pol, vehicle_type=vehicle_type, joint=joint)
        for w in analysis.wheels
    ]


def track_findings(analysis: PassAnalysis) -> list[dict[str, Any]]:
    """The pass's track defects as findings of their own, for the track's maintainers: one
    JSON-ready dict per defect (``rail``, ``position_m``, ``bay``, ``bay_fraction``,
    ``wheels_struck``, ``wheels_on_rail``, ``mean_dynamic_pad_force_kn``,
    ``mean_contact_force_kn``, ``max_contact_force_kn``, ``wheels`` and ``unseparated`` as
    ``{vehicle, axle, side}``, ``description``); docs/detector.md, "Assessment"."""
    out = []
    for d in analysis.health.track_defects:
        out.append(
            {
                "rail": d.rail,
                "position_m": _round(d.position_m, 3),
                "bay": d.bay,
                "bay_fraction": _round(d.bay_fraction, 3),
                "wheels_struck": d.wheels_struck,
                "wheels_on_rail": d.wheels_on_rail,
                "mean_dynamic_pad_force_kn": _round(d.mean_dynamic_pad_force_n / 1e3, 2),
                "mean_contact_force_kn": _round(d.mean_contact_force_n / 1e3, 2),
                "max_contact_force_kn": _round(d.max_contact_force_n / 1e3, 2),
                "wheels": [{"vehicle": v, "axle": a, "side": s} for v, a, s in d.wheels],
                "unseparated": [{"vehicle": v, "axle": a, "side": s} for v, a, s in d.unseparated],
                "description": d.description,
            }
        )
    return out


@dataclass(frozen=True)
class PassAssessment:
    """A whole pass assessed: ``wheels`` (the rows of :func:`assess_pass`, one per wheel) and
    ``track_findings`` (:func:`track_findings`: defects of the track, not of the wheels)."""

    wheels: list[dict[str, Any]]
    track_findings: list[dict[str, Any]]

    def as_dict(self) -> dict[str, Any]:
        return {"wheels": self.wheels, "track_findings": self.track_findings}


def assess_analysis_report(
    analysis: PassAnalysis,
    *,
    vehicle_type: str | None = None,
    library: Library | Estimator | str | Path | None = None,
    policy: Policy | None = None,
) -> PassAssessment:
    """:func:`assess_analysis` with the pass-level result: the wheels' rows and the track
    findings."""
    rows = assess_analysis(analysis, vehicle_type=vehicle_type, library=library, policy=policy)
    return PassAssessment(rows, track_findings(analysis))


def assess_pass_report(
    pass_: Pass,
    *,
    vehicle_type: str | None = None,
    library: Library | Estimator | str | Path | None = None,
    policy: Policy | None = None,
) -> PassAssessment:
    """:func:`assess_pass` with the pass-level result: the wheels' rows (the same) and the
    track findings (none for a pass that could not be analysed)."""
    if vehicle_type is not None and vehicle_type not in VEHICLE_TYPES:
        raise ValueError(f"vehicle_type: '{vehicle_type}' is not one of {', '.join(VEHICLE_TYPES)}")
    try:
        analysis = analyse(pass_)
    except PassAnalysisError as exc:
        rows = unanalysable(pass_, f"not assessed: the pass could not be analysed ({exc})", policy)
        return PassAssessment(rows, [])
    return assess_analysis_report(
        analysis, vehicle_type=vehicle_type, library=library, policy=policy
    )


def assess_pass(
    pass_: Pass,
    *,
    vehicle_type: str | None = None,
    library: Library | Estimator | str | Path | None = None,
    policy: Policy | None = None,
) -> list[dict[str, Any]]:
    """Every wheel of a recorded pass, assessed: one dict per wheel in pass order.

    Parameters
    ----------
    pass_
        A validated pass (:func:`detector.recording.read_pass`).
    vehicle_type
        The type of vehicles whose type the pass metadata does not give (``passenger``,
        ``freight``, ``locomotive``, ``unknown``); the metadata's type wins where it has one.
    library
        The signature library (loaded, an :class:`~detector.estimate.Estimator`, or a path);
        None: ``$SCALEWATCH_LIBRARY``, else the shipped default library.
    policy
        The operating policy; None: the default policy (``detector.rules.load_policy()``).

    Returns
    -------
    list of dict
        The fields of :data:`FIELDS` (docs/detector.md, "Assessment").
    """
    if vehicle_type is not None and vehicle_type not in VEHICLE_TYPES:
        raise ValueError(f"vehicle_type: '{vehicle_type}' is not one of {', '.join(VEHICLE_TYPES)}")
    try:
        analysis = analyse(pass_)
    except PassAnalysisError as exc:
        return unanalysable(pass_, f"not assessed: the pass could not be analysed ({exc})", policy)
    return assess_analysis(analysis, vehicle_type=vehicle_type, library=library, policy=policy)


def unanalysable(pass_: Pass, reason: str, policy: Policy | None = None) -> list[dict[str, Any]]:
    """Rows for a pass that could not be taken apart: every wheel the consist names (both sides
    of every axle) at level ``unknown`` with ``reason``, never ``ok``; none without a consist
    that gives its axles."""
    policy = policy or load_policy()
    rows = []
    for number, vehicle in enumerate(pass_.metadata.consist or (), start=1):
        for axle in range(1, (vehicle.axles or 0) + 1):
            for side in ("left", "right"):
                row: dict[str, Any] = dict.fromkeys(FIELDS)
                row.update(
                    vehicle=number,
                    vehicle_id=vehicle.vehicle_id,
                    axle=axle,
                    side=side,
                    defect="unclassified",
                    level="unknown",
                    policy_version=policy.label,
                    reason=reason,
                )
                rows.append(row)
    return rows


__all__ = [
    "FIELDS",
    "EstimateConfig",
    "PassAssessment",
    "assess_analysis",
    "assess_analysis_report",
    "assess_pass",
    "assess_pass_report",
    "assess_wheel",
    "estimator",
    "physics_model",
    "track_findings",
]
