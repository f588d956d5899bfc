"""Newmark (β = 1/4, γ = 1/2): energy conservation of the undamped system, oscillator accuracy."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse.linalg as spla

from simulator.model import SystemModel
from simulator.newmark import BandedCholesky, NewmarkCoefficients
from simulator.params import Case, SolverParams, TrackParams


def _integrate_linear(mass, damping, stiffness, q, v, dt, steps):
    nm = NewmarkCoefficients(dt=dt)
    chol = BandedCholesky(nm.effective_matrix(mass, damping, stiffness))
    a = spla.spsolve(mass.tocsc(), -(stiffness @ q) - damping @ v)
    for _ in range(steps):
        rhs = mass @ (nm.a0 * q + nm.a2 * v + nm.a3 * a) + damping @ (
            nm.a1 * q + nm.a4 * v + nm.a5 * a
        )
        q_new = chol.solve(rhs)
        v, a, q = nm.velocity(q_new, q, v, a), nm.acceleration(q_new, q, v, a), q_new
        yield q, v


def test_undamped_vehicle_and_track_conserve_energy() -> None:
    case = Case(
        track=TrackParams(n_sleepers=24), wheel_start=6.0, solver=SolverParams(duration=0.01)
    )
    model = SystemModel.build(case)
    mass, stiffness = model.mass, model.stiffness
    damping = 0.0 * model.damping
    # released from the static deflection under a point load on the rail and a stretched vehicle
    f = np.zeros(model.n_dofs)
    node = model.layout.sleeper_node[12] + 5
    f[model.layout.rail[node, 0]] = 1e5
    track = np.arange(5, model.n_dofs)
    q = np.zeros(model.n_dofs)
    q[track] = spla.spsolve(stiffness[track][:, track].tocsc(), f[track])
    q[:4] = [3e-3, 2e-3, 1e-4, 0.0]
    v = np.zeros(model.n_dofs)
    v[4] = 20.0  # a spinning wheel keeps its kinetic energy

    def energy(q: np.ndarray, v: np.ndarray) -> float:
        return 0.5 * v @ (mass @ v) + 0.5 * q @ (stiffness @ q)

    e0 = energy(q, v)
    worst = 0.0
    for q_n, v_n in _integrate_linear(mass, damping, stiffness, q, v, 5e-6, 10_000):
        worst = max(worst, abs(energy(q_n, v_n) - e0) / e0)
    assert worst < 1e-6


def test_oscillator_keeps_amplitude_and_has_the_known_period_error() -> None:
    import scipy.sparse as sp

    omega, dt = 2 * np.pi * 50.0, 1e-4
    mass = sp.csr_matrix([[1.0]])
    stiffness = sp.csr_matrix([[omega**2]])
    damping = sp.csr_matrix([[0.0]])
    qs = [
        q[0]
        for q, _ in _integrate_linear(
            mass, damping, stiffness, np.array([1.0]), np.array([0.0]), dt, 2000
        )
    ]
    qs = np.array([1.0, *qs])
    # trapezoidal rule: no amplitude decay, period elongation ΔT/T = (ωΔt)²/12
    assert np.abs(qs).max() == pytest.approx(1.0, rel=1e-3)
    omega_num = 2 / dt * np.arctan(omega * dt / 2)
    t = np.arange(len(qs)) * dt
    np.testing.assert_allclose(qs, np.cos(omega_num * t), atol=1e-9)
