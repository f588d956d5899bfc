"""Wheel or track, decided by the wheel's revolution (issue 20, cause 1).

Constructed virtual-station passes (tests/data/strikes/, made by make_fixtures.py from the
scenarios beside them, whose defect angles put the strikes where each test needs them), judged
against the station's truth, with the tests' library (tests/data/assess/library-test):

- ``three-scales-one-rail``: three scaled wheels of one rail of a one-wagon pass strike within
  0.1 m of each other, at two places one circumference apart. The detector of 2026-12-20 took
  both places for track defects and reported the three wheels healthy, ``ok``.
- ``dipped-weld-scales``: a short dip in the left rail struck by every wheel, with a scale that
  strikes elsewhere (twice, one circumference apart) and one that strikes at the dip itself.
- ``dipped-weld-healthy`` (tests/data/analysis/): the dipped weld under a healthy wagon.

And :func:`detector.track.attribute_clusters` on strikes written down here, one rule each.
"""

from __future__ import annotations

import importlib.util
import json
import math
from functools import cache
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import pytest

from detector import analyse
from detector.analysis import PassAnalysis
from detector.assessment import assess_analysis_report, estimator
from detector.impacts import ImpactSignature, RawImpact
from detector.recording import read_pass
from detector.track import TrackRules, attribute_clusters
from simulator.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
STRIKES = ROOT / "tests" / "data" / "strikes"
ANALYSIS = ROOT / "tests" / "data" / "analysis"
LIBRARY = ROOT / "tests" / "data" / "assess" / "library-test"
FREIGHT_LIMIT_MM = 1.0


