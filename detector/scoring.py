"""Scoring assessments against a virtual station's ground truth (tests and benchmarks).

:func:`score` compares the rows of :func:`detector.assessment.assess_pass` with the truth JSON of
``scalewatch synth --truth-json`` (wheels by vehicle, axle and side) and gives the figures of
issue #9: height MAE over scaled wheels (and by speed band), the mean height reported for
healthy wheels, 90 % interval coverage, the level confusion matrix at each limit (``unknown`` its
own column, a miss for a wheel above the limit), the verdict accuracy (exceeds / not), the false
alarm rate (healthy wheels at ``exceeds``), and the ``watch`` and ``unknown`` rates of healthy
wheels.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

LEVELS = ("ok", "watch", "exceeds", "unknown")
LIMITS_MM = (0.5, 1.0)
SPEED_BANDS_KMH = ((0.0, 50.0), (50.0, 80.0), (80.0, 200.0))
COVERAGE_BANDS_KMH = ((0.0, 50.0), (50.0, 80.0), (80.0, 100.0), (100.0, 200.0))
"""Speed bands of the coverage (it fell above 100 km/h before the model-discrepancy term)."""


@dataclass
class Wheel:
    """One assessed wheel with its truth."""

    row: dict[str, Any]
    truth: dict[str, Any]

    @property
    def true_height(self) -> float:
        h = self.truth.get("height_mm")
        return 0.0 if h is None or self.truth["defect_type"] == "healthy" else float(h)

    @property
    def kind(self) -> str:
        return str(self.truth["defect_type"])


def pair(rows: Iterable[Mapping[str, Any]], truth: Mapping[str, Any]) -> list[Wheel]:
    """Rows matched with the truth's wheels (KeyError for a row the truth does not have)."""
    tw = {(w["vehicle"], w["axle"], w["side"]): w for w in truth["wheels"]}
    return [Wheel(dict(r), tw[(r["vehicle"], r["axle"], r["side"])]) for r in rows]


def level_at(row: Mapping[str, Any], limit_mm: float) -> str:
    """The level a row would have under ``limit_mm`` (detector.rules.level_for)."""
    if row["level"] == "unknown" or row["height_mm"] is None:
        return "unknown"
    p = (row["p_exceeds"] or {}).get(f"{limit_mm:.1f}")
    if p is not None and p > 0.5:
        return "exceeds"
    return "watch" if row["height_interval_mm"][1] > limit_mm else "ok"


@dataclass
class Score:
    """The figures (see the module docstring); ``None`` where there is nothing to count."""

    wheels: int
    scaled: int
    healthy: int
    flats: int
    mae_mm: float | None
    mae_by_speed_mm: dict[str, float | None]
    flat_mae_mm: float | None
    healthy_mean_mm: float | None
    coverage: float | None
    coverage_by_speed: dict[str, float | None]
    verdict_accuracy: float | None
    false_alarm_rate: float | None
    healthy_watch_rate: float | None
    healthy_unknown_rate: float | None
    defect_type_accuracy: float | None
    confusion: dict[str, dict[str, dict[str, int]]] = field(default_factory=dict)
    misses: list[str] = field(default_factory=list)

    def lines(self) -> list[str]:
        """Every figure as text, for a benchmark's output."""

        def f(x: float | None, spec: str = ".3f") -> str:
            return "n/a" if x is None else format(x, spec)

        out = [
            f"wheels {self.wheels}: {self.scaled} scaled, {self.flats} flats, "
            f"{self.healthy} healthy",
            f"height MAE over scaled wheels: {f(self.mae_mm)} mm",
            "  by speed band: "
            + ", ".join(f"{k} km/h {f(v)} mm" for k, v in self.mae_by_speed_mm.items()),
            f"flat depth MAE: {f(self.flat_mae_mm)} mm",
            f"mean height reported for healthy wheels: {f(self.healthy_mean_mm)} mm",
            f"90 % interval coverage (scaled wheels): {f(self.coverage, '.1%')}",
            "  by speed band: "
            + ", ".join(f"{k} km/h {f(v, '.1%')}" for k, v in self.coverage_by_speed.items()),
            f"verdict (exceeds / not) accuracy: {f(self.verdict_accuracy, '.1%')}",
            f"false alarms (healthy at exceeds): {f(self.false_alarm_rate, '.2%')}",
            f"watch on healthy: {f(self.healthy_watch_rate, '.2%')}",
            f"unknown on healthy: {f(self.healthy_unknown_rate, '.2%')}",
            f"defect type right (healthy/scale/flat): {f(self.defect_type_accuracy, '.1%')}",
        ]
        for limit, table in self.confusion.items():
            out.append(
                f"levels at the {limit} mm limit applied to every wheel (rows: truth; "
                "columns: the level under it)"
            )
            out.append(f"  {'':>10} " + " ".join(f"{lv:>8}" for lv in LEVELS))
            for truth_row, counts in table.items():
                out.append(
                    f"  {truth_row:>10} " + " ".join(f"{counts.get(lv, 0):>8}" for lv in LEVELS)
                )
        return out


