"""Time stepping on the reduced (complex-modal) track: a first path towards the fast path.

The vehicle keeps its Newmark step; the track is the truncated set of complex modes of
:mod:`simulator.reduced_track` plus its residual flexibility. Each mode is stepped exactly for a
force that varies linearly over the step (first-order hold):

    z_{n+1} = e^{λh}·z_n + (P₀ − P₁/h)·g_n + (P₁/h)·g_{n+1},
    P₀ = (e^{λh} − 1)/λ,  P₁ = (e^{λh} − 1 − λh)/λ²,  g = φᵀ·f,

so the rail under the contact answers q_S = q*_S + G·F_S with G = Re(φ_S·diag(w·P₁/h)·φ_Sᵀ) + R_SS
(w = 2 for a conjugate pair): the same Schur complement as the full model, and the same contact,
Newton–Raphson and recording. Single wheel or several; no support gaps. Not yet compiled: it
checks the reduction's accuracy, not its speed.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from simulator.model import VEHICLE_DOFS
from simulator.newmark import NewmarkCoefficients
from simulator.params import Case
from simulator.reduced_track import ModalTrack
from simulator.results import Result, ResultRecorder
from simulator.solver import Simulation, _ContactSet, carried_forces, contact_union

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]


class ModalSimulation(Simulation):
    """A :class:`~simulator.solver.Simulation` whose track is reduced to its modes."""

    modal: ModalTrack
    cutoff_hz: float

    @classmethod
    def build_modal(cls, case: Case, cutoff_hz: float = 3000.0) -> ModalSimulation:
        if case.track.gaps:
            raise ValueError("the modal track has no support gaps: they need the full model")
        base = Simulation.build(case)
        sim = cls(case=base.case, model=base.model, wheels=base.wheels)
        sim.modal = ModalTrack.from_track(case.track, cutoff_hz)
        sim.cutoff_hz = cutoff_hz
        return sim

    def run(self, progress: Callable[[float], None] | None = None) -> Result:
        case, model, modal = self.case, self.model, self.modal
        sol = case.solver
        started = time.perf_counter()
        h = sol.dt
        nm = NewmarkCoefficients(dt=h, beta=sol.beta, gamma=sol.gamma)
        n_v = VEHICLE_DOFS * case.n_wheels
        vehicle = slice(0, n_v)
        m_v = model.mass[vehicle][:, vehicle].toarray()
        c_v = model.damping[vehicle][:, vehicle].toarray()
        k_v = model.stiffness[vehicle][:, vehicle].toarray()
        a_v_inv = np.linalg.inv(nm.a0 * m_v + nm.a1 * c_v + k_v)
        lam = modal.eigenvalues
        weight = np.where(np.abs(lam.imag) > 1e-9 * np.abs(lam), 2.0, 1.0)
        decay = np.exp(lam * h)
        p0 = (decay - 1) / lam
        p1 = (decay - 1 - lam * h) / lam**2
        hold_old, hold_new = p0 - p1 / h, p1 / h
        phi = modal.shapes  # (n_track, n_modes)
        residual = modal.residual

        q, v, a = self.initial_state()
        # the static contact forces on the track, and the modes' steady answer to them
        states = [
            w.contact.evaluate(g, q[g.dofs], v[g.dofs], nm.a1)
            for w, g in zip(self.wheels, self.geometries(0.0), strict=True)
        ]
        f_track = np.zeros(phi.shape[0])
        for state, geom in zip(states, self.geometries(0.0), strict=True):
            on_track = geom.dofs >= n_v
            f_track[geom.dofs[on_track] - n_v] += state.forces[on_track]
        g_now = phi.T @ f_track
        z = -g_now / lam
        recorder = ResultRecorder(self, int(round(sol.duration / h)))
        recorder.record(0, 0.0, q, v, a, states, force=True)
        n_steps = int(round(sol.duration / h))
        f_vehicle = model.gravity[vehicle]
        cset: _ContactSet | None = None
        for step in range(1, n_steps + 1):
            t = step * h
            rhs = f_vehicle + m_v @ (nm.a0 * q[vehicle] + nm.a2 * v[vehicle] + nm.a3 * a[vehicle])
            rhs += c_v @ (nm.a1 * q[vehicle] + nm.a4 * v[vehicle] + nm.a5 * a[vehicle])
            q_star = np.zeros(model.n_dofs)
            q_star[vehicle] = a_v_inv @ rhs
            z_pred = decay * z + hold_old * g_now
            geoms = self.geometries(t)
            key = np.concatenate([g.dofs for g in geoms])
            if cset is None or not np.array_equal(cset.key, key):
                cset = self._modal_set(key, [g.dofs for g in geoms], a_v_inv, hold_new, cset)
            track_s = cset.dofs[cset.dofs >= n_v] - n_v
            q_star[track_s + n_v] = np.real(phi[track_s] @ (weight * z_pred))
            states, forces = self._newton(geoms, cset, nm, q_star, q, v, a)
            cset.advance(forces)
            on_track = cset.dofs >= n_v
            f_new = np.zeros(phi.shape[0])
            f_new[cset.dofs[on_track] - n_v] = forces[on_track]
            g_new = phi.T @ f_new
            z = z_pred + hold_new * g_new
            q_new = q.copy()
            q_new[vehicle] = q_star[vehicle] + a_v_inv[:, cset.dofs[~on_track]] @ forces[~on_track]
            q_new[n_v:] = np.real(phi @ (weight * z)) + residual @ f_new
            v_new = nm.velocity(q_new, q, v, a)
            v_new[n_v:] = np.real(phi @ (weight * (lam * z + g_new))) + residual @ (
                (f_new - f_track) / h
            )
            a_new = nm.acceleration(q_new, q, v, a)
            q, v, a = q_new, v_new, a_new
            f_track, g_now = f_new, g_new
            recorder.record(step, t, q, v, a, states)
            if progress is not None and step % max(1, n_steps // 200) == 0:
                progress(step / n_steps)
        result = recorder.finish(wall_time=time.perf_counter() - started, steps=n_steps)
        result.metadata["track_model"] = {"modal_cutoff_hz": self.cutoff_hz, "modes": modal.n_modes}
        return result

    def _modal_set(
        self,
        key: NDArray[np.int64],
        sets: list[NDArray[np.int64]],
        a_v_inv: FloatArray,
        hold_new: ComplexArray,
        before: _ContactSet | None,
    ) -> _ContactSet:
        """The contact set S with its flexibility G from the vehicle's Newmark and the modes."""
        n_v = a_v_inv.shape[0]
        dofs, index = contact_union(sets)
        lam = self.modal.eigenvalues
        weight = np.where(np.abs(lam.imag) > 1e-9 * np.abs(lam), 2.0, 1.0)
        flexibility = np.zeros((len(dofs), len(dofs)))
        veh = np.flatnonzero(dofs < n_v)
        trk = np.flatnonzero(dofs >= n_v)
        flexibility[np.ix_(veh, veh)] = a_v_inv[np.ix_(dofs[veh], dofs[veh])]
        phi_s = self.modal.shapes[dofs[trk] - n_v]
        flexibility[np.ix_(trk, trk)] = (
            np.real((phi_s * (weight * hold_new)) @ phi_s.T)
            + (self.modal.residual[np.ix_(dofs[trk] - n_v, dofs[trk] - n_v)])
        )
        forces = carried_forces(before, dofs)
        return _ContactSet(
            key=key,
            dofs=dofs,
            index=index,
            columns=np.zeros((0, 0)),
            flexibility=flexibility,
            scale=self._scale(dofs),
            forces=forces,
        )
