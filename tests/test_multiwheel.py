"""Several wheels on one rail (Simulator II): static loads, decoupling, superposition, channels.

``benchmarks/bench_multiwheel.py`` measures how a coupled bogie with a scale impact differs from
the superposition of its wheels run alone (docs/model.md, "Several wheels").
"""

from __future__ import annotations

import numpy as np
import pytest

from simulator.params import AxleParams, Case, VehicleParams, WheelParams, paper_case
from simulator.results import Result, canonical_case_json
from simulator.solver import Simulation, contact_union, simulate

from .conftest import impact_window

BOGIE = 1.85  # m, wheelsets of a freight bogie
FAR = 12  # bays: the track barely couples wheels this far apart


def with_axles(case: Case, *axles: AxleParams, **update: object) -> Case:
    """``case`` with further wheels, validated."""
    data = {**case.model_dump(), **update, "axles": [axle.model_dump() for axle in axles]}
    return Case.model_validate(data)


def alone_behind(case: Case, offset: float, wheel: WheelParams | None = None) -> Case:
    """One wheel on its own where ``case``'s wheel at ``offset`` behind the leading one runs."""
    data = {**case.model_dump(), "wheel_start": case.wheel_start - offset}
    data["wheel"] = (wheel or WheelParams()).model_dump()
    return Case.model_validate(data)


def static_contact_forces(sim: Simulation, q: np.ndarray) -> list[float]:
    """Every wheel's contact force in the static state q (rolling at V/R_W)."""
    out = []
    for i, w in enumerate(sim.wheels):
        geom = w.contact.geometry(sim.wheel_x(0.0, i))
        rolling = np.zeros(len(geom.dofs))
        rolling[1] = w.nominal_omega
        out.append(w.contact.evaluate(geom, q[geom.dofs], rolling, 0.0).normal_force)
    return out


def static_pads(case: Case) -> np.ndarray:
    sim = Simulation.build(case)
    q = sim.static_equilibrium()
    return sim.model.pad_forces(q, np.zeros_like(q))


def test_each_wheel_carries_its_own_static_load() -> None:
    base = paper_case(defect="healthy", impact_time=0.04, duration=0.01)
    light = VehicleParams(static_wheel_load=60e3)
    case = with_axles(base, AxleParams(offset=FAR * base.track.l_sl, vehicle=light))
    sim = Simulation.build(case)
    q = sim.static_equilibrium()
    loads = [base.vehicle.wheel_load, 60e3]
    np.testing.assert_allclose(static_contact_forces(sim, q), loads, rtol=1e-9)
    pads = sim.model.pad_forces(q, np.zeros_like(q))
    assert pads.sum() == pytest.approx(sum(loads), rel=1e-9)
    # each vehicle chain sits on its own wheel: car body, bogie, wheelset above the contact mass
    assert q[3] > 0 and q[8] > 0 and q[5] - q[6] < q[0] - q[1]


def test_far_wheel_leaves_the_leading_impact_unchanged(impact_result: Result) -> None:
    case = with_axles(impact_window(), AxleParams(offset=FAR * impact_window().track.l_sl))
    result = simulate(case)
    lead = result.peaks["normal_force_wheels"][0]
    assert lead == result.peaks["normal_force"]
    assert lead == pytest.approx(impact_result.peaks["normal_force"], rel=5e-3)
    assert result.peaks["pad_force"] == pytest.approx(impact_result.peaks["pad_force"], rel=5e-3)
    # the round trailing wheel rolls on near its static load, far from the leading one's impact
    trailing = result.arrays["normal_force_wheels"][:, 1]
    assert np.all(np.abs(trailing / case.vehicle.wheel_load - 1) < 0.25)


def test_bogie_static_pad_forces_superpose() -> None:
    """The track is linear: a bogie's static pad forces are those of its wheels alone, summed."""
    lead = paper_case(speed_kmh=30, defect="healthy", impact_time=0.04, duration=0.01)
    coupled = static_pads(with_axles(lead, AxleParams(offset=BOGIE)))
    superposed = static_pads(lead) + static_pads(alone_behind(lead, BOGIE))
    loaded = superposed > 0.01 * superposed.max()
    assert loaded.sum() >= 6
    np.testing.assert_allclose(coupled[loaded], superposed[loaded], rtol=5e-3)
    assert coupled.sum() == pytest.approx(superposed.sum(), rel=1e-9)


