"""Axle segmentation on a track whose rail lifts between far-apart heavy bogies (issue 20's
second model), and passes whose axles cannot be reconciled with their consist.

The pass is made here with the second model (benchmarks/reference_model, about 0.2 s of CPU a
wheel, 3 s in all): pass 0 of its test set (``second-model-0``), two loaded passenger coaches at
37 km/h with eleven scales and flats. Bogies 14.6 m apart within a coach and 5.1 m between
coaches; beside a 120 kN bogie the rail lifts (pads at about −10 kN) and after a scale's strike
it rebounds (down to −36 kN at a pad). The axle finder used to stand on the 2nd percentile of
each sensor's load, which lies in those dips: 2.0–2.8 kN (mean 2.4) below the unloaded level
(healthy, the same coaches: 1.6–2.3). The level between two bogies' negative lobes was then a
2.4 kN "peak", just over the 2.4 kN an axle's peak needs, and three phantom axles were found
(ten named for eight; the set's pass reported six wheels the train does not have and missed
two). Now the height is measured from each sensor's quiet level (detector/axles.py,
``quiet_levels``), where that bump stands at 0.05 kN.
"""

from __future__ import annotations

import dataclasses
from functools import cache
from typing import Any

import numpy as np
import pytest

import detector.axles as axles_mod
from benchmarks.reference_model.profile import Defect
from benchmarks.reference_model.recording import to_pass
from benchmarks.reference_model.station import PassSpec, WagonSpec, synthesise
from detector import analyse
from detector.axles import identify
from detector.passes import Pass
from detector.records import Vehicle

SPEED_KMH = 37.269


@cache
def _coaches() -> tuple[Pass, dict[str, Any]]:
    """Two passenger coaches (61.0 and 39.9 t) at 37 km/h with scales and flats, the second
    model's track stiffened by 9 %: the second model's set pass 0 (``second-model-0``, drawn by
    benchmarks/reference_model/testset.py with seed 4025), its draws written out here."""
    coach1 = {
        (1, "left"): Defect("scale", 0.0848, 1.226e-3, angle=1.7138),
        (1, "right"): Defect("scale", 0.0690, 1.783e-3, angle=6.2349),
        (2, "left"): Defect("scale", 0.0401, 2.475e-3, angle=0.8501),
        (3, "left"): Defect("scale", 0.0672, 0.851e-3, angle=0.3465),
        (3, "right"): Defect("scale", 0.0445, 0.975e-3, angle=2.2844),
        (4, "left"): Defect("scale", 0.1409, 1.335e-3, angle=1.3973),
        (4, "right"): Defect("scale", 0.0481, 2.805e-3, angle=1.7419),
    }
    coach2 = {
        (1, "left"): Defect("flat", 0.0352, shape="fresh", angle=4.0926),
        (1, "right"): Defect("flat", 0.1195, shape="worn", angle=6.0655),
        (2, "left"): Defect("scale", 0.0690, 1.554e-3, angle=5.5219),
        (3, "right"): Defect("flat", 0.0358, shape="fresh", angle=0.3599),
    }
    spec = PassSpec(
        name="two-coaches-37kmh",
        seed=4025,
        speed_kmh=SPEED_KMH,
        wagons=[
            WagonSpec("passenger", 119.69, 0.9867, (0.4707, 0.4356, 0.4575, 0.4508), coach1),
            WagonSpec("passenger", 78.31, 1.0329, (0.4485, 0.4604, 0.4743, 0.4603), coach2),
        ],
        track_factor=1.0938,
    )
    return to_pass(synthesise(spec))


def _with_consist(p: Pass, consist: tuple[Vehicle, ...]) -> Pass:
    return dataclasses.replace(p, metadata=p.metadata.model_copy(update={"consist": consist}))


def test_two_heavy_coaches_at_low_speed_have_their_eight_axles() -> None:
    p, truth = _coaches()
    a = analyse(p)
    assert a.n_axles == 8
    assert not any("not reconciled" in n or "axle spacing" in n for n in a.notes)
    # every axle named as the consist says, in the coaches' layout (bogie 2.4 m, centres 17 m)
    assert [(x.vehicle, x.axle) for x in a.axles] == [(v, k) for v in (1, 2) for k in (1, 2, 3, 4)]
    offsets = np.array([x.offset_m for x in a.axles])
    expected = np.array([0.0, 2.4, 17.0, 19.4, 24.537, 26.937, 41.537, 43.937])
    np.testing.assert_allclose(offsets, expected, atol=0.05)
    wheels = {(w["vehicle"], w["axle"], w["side"]): w for w in truth["wheels"]}
    for w in a.wheels:
        true = wheels[(w.vehicle, w.axle, w.side)]
        assert w.static_load_kn == pytest.approx(true["wheel_load_kn"], rel=0.05)
        assert w.speed_m_s * 3.6 == pytest.approx(SPEED_KMH, rel=0.01)
        assert not any("not reconciled" in r or "orientation" in r for r in w.reasons)
        if true["defect_type"] == "healthy" and not w.impacts:
            assert w.level == "ok", w.reasons