def _mean(xs: Sequence[float]) -> float | None:
    return float(np.mean(xs)) if xs else None


def score(wheels: Sequence[Wheel], limits: Mapping[str, float] | None = None) -> Score:
    """The figures over ``wheels``; ``limits`` by vehicle type (default: passenger 0.5, else
    the strictest 0.5 but freight 1.0) for the verdict accuracy and the false alarms."""
    lim = dict(limits or {"passenger": 0.5, "freight": 1.0, "locomotive": 0.5, "unknown": 0.5})
    scaled = [w for w in wheels if w.kind == "scale"]
    flats = [w for w in wheels if w.kind == "flat"]
    healthy = [w for w in wheels if w.kind == "healthy"]
    est = [w for w in scaled if w.row["height_mm"] is not None and w.row["level"] != "unknown"]
    errors = [abs(w.row["height_mm"] - w.true_height) for w in est]
    by_speed: dict[str, float | None] = {}
    for lo, hi in SPEED_BANDS_KMH:
        sel = [
            abs(w.row["height_mm"] - w.true_height)
            for w in est
            if lo <= (w.row["speed_kmh"] or 0) < hi
        ]
        by_speed[f"{lo:g}-{hi:g}"] = _mean(sel)

    def covered(w: Wheel) -> bool:
        low, high = w.row["height_interval_mm"]
        return bool(low <= w.true_height <= high)

    cover = [covered(w) for w in est]
    cover_by_speed: dict[str, float | None] = {}
    for lo, hi in COVERAGE_BANDS_KMH:
        sel = [float(covered(w)) for w in est if lo <= (w.row["speed_kmh"] or 0) < hi]
        cover_by_speed[f"{lo:g}-{hi:g}"] = _mean(sel)
    flat_err = [
        abs(w.row["height_mm"] - w.true_height)
        for w in flats
        if w.row["height_mm"] is not None and w.row["level"] != "unknown"
    ]
    right = []
    misses = []
    for w in wheels:
        vtype = w.truth.get("vehicle_type") or "freight"
        limit = lim.get(vtype, 0.5)
        truly = w.true_height > limit
        said = w.row["level"] == "exceeds"
        ok = truly == said
        right.append(ok)
        if not ok:
            misses.append(
                f"vehicle {w.row['vehicle']} axle {w.row['axle']} {w.row['side']}: truth "
                f"{w.kind} {w.true_height:.2f} mm, reported {w.row['defect']} "
                f"{w.row['height_mm']} {w.row['height_interval_mm']} {w.row['level']}"
            )
    confusion: dict[str, dict[str, dict[str, int]]] = {}
    for limit in LIMITS_MM:
        table: dict[str, dict[str, int]] = {f"≤ {limit:g}": {}, f"> {limit:g}": {}}
        for w in wheels:
            key = f"> {limit:g}" if w.true_height > limit else f"≤ {limit:g}"
            lv = level_at(w.row, limit)
            table[key][lv] = table[key].get(lv, 0) + 1
        confusion[f"{limit:g}"] = table
    kinds_right = [w.row["defect"] == w.kind for w in wheels]  # unclassified counts as wrong
    n_h = len(healthy)
    return Score(
        wheels=len(wheels),
        scaled=len(scaled),
        healthy=n_h,
        flats=len(flats),
        mae_mm=_mean(errors),
        mae_by_speed_mm=by_speed,
        flat_mae_mm=_mean(flat_err),
        healthy_mean_mm=_mean(
            [w.row["height_mm"] for w in healthy if w.row["height_mm"] is not None]
        ),
        coverage=_mean([float(c) for c in cover]),
        coverage_by_speed=cover_by_speed,
        verdict_accuracy=_mean([float(r) for r in right]),
        false_alarm_rate=(sum(w.row["level"] == "exceeds" for w in healthy) / n_h) if n_h else None,
        healthy_watch_rate=(sum(w.row["level"] == "watch" for w in healthy) / n_h) if n_h else None,
        healthy_unknown_rate=(
            (sum(w.row["level"] == "unknown" for w in healthy) / n_h) if n_h else None
        ),
        defect_type_accuracy=_mean([float(k) for k in kinds_right]),
        confusion=confusion,
        misses=misses,
    )
