"""Line contact: Hertz law from the distributed law, damping laws, friction and slip, tangent."""

from __future__ import annotations

import math

import numpy as np
import pytest

from simulator.contact import damping_coefficient, friction_coefficient
from simulator.params import (
    Case,
    ContactParams,
    ScaleDefect,
    SolverParams,
    TrackParams,
    WheelParams,
)
from simulator.solver import Simulation


def _simulation(
    contact: ContactParams | None = None, wheel: WheelParams | None = None, speed: float = 10.0
) -> Simulation:
    case = Case(
        speed=speed,
        wheel_start=5.0 * 0.5435 + 0.2,
        track=TrackParams(n_sleepers=16),
        contact=contact or ContactParams(),
        wheel=wheel or WheelParams(),
        solver=SolverParams(duration=0.01),
    )
    return Simulation.build(case)


def _contact_state(
    sim: Simulation, z1: float, z1_dot: float = 0.0, omega: float = 0.0, phi: float = 0.0
):
    geom = sim.contact.geometry(sim.wheel_x(0.0))
    q_s = np.zeros(len(geom.dofs))
    v_s = np.zeros(len(geom.dofs))
    q_s[0], q_s[1] = z1, phi
    v_s[0], v_s[1] = z1_dot, omega
    return geom, sim.contact.evaluate(geom, q_s, v_s, 0.0)


@pytest.mark.parametrize("n_elements", [500, 1000, 4000])
@pytest.mark.parametrize("delta", [2e-5, 1e-4, 2.5e-4])
def test_distributed_law_reproduces_hertz_whatever_the_element_count(
    n_elements: int, delta: float
) -> None:
    contact = ContactParams(n_elements_min=n_elements, element_length_max=1.0)
    sim = _simulation(contact, speed=1e-9)
    assert sim.contact.n_elements == n_elements
    _, state = _contact_state(sim, delta)
    assert state.normal_force == pytest.approx(sim.model.c_h * delta**1.5, rel=0.01)
    # the root-split quadrature makes it exact, not only within 1 %
    assert state.normal_force == pytest.approx(sim.model.c_h * delta**1.5, rel=1e-10)


def test_hertz_static_approach() -> None:
    """On a rigid rail the static approach under W is (W/C_H)^(2/3)."""
    sim = _simulation(speed=1e-9)
    load = 1e5
    z = 1e-4
    for _ in range(30):
        _, state = _contact_state(sim, z)
        residual = state.normal_force - load
        z -= residual / (-state.jacobian[0, 0])
        if abs(residual) < 1e-9 * load:
            break
    assert z == pytest.approx((load / sim.model.c_h) ** (2 / 3), rel=1e-6)


@pytest.mark.parametrize("law", ["flores", "lankarani_nikravesh"])
def test_hysteretic_damping_on_uniform_approach(law: str) -> None:
    contact = ContactParams(damping_law=law)
    sim = _simulation(contact, speed=1e-9)
    delta, rate = 1e-4, 0.3
    _, state = _contact_state(sim, delta, z1_dot=rate)
    chi = damping_coefficient(law, 0.65)
    expected = sim.model.c_h * delta**1.5 * (1 + chi * rate / 10.0)
    assert state.normal_force == pytest.approx(expected, rel=1e-9)


def test_damping_coefficients() -> None:
    assert damping_coefficient("flores", 0.65) == pytest.approx(8 * 0.35 / (5 * 0.65))
    assert damping_coefficient("lankarani_nikravesh", 0.65) == pytest.approx(3 * (1 - 0.65**2) / 4)
    assert damping_coefficient("none", 0.65) == 0.0


def test_friction_law() -> None:
    params = ContactParams()
    assert friction_coefficient(0.0, params)[0] == 0.0
    m, _ = friction_coefficient(5.0, params)
    assert m == pytest.approx(
        (0.11 + 0.03 * math.exp(-12.5)) * 2 / math.pi * math.atan(4000), rel=1e-12
    )
    assert friction_coefficient(-5.0, params)[0] == pytest.approx(-m)
    small = 1e-5
    _, slope = friction_coefficient(small, params)
    assert slope == pytest.approx(0.14 * 800 * 2 / math.pi, rel=1e-2)
    tanh = ContactParams(friction_regularisation="tanh")
    assert friction_coefficient(0.001, tanh)[0] == pytest.approx(
        (0.11 + 0.03 * math.exp(-0.0025)) * math.tanh(0.8), rel=1e-12
    )


