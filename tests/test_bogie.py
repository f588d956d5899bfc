"""A bogie frame shared by two wheels: bounce and pitch against hand formulas."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

from simulator.model import BOGIE, CAR_BODY, SystemModel, wheel_dofs
from simulator.params import AxleParams, BogieFrame, Case, SolverParams, TrackParams
from simulator.solver import Simulation

HALF_BASE = 0.925  # 1.85 m wheelbase of an 18-100 bogie


def _bogie_case(**bogie: object) -> Case:
    return Case(
        speed=10.0,
        wheel_start=8.0,
        track=TrackParams(n_sleepers=30),
        axles=(AxleParams(offset=2 * HALF_BASE),),
        bogies=(BogieFrame(wheels=(0, 1), **bogie),),  # type: ignore[arg-type]
        solver=SolverParams(duration=0.01),
    )


def _frame_modes(case: Case) -> np.ndarray:
    """Frequencies of the frame alone: car bodies and wheelsets held still."""
    model = SystemModel.build(case)
    frame = [int(wheel_dofs(i)[BOGIE]) for i in (0, 1)]
    m = model.mass[frame][:, frame].toarray()
    k = model.stiffness[frame][:, frame].toarray()
    return np.sqrt(sla.eigh(k, m, eigvals_only=True)) / (2 * np.pi)


def test_frame_bounce_and_pitch_frequencies() -> None:
    inertia = 300.0
    case = _bogie_case(pitch_inertia=inertia)
    v = case.vehicle
    mass = 2 * v.m_bg3
    bounce = np.sqrt((2 * v.k_bg23 + 2 * v.k_bg34) / mass) / (2 * np.pi)
    # the secondary suspension sits at the centre: no pitch stiffness from it
    pitch = np.sqrt(2 * v.k_bg23 * HALF_BASE**2 / inertia) / (2 * np.pi)
    np.testing.assert_allclose(sorted(_frame_modes(case)), sorted([bounce, pitch]), rtol=1e-9)


def test_frame_with_its_mass_at_the_axles_has_the_quarter_car_masses() -> None:
    shared = SystemModel.build(_bogie_case())
    alone = SystemModel.build(_bogie_case().model_copy(update={"bogies": ()}))
    np.testing.assert_allclose(shared.mass.toarray(), alone.mass.toarray(), atol=1e-9)
    # only the secondary suspension moved: its total stiffness is unchanged
    k_shared, k_alone = shared.stiffness.toarray(), alone.stiffness.toarray()
    assert k_shared.sum() == pytest.approx(k_alone.sum(), abs=1e-3)
    car = int(wheel_dofs(0)[CAR_BODY])
    assert k_shared[car, int(wheel_dofs(1)[BOGIE])] == pytest.approx(-0.5 * 2.55e6)


def test_shared_frame_static_state_carries_both_wheel_loads() -> None:
    sim = Simulation.build(_bogie_case(pitch_inertia=300.0))
    q = sim.static_equilibrium()
    pads = sim.model.pad_forces(q, np.zeros_like(q))
    assert pads.sum() == pytest.approx(2 * sim.case.vehicle.wheel_load, rel=1e-9)
    # equal wheels, symmetric frame: no pitch at rest
    b0, b1 = (q[int(wheel_dofs(i)[BOGIE])] for i in (0, 1))
    assert b0 == pytest.approx(b1, rel=1e-3)


def test_bogie_must_join_existing_distinct_wheels() -> None:
    with pytest.raises(ValueError, match="wheel 2 does not exist"):
        Case.model_validate({**_bogie_case().model_dump(), "bogies": [{"wheels": (0, 2)}]})
    with pytest.raises(ValueError, match="two different wheels"):
        Case.model_validate({**_bogie_case().model_dump(), "bogies": [{"wheels": (1, 1)}]})


def test_scale_impact_under_a_shared_frame() -> None:
    from simulator.params import paper_case
    from simulator.solver import simulate

    lead = paper_case(impact_time=0.04, duration=0.06, dt=1e-5)
    base = lead.model_copy(update={"axles": (AxleParams(offset=2 * HALF_BASE),)})
    shared = base.model_copy(update={"bogies": (BogieFrame(wheels=(0, 1), pitch_inertia=300.0),)})
    alone, frame = simulate(base), simulate(shared)
    # the primary suspension isolates the frame at impact frequencies: the same impact
    assert frame.peaks["normal_force"] == pytest.approx(alone.peaks["normal_force"], rel=0.02)
    assert frame.peaks["pad_force"] == pytest.approx(alone.peaks["pad_force"], rel=0.02)
    # but the frame pitches: its two ends move apart during the impact, unlike two loose masses
    d = frame.arrays["displacement_wheels"]
    pitch = d[:, 0, 1] - d[:, 1, 1]
    assert np.ptp(pitch) > 1e-5
