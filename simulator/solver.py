"""Run one case: static equilibrium, steady rolling, then Newmark + Newton–Raphson in time."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import NDArray
from scipy.optimize import brentq

from simulator.contact import ContactState, LineContact, StepGeometry
from simulator.model import (
    CONTACT_MASS,
    ROTATION,
    VEHICLE_DOFS,
    SystemModel,
    vehicle_static_deflections,
)
from simulator.newmark import BandedCholesky, NewmarkCoefficients
from simulator.params import Case
from simulator.rail import rail_surface
from simulator.results import Result, ResultRecorder
from simulator.track import rail_shear_parameter
from simulator.wheel import WheelProfile

FloatArray = NDArray[np.float64]


class ConvergenceError(RuntimeError):
    """Newton–Raphson did not reach the tolerance in the allowed iterations."""


@dataclass
class Simulation:
    """Everything built from a case before time stepping starts."""

    case: Case
    model: SystemModel
    profile: WheelProfile
    contact: LineContact

    @classmethod
    def build(cls, case: Case) -> Simulation:
        model = SystemModel.build(case)
        profile = WheelProfile.from_params(case.wheel)
        contact = LineContact(
            case.contact,
            case.wheel,
            profile,
            model.c_h,
            model.layout.element_length,
            model.layout.rail,
            CONTACT_MASS,
            ROTATION,
            case.speed,
            rail_surface(case.track) if _rough(case) else None,
            rail_shear_parameter(case.track, model.layout.element_length),
        )
        return cls(case=case, model=model, profile=profile, contact=contact)

    def wheel_x(self, t: float) -> float:
        """Track position of the wheel centre at time t [m]."""
        return self.case.wheel_start + self.case.speed * t

    def _scale(self, dofs: NDArray[np.int64]) -> FloatArray:
        """Weights that turn DOF increments into metres (wheel rotation × R_W, rail × element)."""
        rail_rotation = np.isin(dofs, self.model.layout.rail[:, 1])
        scale = np.where(rail_rotation, self.model.layout.element_length, 1.0)
        return np.where(dofs == ROTATION, self.case.wheel.r_w, scale)

    def static_equilibrium(self, omega: float | None = None) -> FloatArray:
        """Displacements at the start position under gravity (Newton on K·q = F_g + F_c).

        The contact is evaluated for a wheel rolling at ``omega`` (default V/R_W) without
        vertical motion, the state the run starts from. The rotation DOF has no static stiffness
        and stays at 0.
        """
        model, case = self.model, self.case
        n = model.n_dofs
        keep = np.setdiff1d(np.arange(n), [ROTATION])
        k_red = model.stiffness[keep][:, keep].tocsc()
        f = model.gravity.copy()
        f[ROTATION] = 0.0
        x0 = self.wheel_x(0.0)
        geom = self.contact.geometry(x0)
        load = case.vehicle.wheel_load
        # initial guess: the track under the wheel load as a point load, Hertz approach, springs
        f_track = np.zeros(n)
        point_dofs, point_forces = self.contact.rail_point_load(x0, load)
        f_track[point_dofs] = point_forces
        track = np.setdiff1d(keep, np.arange(VEHICLE_DOFS))
        q = np.zeros(n)
        k_tt = model.stiffness[track][:, track].tocsc()
        q[track] = spla.spsolve(k_tt, f_track[track])
        w_centre = float(point_forces @ q[point_dofs]) / load
        # lowest point of the wheel over the contact line: below R_W over a flat, above on a scale
        z = w_centre + (load / model.c_h) ** (2.0 / 3.0) - self.contact.largest_gap(0.0)
        d = vehicle_static_deflections(case.vehicle)
        q[3] = z
        q[2] = z + d[2]
        q[1] = q[2] + d[1]
        q[0] = q[1] + d[0]
        position = {int(dof): i for i, dof in enumerate(keep)}
        rolling = np.zeros(len(geom.dofs))
        rolling[1] = case.speed / case.wheel.r_w if omega is None else omega
        for _ in range(self.case.solver.max_iterations):
            state = self.contact.evaluate(geom, q[geom.dofs], rolling, 0.0)
            residual = model.stiffness @ q - f
            residual[geom.dofs] -= state.forces
            s_idx = [position[int(dof)] for dof in geom.dofs if int(dof) != ROTATION]
            s_loc = [i for i, dof in enumerate(geom.dofs) if int(dof) != ROTATION]
            jac = sp.coo_matrix(
                (
                    -state.jacobian[np.ix_(s_loc, s_loc)].ravel(),
                    (np.repeat(s_idx, len(s_idx)), np.tile(s_idx, len(s_idx))),
                ),
                shape=k_red.shape,
            )
            dq = spla.spsolve((k_red + jac).tocsc(), -residual[keep])
            q[keep] += dq
            if np.max(np.abs(dq)) < self.case.solver.tolerance:
                return q
        raise ConvergenceError("static equilibrium did not converge")

    def steady_rolling_speed(self, q: FloatArray) -> float:
        """Ω at which the contact gives no moment on the wheel at rest state q [rad/s]."""
        geom = self.contact.geometry(self.wheel_x(0.0))
        q_s = q[geom.dofs]
        nominal = self.case.speed / self.case.wheel.r_w

        def moment(omega: float) -> float:
            qdot_s = np.zeros(len(geom.dofs))
            qdot_s[1] = omega
            return float(self.contact.evaluate(geom, q_s, qdot_s, 0.0).forces[1]) + (
                self.case.vehicle.drive_torque
            )

        lo, hi = 0.99 * nominal, 1.01 * nominal
        if moment(lo) * moment(hi) > 0:
            return nominal
        return float(brentq(moment, lo, hi, xtol=1e-14))

    def run(self, progress: Callable[[float], None] | None = None) -> Result:
        """Integrate from static equilibrium over the case's duration."""
        case, model = self.case, self.model
        sol = case.solver
        started = time.perf_counter()
        nm = NewmarkCoefficients(dt=sol.dt, beta=sol.beta, gamma=sol.gamma)
        a_eff = nm.effective_matrix(model.mass, model.damping, model.stiffness)
        chol = BandedCholesky(a_eff)
        n_steps = int(round(sol.duration / sol.dt))
        q = self.static_equilibrium()
        omega = self.steady_rolling_speed(q)
        q = self.static_equilibrium(omega)
        v = np.zeros(model.n_dofs)
        v[ROTATION] = omega
        a = np.zeros(model.n_dofs)
        f = model.gravity
        mass, damping = model.mass, model.damping
        recorder = ResultRecorder(self, n_steps)
        geom0 = self.contact.geometry(self.wheel_x(0.0))
        state = self.contact.evaluate(geom0, q[geom0.dofs], v[geom0.dofs], nm.a1)
        recorder.record(0, 0.0, q, v, a, state, force=True)
        report_every = max(1, n_steps // 200)
        contact_set: _ContactSet | None = None
        for step in range(1, n_steps + 1):
            t = step * sol.dt
            rhs = f + mass @ (nm.a0 * q + nm.a2 * v + nm.a3 * a)
            rhs += damping @ (nm.a1 * q + nm.a4 * v + nm.a5 * a)
            q_star = chol.solve(rhs)
            geom = self.contact.geometry(self.wheel_x(t))
            if contact_set is None or not np.array_equal(contact_set.dofs, geom.dofs):
                contact_set = _ContactSet.start(
                    geom.dofs, chol, self._scale(geom.dofs), contact_set
                )
            state = self._newton(
                geom,
                contact_set.flexibility,
                nm,
                q_star,
                q,
                v,
                a,
                contact_set.guess(),
                contact_set.scale,
            )
            contact_set.advance(state.forces)
            columns = contact_set.columns
            q_new = q_star + columns @ state.forces
            v_new = nm.velocity(q_new, q, v, a)
            a_new = nm.acceleration(q_new, q, v, a)
            q, v, a = q_new, v_new, a_new
            recorder.record(step, t, q, v, a, state)
            if progress is not None and step % report_every == 0:
                progress(step / n_steps)
        if progress is not None:
            progress(1.0)
        return recorder.finish(wall_time=time.perf_counter() - started, steps=n_steps)

    def _newton(
        self,
        geom: StepGeometry,
        flexibility: FloatArray,
        nm: NewmarkCoefficients,
        q_star: FloatArray,
        q: FloatArray,
        v: FloatArray,
        a: FloatArray,
        forces_guess: FloatArray,
        scale: FloatArray,
    ) -> ContactState:
        """Solve q_S = q*_S + G·F_S(q_S) by Newton–Raphson (eq. (17) condensed on S).

        Starts from the contact forces extrapolated from the last two steps; converged when
        the residual, in metres (rotations times R_W or the rail element length), is below the
        tolerance.
        """
        dofs = geom.dofs
        q_old, v_old, a_old = q[dofs], v[dofs], a[dofs]
        q_s = q_star[dofs] + flexibility @ forces_guess
        tol = self.case.solver.tolerance
        for _ in range(self.case.solver.max_iterations):
            qdot_s = nm.velocity(q_s, q_old, v_old, a_old)
            state = self.contact.evaluate(geom, q_s, qdot_s, nm.a1)
            residual = q_s - q_star[dofs] - flexibility @ state.forces
            if np.max(np.abs(residual) * scale) < tol:
                return state
            tangent = np.eye(len(dofs)) - flexibility @ state.jacobian
            q_s = q_s - np.linalg.solve(tangent, residual)
        raise ConvergenceError(
            f"Newton–Raphson did not converge in {self.case.solver.max_iterations} iterations "
            f"(|residual| = {np.max(np.abs(residual) * scale):.3e} m); try a smaller dt"
        )


@dataclass
class _ContactSet:
    """The DOF set S of the current rail elements: A₀⁻¹ columns, G, recent contact forces."""

    dofs: NDArray[np.int64]
    columns: FloatArray  # A₀⁻¹[:, S]
    flexibility: FloatArray  # G = A₀⁻¹[S, S]
    scale: FloatArray
    forces: FloatArray  # contact forces on S at the last step
    previous: FloatArray | None = None  # and at the step before

    @classmethod
    def start(
        cls,
        dofs: NDArray[np.int64],
        chol: BandedCholesky,
        scale: FloatArray,
        before: _ContactSet | None,
    ) -> _ContactSet:
        """A new set; the forces of the set ``before`` carry over on the DOFs both share."""
        columns = chol.inverse_columns(dofs)
        forces = np.zeros(len(dofs))
        if before is not None:
            where = {int(d): i for i, d in enumerate(before.dofs)}
            for i, d in enumerate(dofs):
                j = where.get(int(d))
                if j is not None:
                    forces[i] = before.forces[j]
        return cls(
            dofs=dofs, columns=columns, flexibility=columns[dofs], scale=scale, forces=forces
        )

    def guess(self) -> FloatArray:
        """Contact forces extrapolated linearly from the last two steps."""
        if self.previous is None:
            return self.forces
        return 2.0 * self.forces - self.previous

    def advance(self, forces: FloatArray) -> None:
        self.previous, self.forces = self.forces, forces


def _rough(case: Case) -> bool:
    """Whether the rail surface is anything but smooth."""
    return bool(case.track.dipped_welds) or case.track.roughness is not None


def simulate(case: Case, progress: Callable[[float], None] | None = None) -> Result:
    """Run ``case`` and return its :class:`~simulator.results.Result`."""
    return Simulation.build(case).run(progress)