def test_the_percentile_baseline_alone_finds_phantom_axles(monkeypatch: pytest.MonkeyPatch) -> None:
    """The cause, shown: without the quiet levels (the baseline left at the 2nd percentile) the
    same pass has axles it does not have, and then every wheel is ``unknown``, saying why."""
    p, _ = _coaches()

    def no_levels(slow: np.ndarray, *args: object, **kwargs: object) -> tuple[Any, Any]:
        return np.zeros(slow.shape[0]), np.zeros(slow.shape[0], dtype=np.int64)

    monkeypatch.setattr(axles_mod, "quiet_levels", no_levels)
    a = analyse(p)
    assert a.n_axles > 8
    loads = sorted(w.static_load_kn for w in a.wheels)
    assert loads[0] < 5.0  # a phantom: a wheel that weighs nothing
    assert all(w.level == "unknown" for w in a.wheels)
    assert all(any("not reconciled" in r for r in w.reasons) for w in a.wheels)


def test_axles_not_reconciled_with_the_consist_leave_every_wheel_unknown() -> None:
    """The same eight axles against a consist that records nine (the second coach listed with
    five): no wheel gets a verdict, each says why; the assessment keeps them ``unknown``."""
    from pathlib import Path

    from detector.assessment import assess_analysis, estimator

    p, _ = _coaches()
    consist = (
        Vehicle(vehicle_id="C1", vehicle_type="passenger", orientation="a_end_leading", axles=4),
        Vehicle(vehicle_id="C2", vehicle_type="passenger", orientation="a_end_leading", axles=5),
    )
    a = analyse(_with_consist(p, consist))
    assert a.n_axles == 8
    assert all(w.level == "unknown" for w in a.wheels)
    for w in a.wheels:
        assert any("not reconciled" in r and "8 axles found, 9 recorded" in r for r in w.reasons)
    library = Path(__file__).parent / "data" / "assess" / "library-test"
    rows = assess_analysis(a, library=estimator(library))
    assert {r["level"] for r in rows} == {"unknown"}
    assert all("not reconciled" in (r["reason"] or "") for r in rows)


def test_identify_reconciles_by_count_and_by_vehicle() -> None:
    coach = np.array([0.0, 2.4, 17.0, 19.4])
    eight = np.r_[coach, coach + 24.537]
    two = tuple(
        Vehicle(vehicle_id=f"C{i}", vehicle_type="passenger", orientation="a_end_leading", axles=4)
        for i in (1, 2)
    )
    ids, notes = identify(eight, two, bogie_gap_m=3.0)
    assert all(i.unreconciled is None for i in ids) and not notes
    # a phantom between a coach's bogies: nine axles for eight
    nine = np.sort(np.r_[eight, 9.7])
    ids, notes = identify(nine, two, bogie_gap_m=3.0)
    assert all(i.unreconciled and "9 axles found, 8 recorded" in i.unreconciled for i in ids)
    assert any("not reconciled" in n for n in notes)
    # one axle missing: seven for eight, the vehicles still pair up but one is short
    seven = np.delete(eight, 6)
    ids, _ = identify(seven, two, bogie_gap_m=3.0)
    assert all(i.unreconciled and "vehicle 2 (3 found, 4 recorded)" in i.unreconciled for i in ids)
    # a vehicle whose count the consist does not record is found from the spacing: reconciled
    loco = Vehicle(vehicle_id="L1", vehicle_type="locomotive", orientation="a_end_leading")
    ids, notes = identify(eight, (loco, two[1]), bogie_gap_m=3.0)
    assert all(i.unreconciled is None for i in ids)
    assert [i.n_axles for i in ids] == [4] * 8
    assert any("found from the axle spacing" in n for n in notes)
    # no consist: nothing to reconcile (the orientation is unknown instead)
    ids, _ = identify(eight, None, bogie_gap_m=3.0)
    assert all(i.unreconciled is None and i.orientation == "unknown" for i in ids)