def test_rolling_wheel_does_not_slip_and_a_skidding_one_does() -> None:
    speed = 10.0
    sim = _simulation(speed=speed)
    delta = 1e-4
    rolling = speed / (0.495 - delta)  # ρ = R_W − z1 + w on a rigid rail
    _, state = _contact_state(sim, delta, omega=rolling)
    assert abs(state.friction_force) < 1e-9 * state.normal_force
    assert abs(state.slip_speed) < 1e-12
    _, skid = _contact_state(sim, delta, omega=0.0)
    mu, _ = friction_coefficient(speed, sim.case.contact)
    assert skid.friction_force == pytest.approx(mu * skid.normal_force, rel=1e-9)
    assert skid.slip_speed == pytest.approx(speed)
    # friction on the skidding wheel spins it up: positive moment in the rolling sense
    assert skid.forces[1] > 0


def test_scale_lifts_the_contact_and_resists_rotation_while_climbing() -> None:
    scale = ScaleDefect(height=2e-3, length=0.1, angle=0.05)  # centre 0.05 rad ahead
    sim = _simulation(wheel=WheelParams(defects=(scale,)), speed=1e-9)
    _, state = _contact_state(sim, 1e-4)
    assert state.normal_force > 10 * sim.model.c_h * 1e-4**1.5  # the scale digs in hard
    assert state.forces[1] < 0  # climbing the scale's leading flank brakes the rotation


