"""Whole runs: static state, Δt convergence, pinned figures, kinematics, result file.

After a deliberate change of the model, regenerate the pinned figures and say so in
docs/validation.md:

    python -c "from tests.test_simulation import write_pins; write_pins()"
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from simulator.model import SystemModel, vehicle_static_deflections
from simulator.params import GRAVITY, FlatDefect, VehicleParams, WheelParams, paper_case
from simulator.results import Result
from simulator.solver import Simulation, simulate
from simulator.wheel import WheelProfile

from .conftest import impact_window

PINNED = Path(__file__).parent / "data" / "pinned_impact.json"


def write_pins() -> None:
    """Re-run the pinned impact and write its figures."""
    result = simulate(impact_window())
    pins = {
        "case": "tests.conftest.impact_window(): the paper's 2 mm x 100 mm scale, 100 kN, "
        "40 km/h, impact mid-bay between sleepers 44 and 45",
        "normal_force_n": result.peaks["normal_force"],
        "pad_force_n": result.peaks["pad_force"],
        "impact_bay": result.summary()["impact_bay"],
    }
    PINNED.write_text(json.dumps(pins, indent=2) + "\n")


def test_static_equilibrium_of_vehicle_and_track() -> None:
    case = impact_window()
    sim = Simulation.build(case)
    q = sim.static_equilibrium()
    d = vehicle_static_deflections(case.vehicle)
    compressions = np.array([q[0] - q[1], q[1] - q[2], q[2] - q[3]])
    np.testing.assert_allclose(compressions, d, rtol=1e-9)
    w4, w3, w2 = (m * GRAVITY for m in case.vehicle.masses[:3])
    assert d[0] == pytest.approx(w4 / case.vehicle.k_bg34, rel=1e-12)
    assert d[1] == pytest.approx((w4 + w3) / case.vehicle.k_bg23, rel=1e-12)
    assert d[2] == pytest.approx((w4 + w3 + w2) / case.vehicle.k_bg12, rel=1e-12)
    pads = sim.model.pad_forces(q, np.zeros_like(q))
    assert pads.sum() == pytest.approx(case.vehicle.wheel_load, rel=1e-9)


def test_static_load_sets_the_car_body_mass() -> None:
    vehicle = VehicleParams(static_wheel_load=27e3)
    assert vehicle.wheel_load == pytest.approx(27e3, rel=1e-12)
    assert vehicle.car_body_mass == pytest.approx(27e3 / GRAVITY - 1450.0)
    assert VehicleParams().wheel_load == pytest.approx(100e3, rel=1e-3)
    with pytest.raises(ValueError, match="static_wheel_load"):
        VehicleParams(static_wheel_load=10e3)


def test_paper_case_places_an_impact_between_sleepers_44_and_45_at_1_637_s() -> None:
    case = paper_case()
    profile = WheelProfile.from_params(case.wheel)
    t = 1.637
    phi = case.speed * t / case.wheel.r_w  # nominal rolling
    # the scale's centre C_P is at the bottom then; its apex lies within the scale's half-length
    assert profile.radius(np.array([phi]))[0] > 0.495 + 1.5e-3
    theta = phi + np.linspace(-0.05, 0.05, 20001) / 0.495
    apex = theta[np.argmax(profile.radius(theta))]
    assert profile.radius(np.array([apex]))[0] == pytest.approx(0.495 + 2e-3, abs=1e-8)
    assert abs(apex - phi) * 0.495 < 0.05
    x = case.wheel_start + case.speed * t
    assert case.track.sleeper_position(44) < x < case.track.sleeper_position(45)
    # the scale strikes about every 0.28 s at 40 km/h
    assert 2 * math.pi * 0.495 / case.speed == pytest.approx(0.28, abs=0.005)


def test_peak_contact_force_converges_in_dt(
    impact_result: Result, impact_result_coarse: Result
) -> None:
    fine = impact_result.peaks["normal_force"]
    coarse = impact_result_coarse.peaks["normal_force"]
    assert abs(coarse - fine) / fine < 0.01


def test_pinned_figures(impact_result: Result) -> None:
    """Our F_N and pad force for the paper's impact: a change of the model must be deliberate."""
    pinned = json.loads(PINNED.read_text())
    assert impact_result.peaks["normal_force"] == pytest.approx(pinned["normal_force_n"], rel=2e-3)
    assert impact_result.peaks["pad_force"] == pytest.approx(pinned["pad_force_n"], rel=2e-3)
    assert impact_result.summary()["impact_bay"] == pinned["impact_bay"]


def test_impact_kinematics(impact_result: Result) -> None:
    case = impact_window()
    peaks = impact_result.peaks
    static = case.vehicle.wheel_load
    assert peaks["normal_force"] > 1.5 * static
    # the scale lifts the contact by up to h_max: slip V − Ω·ρ up to about Ω·h_max
    omega = case.speed / case.wheel.r_w
    assert 0.5 * omega * 2e-3 < peaks["slip_speed"] < 1.2 * omega * 2e-3
    # friction never exceeds μ_X0 times the normal force
    assert peaks["friction_force"] <= 0.14 * peaks["normal_force"]
    # contact is lost after the apex and regained
    fn = impact_result.arrays["normal_force"]
    assert fn.min() == 0.0 and fn[-1] > 0.5 * static
    # the peak is the scale: within 60 mm before to 60 mm after the nominal apex position
    apex_time = 0.04
    assert abs(peaks["normal_force_time"] - apex_time) * case.speed < 0.06