def test_one_wheel_channels_and_identity_are_unchanged(impact_result: Result) -> None:
    a = impact_result.arrays
    np.testing.assert_array_equal(a["normal_force_wheels"][:, 0], a["normal_force"])
    np.testing.assert_array_equal(a["displacement_wheels"][:, 0], a["displacement"])
    np.testing.assert_array_equal(a["omega_wheels"][:, 0], a["omega"])
    np.testing.assert_array_equal(a["wheel_offset"], [0.0])
    assert '"axles"' not in canonical_case_json(impact_window())


def test_bogie_records_every_wheel() -> None:
    lead = paper_case(speed_kmh=30, defect="healthy", impact_time=0.04, duration=0.002)
    trailing = WheelParams(r_w=0.45)
    result = simulate(with_axles(lead, AxleParams(offset=BOGIE, wheel=trailing)))
    a = result.arrays
    n = len(a["time"])
    assert a["normal_force_wheels"].shape == (n, 2)
    assert a["acceleration_wheels"].shape == (n, 2, 4)
    np.testing.assert_array_equal(a["wheel_offset"], [0.0, BOGIE])
    np.testing.assert_allclose(a["normal_force_wheels"], lead.vehicle.wheel_load, rtol=0.01)
    # each wheel rolls at its own V/ρ: the smaller wheel turns faster
    np.testing.assert_allclose(
        a["omega_wheels"][0], lead.speed / np.array([0.495, 0.45]), rtol=1e-3
    )
    np.testing.assert_allclose(a["radius_wheels"][0], [0.495, 0.45], atol=1e-9)
    assert result.metadata["wheels"] == 2


def test_contact_union_keeps_shared_dofs_once() -> None:
    union, index = contact_union([np.array([3, 4, 20, 21, 22, 23]), np.array([8, 9, 22, 23, 24])])
    np.testing.assert_array_equal(union, [3, 4, 20, 21, 22, 23, 8, 9, 24])
    np.testing.assert_array_equal(index[0], [0, 1, 2, 3, 4, 5])
    np.testing.assert_array_equal(index[1], [6, 7, 4, 5, 8])


def test_wheels_must_not_overlap() -> None:
    base = paper_case(impact_time=0.04, duration=0.01)
    with pytest.raises(ValueError, match=r"axles\[1\]\.offset = 2\.000 m"):
        with_axles(base, AxleParams(offset=BOGIE), AxleParams(offset=2.0))
    with pytest.raises(ValueError, match=r"axles\[0\]\.offset"):
        with_axles(base, AxleParams(offset=0.5))


def test_every_wheel_stays_on_the_track() -> None:
    base = paper_case(impact_time=0.04, duration=0.01)
    with pytest.raises(ValueError, match=r"the wheel of axles\[0\]\.offset runs from"):
        with_axles(base, AxleParams(offset=base.wheel_start - 2.0))


def test_dipped_weld_strikes_both_wheels_of_a_bogie_at_the_same_place() -> None:
    """One run, two wheels 1.85 m apart over a 0.5 mm × 0.4 m dip: each peaks at the dip."""
    from simulator.params import DippedWeld, SolverParams, TrackParams
    from simulator.solver import simulate

    weld = DippedWeld(position=9.0, depth=0.5e-3, length=0.4)
    speed = 100 / 3.6
    case = Case(
        speed=speed,
        wheel_start=8.0,
        track=TrackParams(n_sleepers=30, dipped_welds=(weld,)),
        axles=(AxleParams(offset=1.85),),
        solver=SolverParams(dt=1e-5, duration=(1.85 + 1.6) / speed),
    )
    result = simulate(case)
    times = result.peaks["normal_force_time_wheels"]
    places = [
        case.wheel_start - offset + speed * t for offset, t in zip((0.0, 1.85), times, strict=True)
    ]
    for x, peak in zip(places, result.peaks["normal_force_wheels"], strict=True):
        assert 8.8 < x < 9.6
        assert peak > 1.05 * case.vehicle.wheel_load
    assert abs(places[0] - places[1]) < 0.1