def _make_fixtures() -> ModuleType:
    spec = importlib.util.spec_from_file_location("strike_fixtures", STRIKES / "make_fixtures.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@cache
def _assessed(path: str) -> tuple[PassAnalysis, list[dict[str, Any]], list[dict[str, Any]], Any]:
    a = analyse(read_pass(Path(f"{path}.mcap")))
    report = assess_analysis_report(a, library=estimator(LIBRARY))
    truth = json.loads(Path(f"{path}.json").read_text())
    return a, report.wheels, report.track_findings, truth


def _weld(scenario: str) -> float:
    """Station position of the scenario's (one) dipped weld [m]."""
    (weld,) = load_scenario(scenario).station.track.dipped_welds
    return float(weld.position_m)


def _truth(truth: dict[str, Any]) -> dict[tuple[int, int, str], dict[str, Any]]:
    return {(w["vehicle"], w["axle"], w["side"]): w for w in truth["wheels"]}


def _row(rows: list[dict[str, Any]], key: tuple[int, int, str]) -> dict[str, Any]:
    return next(r for r in rows if (r["vehicle"], r["axle"], r["side"]) == key)


def _judged_right(row: dict[str, Any], true: dict[str, Any]) -> None:
    """A defective wheel: the right defect type, its true height inside the 90 % interval, and
    the level its true height asks for (freight: above 1 mm exceeds)."""
    assert row["defect"] == true["defect_type"], row
    low, high = row["height_interval_mm"]
    assert low <= true["height_mm"] <= high, row
    if true["height_mm"] > FREIGHT_LIMIT_MM:
        assert row["level"] == "exceeds", row
    else:
        assert row["level"] in ("ok", "watch"), row


def test_three_scales_striking_together_are_the_wheels_own() -> None:
    a, rows, findings, truth = _assessed(str(STRIKES / "three-scales-one-rail"))
    scaled = {k: w for k, w in _truth(truth).items() if w["defect_type"] == "scale"}
    assert len(scaled) == 3
    # the strikes of the three wheels do fall within 0.15 m of each other, twice
    places = sorted(i["position_m"] for w in scaled.values() for i in w["impacts"] if i["in_zone"])
    assert places[2] - places[0] < 0.15 and places[5] - places[3] < 0.15
    assert a.health.track_defects == () and findings == []
    assert sum("one wheel circumference away" in n for n in a.notes) == 2
    for key, true in _truth(truth).items():
        row = _row(rows, key)
        if key in scaled:
            _judged_right(row, true)
            assert len(a.wheel(*key).wheel_impacts) == 2  # both revolutions its own
        else:
            assert row["defect"] == "healthy" and row["level"] in ("ok", "watch"), row


def test_a_dipped_weld_under_a_healthy_wagon_stays_the_tracks() -> None:
    _, rows, findings, truth = _assessed(str(ANALYSIS / "dipped-weld-healthy"))
    weld = _weld("dipped-weld-healthy")
    assert len(findings) == 1
    f = findings[0]
    assert f["rail"] == "left" and f["position_m"] == pytest.approx(weld, abs=0.15)
    assert f["wheels_struck"] == 4 == len(f["wheels"]) and f["unseparated"] == []
    assert {(w["vehicle"], w["axle"]) for w in f["wheels"]} == {(1, 1), (1, 2), (1, 3), (1, 4)}
    assert f["mean_contact_force_kn"] > 115  # above the static wheel load
    assert all(r["defect"] == "healthy" and r["level"] in ("ok", "watch") for r in rows)
    assert len(truth["wheels"]) == len(rows)


def test_a_track_defect_with_scaled_wheels_on_its_rail() -> None:
    """The dip is the track's; the scale that strikes elsewhere is its wheel's and judged by
    its own strikes; the scale that strikes at the dip, its other revolution unseen, is never
    ``ok``."""
    _, rows, findings, truth = _assessed(str(STRIKES / "dipped-weld-scales"))
    tw = _truth(truth)
    assert len(findings) == 1
    f = findings[0]
    assert f["rail"] == "left"
    assert f["position_m"] == pytest.approx(
        _weld(str(STRIKES / "dipped-weld-scales.yaml")), abs=0.15
    )
    struck = {(w["vehicle"], w["axle"], w["side"]) for w in f["wheels"]}
    assert (1, 1, "left") in struck and (1, 4, "left") in struck
    elsewhere = tw[(1, 3, "left")]  # its scale strikes at 1.00 and 4.01 m
    _judged_right(_row(rows, (1, 3, "left")), elsewhere)
    at_dip = _row(rows, (1, 2, "left"))  # its scale strikes at the dip, once
    assert at_dip["level"] == "unknown" and "cannot be separated" in at_dip["reason"]
    assert f["unseparated"] == [{"vehicle": 1, "axle": 2, "side": "left"}]
    for key, true in tw.items():
        if true["defect_type"] == "healthy":
            r = _row(rows, key)
            assert r["defect"] == "healthy" and r["level"] in ("ok", "watch"), r


def test_strike_fixture_regenerates(tmp_path: Path) -> None:
    """The committed pass is what today's station makes (as tests/test_analysis.py checks its
    own): the three-scale pass synthesised again and compared sample by sample."""
    name = "three-scales-one-rail"
    path = _make_fixtures().make(name, tmp_path, workers=2)
    new, old = read_pass(path), read_pass(STRIKES / f"{name}.mcap")
    assert new.loads().shape == old.loads().shape
    np.testing.assert_allclose(new.loads(), old.loads(), rtol=0, atol=20.0)
    t_new = json.loads((tmp_path / f"{name}.json").read_text())
    t_old = json.loads((STRIKES / f"{name}.json").read_text())
    # the truth's strikes: the same ones, their figures to the compiled kernels' rounding
    # (fastmath lets numba reorder floating-point sums when the kernel's code changes)
    new_impacts = [w["impacts"] for w in t_new["wheels"]]
    old_impacts = [w["impacts"] for w in t_old["wheels"]]
    assert [len(i) for i in new_impacts] == [len(i) for i in old_impacts]
    for got_wheel, want_wheel in zip(new_impacts, old_impacts, strict=True):
        for got, want in zip(got_wheel, want_wheel, strict=True):
            assert got.keys() == want.keys()
            for key, value in want.items():
                assert got[key] == (
                    pytest.approx(value, rel=1e-6) if isinstance(value, float) else value
                )


# --- the rules on strikes written down here ---------------------------------------------------

C = 2 * math.pi * 0.4785  # a new freight wheel's circumference
RULES = TrackRules(
    tolerance_m=0.15,
    min_wheels=3,
    min_share=0.5,
    spread=0.3,
    excess_n=4000.0,
    load_ratio=0.8,
    candidate_min_n=3000.0,
)
_SIG = ImpactSignature((1,), (0.0,), 10_000.0, -0.005, np.zeros((1, 1), dtype=np.float32))


def _strike(wheel: int, q: float, force_n: float) -> RawImpact:
    return RawImpact(
        wheel=wheel,
        rail="left",
        time_s=0.0,
        q_m=q,
        sensors_seeing=4,
        observable=True,
        peak_pad_n=force_n,
        dynamic_pad_n=force_n,
        contact_n=force_n,
        signature=_SIG,
        attributed=True,
    )


def _attribute(raw: list[RawImpact], zone: tuple[float, float] = (-0.3, 5.2)) -> Any:
    n_axles = 4
    grid = np.arange(-1.5, 6.5, 0.01)
    mask = (grid >= zone[0]) & (grid <= zone[1])
    c_range = np.tile([2 * math.pi * 0.43, C], (n_axles, 1))
    loads = np.full((n_axles, 2), 115e3)
    return attribute_clusters(raw, n_axles, c_range, loads, {"left": (grid, mask)}, RULES)


def test_rule_strikes_one_circumference_apart_are_the_wheels() -> None:
    raw = [
        _strike(w, 0.9 + 0.05 * n, f) for n, (w, f) in enumerate(((0, 60e3), (2, 90e3), (6, 75e3)))
    ]
    raw += [
        _strike(w, 0.9 + 0.05 * n + C, f)
        for n, (w, f) in enumerate(((0, 62e3), (2, 88e3), (6, 72e3)))
    ]
    att = _attribute(raw)
    assert [c.kind for c in att.clusters] == ["wheel", "wheel"] and att.at_track == set()


def test_rule_a_place_every_wheel_strikes_alike_is_the_tracks() -> None:
    raw = [_strike(2 * k, 2.45 + 0.02 * k, 6e3 + 100 * k) for k in range(4)]
    att = _attribute(raw)
    assert [c.kind for c in att.clusters] == ["track"]
    assert att.at_track == {0, 1, 2, 3} and att.unseparated == {}


def test_rule_a_hard_place_some_like_wheels_pass_unstruck_is_not_the_tracks() -> None:
    """Three single strikes of 60–70 kN at one place, the fourth wheel of like load unstruck:
    no track defect strikes one loaded wheel with 65 kN and spares the next."""
    raw = [
        _strike(w, 2.45 + 0.03 * n, f) for n, (w, f) in enumerate(((0, 60e3), (2, 70e3), (4, 65e3)))
    ]
    att = _attribute(raw)
    assert [c.kind for c in att.clusters] == ["ambiguous"] and att.at_track == set()


def test_rule_an_excess_strike_at_the_track_unseen_again_cannot_be_separated() -> None:
    raw = [_strike(2 * k, 2.45 + 0.02 * k, 6e3) for k in range(4)]
    raw[1] = _strike(2, 2.47, 40e3)  # the wheel's own strike on top of the dip's
    att = _attribute(raw)
    assert [c.kind for c in att.clusters] == ["track"]
    assert set(att.unseparated) == {2} and "cannot be separated" in att.unseparated[2]
    # where the station saw that place of its tread again one revolution on, it is judged there
    att = _attribute(raw, zone=(-0.3, 2.45 + C + 0.3))
    assert att.unseparated == {}