def _deflected_state(sim: Simulation, seed: int = 7) -> tuple[np.ndarray, np.ndarray, float]:
    """A rolling wheel on a randomly deflected, moving rail: the iterate (q, q̇) and c_v."""
    geom = sim.contact.geometry(sim.wheel_x(0.0))
    rng = np.random.default_rng(seed)
    n = len(geom.dofs)
    q = np.zeros(n)
    q[0] = 2e-4
    q[2::2] = 1e-4 * rng.uniform(0.8, 1.0, (n - 2) // 2)
    q[3::2] = 1e-5 * rng.uniform(-1, 1, (n - 2) // 2)
    v = np.zeros(n)
    v[0], v[1] = 0.05, 11.0 / 0.4955
    v[2:] = 0.01 * rng.uniform(-1, 1, n - 2)
    return q, v, 4e5


def _assert_tangent_matches_finite_differences(
    sim: Simulation, q: np.ndarray, v: np.ndarray, c_v: float
) -> None:
    """Every column of the tangent but the rotation's against central differences (step 1 nm,
    the velocities moved with it as Newmark's c_v·Δq)."""
    geom = sim.contact.geometry(sim.wheel_x(0.0))
    state = sim.contact.evaluate(geom, q, v, c_v)
    h = 1e-9
    scale = np.abs(state.jacobian).max()
    for col in [0, *range(2, len(q))]:
        dq = np.zeros(len(q))
        dq[col] = h
        plus = sim.contact.evaluate(geom, q + dq, v + c_v * dq, c_v).forces
        minus = sim.contact.evaluate(geom, q - dq, v - c_v * dq, c_v).forces
        np.testing.assert_allclose(
            state.jacobian[:, col], (plus - minus) / (2 * h), atol=2e-4 * scale, rtol=2e-3
        )


def test_tangent_matches_finite_differences() -> None:
    scale = ScaleDefect(height=1e-3, length=0.1, angle=0.03)
    sim = _simulation(wheel=WheelParams(defects=(scale,)), speed=11.0)
    q, v, c_v = _deflected_state(sim)
    _assert_tangent_matches_finite_differences(sim, q, v, c_v)
    geom = sim.contact.geometry(sim.wheel_x(0.0))
    state = sim.contact.evaluate(geom, q, v, c_v)
    n = len(q)
    # the rotation column: the profile's slope and curvature come from tables, so agreement is
    # to the table's resolution; a small step keeps the slip within the friction's linear range
    dq = np.zeros(n)
    dq[1] = 1e-10
    plus = sim.contact.evaluate(geom, q + dq, v + c_v * dq, c_v).forces
    minus = sim.contact.evaluate(geom, q - dq, v - c_v * dq, c_v).forces
    fd = (plus - minus) / 2e-10
    np.testing.assert_allclose(state.jacobian[:, 1], fd, rtol=0.01, atol=1e-3 * np.abs(fd).max())


def _fast_line(merge: int, wheel: WheelParams | None = None) -> Simulation:
    """The fast path's contact line (1 mm elements) with ``merge`` elements on a round tread."""
    contact = ContactParams(n_elements_min=20, element_length_max=1e-3, round_tread_merge=merge)
    return _simulation(contact, wheel=wheel, speed=11.0)


@pytest.mark.parametrize("delta", [2e-5, 1e-4, 2.5e-4])
def test_merged_elements_still_reproduce_hertz(delta: float) -> None:
    """Six 1 mm elements integrated as one on a round wheel: the parabolic gap is still
    integrated exactly, so F = C_H·δ^1.5 to rounding."""
    contact = ContactParams(n_elements_min=20, element_length_max=1e-3, round_tread_merge=6)
    sim = _simulation(contact, speed=1e-9)
    _, state = _contact_state(sim, delta)
    assert state.normal_force == pytest.approx(sim.model.c_h * delta**1.5, rel=1e-10)
    # the pressure record shares the merged elements' forces out: it still adds up
    assert state.element_force.sum() == pytest.approx(state.normal_force, rel=1e-12)


def test_merged_elements_agree_with_fine_ones_on_a_deflected_rail() -> None:
    """On a round wheel over a deflected, moving rail (the rail's Hermite cubic under the
    parabola) merged elements give the fine elements' forces within 10⁻⁶ and their tangent
    within 2·10⁻⁵ (the rail's shape functions, cubic, are followed by the merged quadratic)."""
    fine, merged = _fast_line(1), _fast_line(6)
    q, v, c_v = _deflected_state(fine)
    geom = fine.contact.geometry(fine.wheel_x(0.0))
    a = fine.contact.evaluate(geom, q, v, c_v)
    b = merged.contact.evaluate(geom, q, v, c_v)
    assert a.normal_force > 1e4  # a real contact, not an empty one
    np.testing.assert_allclose(b.forces, a.forces, rtol=1e-6, atol=1e-6 * a.normal_force)
    scale = np.abs(a.jacobian).max()
    np.testing.assert_allclose(b.jacobian, a.jacobian, atol=2e-5 * scale)
    # the pressure record is coarser, not different in sum or place
    assert b.element_force.sum() == pytest.approx(a.element_force.sum(), rel=1e-6)
    centre = np.average(fine.contact.xi_elements, weights=a.element_force)
    assert np.average(fine.contact.xi_elements, weights=b.element_force) == pytest.approx(
        centre, abs=0.5e-3
    )


def test_merged_tangent_matches_finite_differences() -> None:
    sim = _fast_line(6)
    _assert_tangent_matches_finite_differences(sim, *_deflected_state(sim, seed=3))


def test_no_merging_while_a_defect_is_under_the_line() -> None:
    """A scale anywhere under the contact line switches merging off: the result is the fine
    elements' own, bit for bit."""
    wheel = WheelParams(defects=(ScaleDefect(height=1e-3, length=0.1, angle=0.03),))
    fine, merged = _fast_line(1, wheel), _fast_line(6, wheel)
    q, v, c_v = _deflected_state(fine)
    geom = fine.contact.geometry(fine.wheel_x(0.0))
    a = fine.contact.evaluate(geom, q, v, c_v)
    b = merged.contact.evaluate(geom, q, v, c_v)
    np.testing.assert_array_equal(b.forces, a.forces)
    np.testing.assert_array_equal(b.jacobian, a.jacobian)
    np.testing.assert_array_equal(b.element_force, a.element_force)