def test_healthy_wheel_rolls_at_its_static_load() -> None:
    case = paper_case(defect="healthy", impact_time=0.04, duration=0.02)
    result = simulate(case)
    fn = result.arrays["normal_force"]
    assert np.all(np.abs(fn - case.vehicle.wheel_load) < 0.01 * case.vehicle.wheel_load)
    assert result.peaks["slip_speed"] < 1e-4


def test_result_file_round_trip(impact_result: Result, tmp_path: Path) -> None:
    path = impact_result.save(tmp_path / "run.npz")
    back = Result.load(path)
    assert back.metadata["case_hash"] == impact_result.metadata["case_hash"]
    assert back.peaks == impact_result.peaks
    for name, array in impact_result.arrays.items():
        np.testing.assert_array_equal(back.arrays[name], array)
    with np.load(path) as data:
        meta = json.loads(str(data["metadata"]))
    assert meta["channels"]["pad_force"]["unit"] == "N"
    assert SystemModel.build(impact_window()).n_dofs == meta["dofs"]


def test_every_revolution_gives_one_impact() -> None:
    case = paper_case(speed_kmh=100, impact_time=0.05, duration=0.2, dt=1e-5)
    result = simulate(case)
    impacts = result.impacts()
    assert len(impacts) == 2
    period = 2 * math.pi * case.wheel.r_w / case.speed
    spacing = impacts[1]["time_s"] - impacts[0]["time_s"]
    assert spacing == pytest.approx(period, rel=0.02)
    assert impacts[0]["bay"] == 44
    for hit in impacts:
        assert hit["contact_force_kn"] > 1.5 * case.vehicle.wheel_load / 1e3
        assert 0 < hit["pad_force_kn"] < hit["contact_force_kn"]
    assert max(h["contact_force_kn"] for h in impacts) * 1e3 == pytest.approx(
        result.peaks["normal_force"], rel=0.01
    )


def test_single_impact_window(impact_result: Result) -> None:
    (hit,) = impact_result.impacts()
    assert hit["bay"] == 44
    assert hit["contact_force_kn"] * 1e3 == pytest.approx(
        impact_result.peaks["normal_force"], rel=1e-3
    )


@pytest.mark.parametrize(
    "flat",
    [FlatDefect(length=0.06, angle=0.0), FlatDefect(length=0.03, shape="fresh", angle=0.0)],
    ids=["worn-60mm", "fresh-30mm"],
)
def test_static_equilibrium_with_a_flat_under_the_wheel(flat: FlatDefect) -> None:
    case = impact_window().model_copy(update={"wheel": WheelParams(defects=(flat,))})
    sim = Simulation.build(case)
    q = sim.static_equilibrium()
    geom = sim.contact.geometry(sim.wheel_x(0.0))
    rolling = np.zeros(len(geom.dofs))
    rolling[1] = case.speed / case.wheel.r_w
    state = sim.contact.evaluate(geom, q[geom.dofs], rolling, 0.0)
    assert state.normal_force == pytest.approx(case.vehicle.wheel_load, rel=1e-9)
    # the wheel sits lower than on a round wheel, by about the flat's depth
    round_wheel = Simulation.build(impact_window()).static_equilibrium()
    assert q[3] - round_wheel[3] > 0.5 * flat.length**2 / (16 * case.wheel.r_w)


@pytest.mark.parametrize("law", ["halfspace", "line"])
def test_start_is_in_equilibrium_when_a_scale_is_already_in_contact(law: str) -> None:
    """The static state is solved for the rolling wheel the run starts with: no start-up jolt.
    The wheel rests on the scale, so it sits higher than a wheel whose scale is away from the
    rail, by a good part of the scale's 2 mm; with the line contact the elements under the
    scale, ahead of the wheel centre, carry the load (the half-space carries it as an equivalent
    lift of the nominal tread, docs/model.md §2, so its elements are centred)."""
    case = paper_case(impact_time=0.0035, duration=0.0005)
    case = case.model_copy(update={"contact": case.contact.model_copy(update={"law": law})})
    sim = Simulation.build(case)
    q = sim.static_equilibrium()
    omega = sim.steady_rolling_speed(q)
    q = sim.static_equilibrium(omega)
    geom = sim.contact.geometry(sim.wheel_x(0.0))
    rolling = np.zeros(len(geom.dofs))
    rolling[1] = omega
    state = sim.contact.evaluate(geom, q[geom.dofs], rolling, 0.0)
    away = paper_case(impact_time=0.04, duration=0.0005)
    away = away.model_copy(update={"contact": away.contact.model_copy(update={"law": law})})
    assert Simulation.build(away).static_equilibrium()[3] - q[3] > 0.5e-3  # lifted (w down +)
    if law == "line":
        xi = sim.contact.xi_elements
        assert state.element_force @ xi / state.normal_force > 0.01  # carried by the scale ahead
    residual = sim.model.stiffness @ q - sim.model.gravity
    residual[geom.dofs] -= state.forces
    residual[4] = 0.0  # the rotation: steady rolling, checked below
    assert np.max(np.abs(residual)) < 1e-6 * case.vehicle.wheel_load
    assert abs(state.forces[1]) < 1e-4 * case.vehicle.wheel_load * case.wheel.r_w
