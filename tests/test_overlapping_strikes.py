"""Overlapping strikes judged together (issue 20, cause 2).

A constructed virtual-station pass (tests/data/strikes/bogie-mates-overlap, made by
make_fixtures.py from the scenario beside it): one loaded freight wagon at 70 km/h whose
bogie-mates (axles 1.85 m apart) strike within 0–5 ms of each other — on the left rail a scale
beside a larger scale (2 ms, 0 ms), on the right rail a worn flat beside a scale (4 ms, 5 ms).
The leading wheel of each pair strikes once in the zone, its other revolutions outside it. The
detector of 2026-12-20 dropped the leading wheels' strikes as their mates' heard through the rail:
both flats ``healthy``/``ok``, both leading scales ``unclassified``. Judged against the station's
truth with the tests' library (tests/data/assess/library-test).
"""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path
from typing import Any

import pytest

from detector import analyse
from detector.analysis import PassAnalysis
from detector.assessment import assess_analysis, estimator
from detector.estimate import Estimator
from detector.recording import read_pass

ROOT = Path(__file__).resolve().parents[1]
PASS = ROOT / "tests" / "data" / "strikes" / "bogie-mates-overlap"
LIBRARY = ROOT / "tests" / "data" / "assess" / "library-test"
FREIGHT_LIMIT_MM = 1.0
# (leading wheel, trailing wheel, ms between their strikes), as the scenario sets them
PAIRS = [
    ((1, 1, "left"), (1, 2, "left"), 2),
    ((1, 1, "right"), (1, 2, "right"), 4),
    ((1, 3, "left"), (1, 4, "left"), 0),
    ((1, 3, "right"), (1, 4, "right"), 5),
]


@cache
def _estimator() -> Estimator:
    return estimator(LIBRARY)


@cache
def _assessed() -> tuple[PassAnalysis, list[dict[str, Any]], dict[tuple[int, int, str], Any]]:
    a = analyse(read_pass(PASS.with_suffix(".mcap")))
    rows = assess_analysis(a, library=_estimator())
    truth = json.loads(PASS.with_suffix(".json").read_text())
    return a, rows, {(w["vehicle"], w["axle"], w["side"]): w for w in truth["wheels"]}


def _row(rows: list[dict[str, Any]], key: tuple[int, int, str]) -> dict[str, Any]:
    return next(r for r in rows if (r["vehicle"], r["axle"], r["side"]) == key)


def _strike_s(true: dict[str, Any]) -> float:
    """Time of the wheel's strike in the zone (the station's truth) [s]."""
    (hit,) = [i for i in true["impacts"] if i["in_zone"] and 2.0 < i["position_m"] < 2.9] or [
        min((i for i in true["impacts"] if i["in_zone"]), key=lambda i: i["position_m"])
    ]
    return float(hit["time_s"])


@pytest.mark.parametrize(("lead", "trail", "ms"), PAIRS, ids=[f"{p[0][2]}-{p[2]}ms" for p in PAIRS])
def test_bogie_mates_striking_together_are_both_judged_right(
    lead: tuple[int, int, str], trail: tuple[int, int, str], ms: int
) -> None:
    a, rows, truth = _assessed()
    t_lead, t_trail = truth[lead], truth[trail]
    # the scenario does what it says: the trailing wheel strikes ms after the leading one
    first_trail = min(i["time_s"] for i in t_trail["impacts"] if i["in_zone"])
    assert (first_trail - _strike_s(t_lead)) * 1e3 == pytest.approx(ms, abs=0.6)
    for key, true in ((lead, t_lead), (trail, t_trail)):
        row = _row(rows, key)
        assert row["defect"] == true["defect_type"], row  # a flat classified, a scale a scale
        low, high = row["height_interval_mm"]
        assert low <= true["height_mm"] <= high, row
        if true["height_mm"] > FREIGHT_LIMIT_MM:
            assert row["level"] == "exceeds", row
        else:
            assert row["level"] in ("ok", "watch"), row
    # neither strike swallowed: the leading wheel keeps its own strike, where it struck
    w = a.wheel(*lead)
    own = [i for i in w.wheel_impacts if i.observable]
    assert any(abs(i.time_s - _strike_s(t_lead)) < 3e-3 for i in own)


def test_the_joint_match_settles_and_explains_the_sum_better() -> None:
    """The subtract-and-refit reaches its fixed point (no wheel's best match moves) within its
    rounds, and each leading wheel's match leaves less of its signature unexplained than the
    same wheel matched alone (its mate's strike left in)."""
    a, _, _ = _assessed()
    est = _estimator()
    joint = est.joint_estimates(a)
    index = {(w.vehicle, w.axle, w.side): n for n, w in enumerate(a.wheels)}
    for lead, trail, _ in PAIRS:
        for key in (lead, trail):
            e = joint[index[key]]
            assert e.joint_settled and 2 <= e.joint_rounds < est.config.overlap_rounds
            assert any("matched jointly" in n for n in e.notes)
        together = joint[index[lead]]
        alone = est.estimate_alone(a.wheel(*lead), a)
        assert together.residual is not None and alone.residual is not None
        assert together.residual < alone.residual
