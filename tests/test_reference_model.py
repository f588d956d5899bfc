"""The second model (benchmarks/reference_model, issue 20): its statics against closed forms,
and one short pass through the project's writer and reader."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from benchmarks.reference_model.hertz import hertz_constant, static_approach
from benchmarks.reference_model.params import TrackParams, VehicleParams
from benchmarks.reference_model.profile import Defect, trajectory
from benchmarks.reference_model.recording import to_pass
from benchmarks.reference_model.station import PassSpec, WagonSpec, synthesise
from benchmarks.reference_model.track import cached, winkler_deflection
from benchmarks.reference_model.wheel import simulate
from detector.recording import read_pass, write_pass

PACKAGE = Path(__file__).resolve().parents[1] / "benchmarks" / "reference_model"


def test_hertz_constant_and_static_approach() -> None:
    # Johnson's approximation; exact Hertz (elliptic integrals) gives 9.51e10 for these radii
    # (docs/model.md, "Hertz constant"): within 1 %
    c_h = hertz_constant(0.495)
    assert c_h == pytest.approx(9.51e10, rel=0.01)
    assert static_approach(100e3, c_h) == pytest.approx((100e3 / c_h) ** (2 / 3), rel=1e-12)
    assert 1e3 * static_approach(100e3, c_h) == pytest.approx(0.103, abs=0.001)


def test_round_wheel_rests_at_its_static_hertz_approach() -> None:
    track = cached(TrackParams())
    q = 100e3
    run = simulate(track, [15, 16], VehicleParams(static_load=q), 0.495, None, 7.0, 0.5, 10.0)
    # sleeper passing moves a round wheel's contact force by well under 1 %
    assert np.abs(run.force / q - 1).max() < 0.005
    assert np.all(run.lift == 0.0)


def test_track_statics_against_hetenyi() -> None:
    p = TrackParams()
    track = cached(p)
    w_h, share_h = winkler_deflection(p, 100e3)
    for fraction in (0.0, 0.5):
        x = track.sleeper_x[15] + fraction * p.sleeper_spacing
        w = float(np.interp(x, track.x, track.static_w)) * 100e3
        assert w == pytest.approx(w_h, rel=0.02)  # measured: −0.15 % and +0.28 %
        pads = np.array([np.interp(x, track.x, track.static_pad[:, j]) for j in range(32)])
        assert pads.sum() == pytest.approx(1.0, abs=1e-3)
    over = track.static_pad[int(round(track.sleeper_x[15] / track.dx)), 15]
    assert over == pytest.approx(share_h, rel=0.02)


def test_defect_trajectories() -> None:
    r = 0.46
    scale = trajectory(Defect("scale", 0.08, 1.5e-3, angle=1.0), r)
    assert scale.values.max() == pytest.approx(1.5e-3, rel=1e-3)
    assert scale.values.min() >= 0.0
    fresh = Defect("flat", 0.06, shape="fresh", angle=1.0)
    t = trajectory(fresh, r)
    # the centre drops by the chord's depth when the flat lies flat on the rail
    assert -t.values.min() == pytest.approx(fresh.depth(r), rel=1e-3)
    assert fresh.depth(r) == pytest.approx(r * (1 - math.cos(math.asin(0.03 / r))), rel=1e-12)
    worn = Defect("flat", 0.06, shape="worn", angle=1.0)
    assert -trajectory(worn, r).values.min() <= worn.depth(r) + 1e-9


def test_physics_shares_no_code_with_the_simulator() -> None:
    for path in PACKAGE.glob("*.py"):
        if path.name in ("recording.py", "compare_project.py"):  # sensors; a comparison run
            continue
        for line in path.read_text().splitlines():
            words = line.split()
            assert not (words[:1] in (["from"], ["import"]) and "simulator" in line), path.name


def test_a_short_pass_round_trips_through_the_writer(tmp_path: Path) -> None:
    wagon = WagonSpec(
        "freight", 60.0, defects={(2, "left"): Defect("scale", 0.08, 1.5e-3, angle=2.0)}
    )
    spec = PassSpec("ref-roundtrip", 7, 120.0, [wagon])
    synthesis = synthesise(spec)
    # the healthy rail: ∫F dt·V = Σ wheel loads × sleeper spacing on every pad
    v = 120 / 3.6
    integral = synthesis.pads["right"].sum(axis=0) / spec.sample_rate_hz * v
    np.testing.assert_allclose(integral, 4 * 60e3 * 0.5435, rtol=0.01)
    p, truth = to_pass(synthesis)
    write_pass(p, tmp_path / "pass.mcap")
    back = read_pass(tmp_path / "pass.mcap")
    assert back.n_sensors == 20 and back.sample_rate_hz == 10_000.0
    np.testing.assert_allclose(back.loads(), p.loads(), rtol=1e-6, atol=1.0)
    assert back.truth is not None and len(back.truth.wheels) == 8
    assert back.metadata.consist is not None and back.metadata.consist[0].vehicle_type == "freight"
    assert {w["defect_type"] for w in truth["wheels"]} == {"healthy", "scale"}
    scaled = next(w for w in truth["wheels"] if w["defect_type"] == "scale")
    assert scaled["height_mm"] == pytest.approx(1.5)
    assert any(i["in_zone"] and i["contact_force_kn"] > 60 for i in scaled["impacts"])
    json.dumps(truth)  # the truth JSON is plain data


def test_figures_count_every_wheel_above_its_limit_reported_ok() -> None:
    """The "levels at the 1 mm limit" table judges every wheel at 1 mm; the verdicts that count
    are at the wheel's own limit. A passenger wheel of 1.07 mm reported ``exceeds`` (its 0.5 mm
    limit) with an interval below 1 mm sits in that table's ``ok`` column (second-model-2) but is
    no wheel reported ``ok``; a wheel above its limit reported ``ok`` is counted whether or not
    its truth has a strike in the zone (missed exceedances count only those with one)."""
    from benchmarks.reference_model.figures import (
        figure_lines,
        missed_exceedances,
        silent_exceedances,
    )
    from detector.scoring import Wheel, level_at, score

    def wheel(vtype: str, h: float, level: str, interval: list[float], in_zone: bool) -> Wheel:
        row = {
            "vehicle": 1,
            "axle": 1,
            "side": "left",
            "defect": "flat",
            "height_mm": sum(interval) / 2,
            "height_interval_mm": interval,
            "p_exceeds": {"0.5": 0.8 if interval[0] > 0.4 else 0.1, "1.0": 0.01},
            "level": level,
            "speed_kmh": 100.0,
        }
        truth = {
            "vehicle_type": vtype,
            "defect_type": "flat",
            "height_mm": h,
            "impacts": [{"in_zone": in_zone}],
        }
        return Wheel(row, truth)

    passenger = wheel("passenger", 1.07, "exceeds", [0.40, 0.94], True)
    assert level_at(passenger.row, 1.0) == "ok"  # the 1 mm table's "> 1, ok" entry
    seen = wheel("freight", 1.2, "ok", [0.6, 0.9], True)
    unseen = wheel("freight", 1.3, "ok", [0.6, 0.9], False)
    wheels = [passenger, seen, unseen]
    assert missed_exceedances(wheels) == [seen]
    assert silent_exceedances(wheels) == [seen, unseen]
    lines = figure_lines(wheels)
    assert "MISSED EXCEEDANCES (above the limit, a strike seen, reported ok): 1" in lines
    silent = "above the limit reported ok, a strike seen or not: 2 (no strike in the zone: 1)"
    assert silent in lines
    assert any(line.startswith("  unseen: ") and "1.30 mm" in line for line in lines)
    assert any("applied to every wheel" in line for line in score(wheels).lines())
