"""Run one case: static equilibrium, steady rolling, then Newmark + Newton–Raphson in time.

One wheel or several on the same rail (docs/model.md, "Several wheels"): each wheel has its own
line contact on its own DOF set S_i; every step solves one Newton–Raphson on the union
S = S_1 ∪ … ∪ S_n, where the wheels are coupled through G = A₀⁻¹[S, S] (the track).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import NDArray
from scipy.optimize import brentq

from simulator.contact import ContactState, LineContact, StepGeometry, contact_half_length
from simulator.contact_laws import contact_profile, needs_halfspace_fit
from simulator.model import (
    CONTACT_MASS,
    ROTATION,
    VEHICLE_DOFS,
    SystemModel,
    vehicle_static_deflections,
    wheel_dofs,
    wheel_hertz_constant,
)
from simulator.newmark import BandedCholesky, NewmarkCoefficients
from simulator.params import Case, WheelSpec
from simulator.rail import rail_surface
from simulator.results import Result, ResultRecorder
from simulator.track import rail_shear_parameter
from simulator.wheel import WheelProfile

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
MAX_HALVINGS = 8
"""Newton–Raphson: times a step that does not lower the residual is halved before the next one."""


class ConvergenceError(RuntimeError):
    """Newton–Raphson did not reach the tolerance in the allowed iterations."""


@dataclass(frozen=True)
class Wheel:
    """One wheel of the run: its parameters, global DOFs, profile and line contact."""

    spec: WheelSpec
    dofs: IntArray  # car body, bogie, wheelset, contact mass, rotation
    profile: WheelProfile
    contact: LineContact
    c_h: float

    @property
    def rotation(self) -> int:
        return int(self.dofs[ROTATION])

    @property
    def nominal_omega(self) -> float:
        """Ω of nominal rolling, V/R_W [rad/s]."""
        return self.contact.speed / self.spec.wheel.r_w


@dataclass
class Simulation:
    """Everything built from a case before time stepping starts."""

    case: Case
    model: SystemModel
    wheels: tuple[Wheel, ...]

    @classmethod
    def build(cls, case: Case, model: SystemModel | None = None) -> Simulation:
        """Everything for a run of ``case``; ``model``: its linear model, when already built
        for a case that differs from this one only in the wheels' defects (the model does not
        depend on them)."""
        model = SystemModel.build(case) if model is None else model
        surface = rail_surface(case.track) if _rough(case) else None
        shear = rail_shear_parameter(case.track, model.layout.element_length)
        wheels = []
        for i, spec in enumerate(case.wheels):
            dofs = wheel_dofs(i)
            profile = contact_profile(
                case.contact,
                case.track,
                spec.wheel,
                model.c_h_wheels[i],
                contact_half_length(case.contact, spec.wheel),
            )
            contact = LineContact(
                case.contact,
                spec.wheel,
                profile,
                model.c_h_wheels[i],
                model.layout.element_length,
                model.layout.rail,
                int(dofs[CONTACT_MASS]),
                int(dofs[ROTATION]),
                case.speed,
                surface,
                shear,
            )
            wheels.append(Wheel(spec, dofs, profile, contact, model.c_h_wheels[i]))
        return cls(case=case, model=model, wheels=tuple(wheels))

    @property
    def contact(self) -> LineContact:
        """The leading wheel's line contact."""
        return self.wheels[0].contact

    @property
    def profile(self) -> WheelProfile:
        """The leading wheel's profile."""
        return self.wheels[0].profile

    @property
    def rotation_dofs(self) -> IntArray:
        return np.array([w.rotation for w in self.wheels], dtype=np.int64)

    def wheel_x(self, t: float, wheel: int = 0) -> float:
        """Track position of the centre of wheel ``wheel`` (0: the leading one) at time t [m]."""
        return self.case.wheel_start - self.wheels[wheel].spec.offset + self.case.speed * t

    def geometries(self, t: float) -> list[StepGeometry]:
        """Where every wheel's contact line is at time t."""
        return [w.contact.geometry(self.wheel_x(t, i)) for i, w in enumerate(self.wheels)]

    def _scale(self, dofs: IntArray) -> FloatArray:
        """Weights that turn DOF increments into metres (wheel rotation × R_W, rail × element)."""
        rail_rotation = np.isin(dofs, self.model.layout.rail[:, 1])
        scale = np.where(rail_rotation, self.model.layout.element_length, 1.0)
        for w in self.wheels:
            scale = np.where(dofs == w.rotation, w.spec.wheel.r_w, scale)
        return scale

    def _omegas(self, omega: float | Sequence[float] | FloatArray | None) -> FloatArray:
        """Ω of every wheel: ``omega`` (one for all, or one each) or each wheel's V/R_W."""
        if omega is None:
            return np.array([w.nominal_omega for w in self.wheels])
        return np.broadcast_to(np.asarray(omega, dtype=np.float64), (len(self.wheels),)).copy()

    def _initial_guess(self) -> FloatArray:
        """Track under every wheel's load as a point load, Hertz approach, vehicle springs."""
        model = self.model
        n = model.n_dofs
        f_track = np.zeros(n)
        loads = []
        for i, w in enumerate(self.wheels):
            load = w.spec.vehicle.wheel_load
            point_dofs, point_forces = w.contact.rail_point_load(self.wheel_x(0.0, i), load)
            f_track[point_dofs] += point_forces
            loads.append((load, point_dofs, point_forces))
        track = np.arange(VEHICLE_DOFS * len(self.wheels), n)
        q = np.zeros(n)
        k_tt = model.stiffness[track][:, track].tocsc()
        q[track] = spla.spsolve(k_tt, f_track[track])
        for i, (w, (load, point_dofs, point_forces)) in enumerate(
            zip(self.wheels, loads, strict=True)
        ):
            w_centre = float(point_forces @ q[point_dofs]) / load
            # lowest point of the wheel over the contact line: below R_W over a flat, above on
            # a scale, and where the rail surface is not smooth, below or above its depression
            # under this wheel (its own position: each wheel meets its own stretch of rail)
            z = (
                w_centre
                + (load / w.c_h) ** (2.0 / 3.0)
                - w.contact.largest_gap(0.0, self.wheel_x(0.0, i))
            )
            d = vehicle_static_deflections(w.spec.vehicle)
            base = w.dofs
            q[base[3]] = z
            q[base[2]] = z + d[2]
            q[base[1]] = q[base[2]] + d[1]
            q[base[0]] = q[base[1]] + d[0]
        return q

    def static_equilibrium(
        self, omega: float | Sequence[float] | FloatArray | None = None
    ) -> FloatArray:
        """Displacements at the start position under gravity (Newton on K·q = F_g + F_c).

        The contacts are evaluated for wheels rolling at ``omega`` (one value for all wheels or
        one per wheel; default V/R_W) without vertical motion, the state the run starts from.
        The Newton tangent holds every wheel's contact tangent. The rotation DOFs have no
        static stiffness and stay at 0.
        """
        model = self.model
        n = model.n_dofs
        rotations = self.rotation_dofs
        keep = np.setdiff1d(np.arange(n), rotations)
        k_red = model.stiffness[keep][:, keep].tocsc()
        f = model.gravity.copy()
        f[rotations] = 0.0
        geoms = self.geometries(0.0)
        q = self._initial_guess()
        position = {int(dof): i for i, dof in enumerate(keep)}
        rolling = []
        for geom, om in zip(geoms, self._omegas(omega), strict=True):
            r = np.zeros(len(geom.dofs))
            r[1] = om
            rolling.append(r)
        for _ in range(self.case.solver.max_iterations):
            residual = model.stiffness @ q - f
            rows: list[IntArray] = []
            cols: list[IntArray] = []
            vals: list[FloatArray] = []
            for w, geom, r in zip(self.wheels, geoms, rolling, strict=True):
                state = w.contact.evaluate(geom, q[geom.dofs], r, 0.0)
                residual[geom.dofs] -= state.forces
                s_loc = [i for i, dof in enumerate(geom.dofs) if int(dof) != w.rotation]
                s_idx = np.array([position[int(geom.dofs[i])] for i in s_loc], dtype=np.int64)
                rows.append(np.repeat(s_idx, len(s_idx)))
                cols.append(np.tile(s_idx, len(s_idx)))
                vals.append(-state.jacobian[np.ix_(s_loc, s_loc)].ravel())
            gaps = model.gaps
            if gaps is not None:
                g_forces, g_jac = gaps.evaluate(q[gaps.dofs], np.zeros(len(gaps.dofs)), 0.0)
                residual[gaps.dofs] -= g_forces
                g_idx = np.array([position[int(d)] for d in gaps.dofs], dtype=np.int64)
                rows.append(np.repeat(g_idx, len(g_idx)))
                cols.append(np.tile(g_idx, len(g_idx)))
                vals.append(-g_jac.ravel())
            jac = sp.coo_matrix(
                (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                shape=k_red.shape,
            )
            dq = spla.spsolve((k_red + jac).tocsc(), -residual[keep])
            q[keep] += dq
            if np.max(np.abs(dq)) < self.case.solver.tolerance:
                return q
        raise ConvergenceError("static equilibrium did not converge")

    def steady_rolling_speed(self, q: FloatArray, wheel: int = 0) -> float:
        """Ω at which the contact gives no moment on wheel ``wheel`` at rest state q [rad/s]."""
        w = self.wheels[wheel]
        geom = w.contact.geometry(self.wheel_x(0.0, wheel))
        q_s = q[geom.dofs]
        nominal = w.nominal_omega

        def moment(omega: float) -> float:
            qdot_s = np.zeros(len(geom.dofs))
            qdot_s[1] = omega
            return float(w.contact.evaluate(geom, q_s, qdot_s, 0.0).forces[1]) + (
                w.spec.vehicle.drive_torque
            )

        lo, hi = 0.99 * nominal, 1.01 * nominal
        if moment(lo) * moment(hi) > 0:
            return nominal
        return float(brentq(moment, lo, hi, xtol=1e-14))

    def steady_rolling_speeds(self, q: FloatArray) -> FloatArray:
        """Ω of steady rolling of every wheel at rest state q [rad/s]."""
        return np.array([self.steady_rolling_speed(q, i) for i in range(len(self.wheels))])

    def initial_state(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Displacements, velocities and accelerations at t = 0: at rest under gravity, every
        wheel rolling steadily (the static state solved for that rolling)."""
        q = self.static_equilibrium()
        omegas = self.steady_rolling_speeds(q)
        q = self.static_equilibrium(omegas)
        v = np.zeros(self.model.n_dofs)
        v[self.rotation_dofs] = omegas
        return q, v, np.zeros(self.model.n_dofs)

    def run(self, progress: Callable[[float], None] | None = None) -> Result:
        """Integrate from static equilibrium over the case's duration."""
        case, model = self.case, self.model
        sol = case.solver
        started = time.perf_counter()
        nm = NewmarkCoefficients(dt=sol.dt, beta=sol.beta, gamma=sol.gamma)
        a_eff = nm.effective_matrix(model.mass, model.damping, model.stiffness)
        chol = BandedCholesky(a_eff)
        n_steps = int(round(sol.duration / sol.dt))
        q, v, a = self.initial_state()
        f = model.gravity
        mass, damping = model.mass, model.damping
        recorder = ResultRecorder(self, n_steps)
        states = [
            w.contact.evaluate(g, q[g.dofs], v[g.dofs], nm.a1)
            for w, g in zip(self.wheels, self.geometries(0.0), strict=True)
        ]
        recorder.record(0, 0.0, q, v, a, states, force=True)
        report_every = max(1, n_steps // 200)
        contact_set: _ContactSet | None = None
        for step in range(1, n_steps + 1):
            t = step * sol.dt
            rhs = f + mass @ (nm.a0 * q + nm.a2 * v + nm.a3 * a)
            rhs += damping @ (nm.a1 * q + nm.a4 * v + nm.a5 * a)
            q_star = chol.solve(rhs)
            geoms = self.geometries(t)
            key = geoms[0].dofs if len(geoms) == 1 else np.concatenate([g.dofs for g in geoms])
            if contact_set is None or not np.array_equal(contact_set.key, key):
                contact_set = _ContactSet.start(
                    key,
                    [g.dofs for g in geoms],
                    chol,
                    self._scale,
                    contact_set,
                    None if model.gaps is None else model.gaps.dofs,
                )
            states, forces = self._newton(geoms, contact_set, nm, q_star, q, v, a)
            contact_set.advance(forces)
            q_new = q_star + contact_set.columns @ forces
            v_new = nm.velocity(q_new, q, v, a)
            a_new = nm.acceleration(q_new, q, v, a)
            q, v, a = q_new, v_new, a_new
            recorder.record(step, t, q, v, a, states)
            if progress is not None and step % report_every == 0:
                progress(step / n_steps)
        if progress is not None:
            progress(1.0)
        return recorder.finish(wall_time=time.perf_counter() - started, steps=n_steps)

    def _newton(
        self,
        geoms: Sequence[StepGeometry],
        cset: _ContactSet,
        nm: NewmarkCoefficients,
        q_star: FloatArray,
        q: FloatArray,
        v: FloatArray,
        a: FloatArray,
    ) -> tuple[list[ContactState], FloatArray]:
        """Solve q_S = q*_S + G·F_S(q_S) by Newton–Raphson (eq. (17) condensed on S).

        S is the union of the wheels' contact sets and the gapped support links' DOFs; F_S and
        its tangent sum every wheel's contact and every gapped link. Starts from the forces
        extrapolated from the last two steps; converged when the residual, in metres (rotations
        times R_W or the rail element length), is below the tolerance. Returns each wheel's
        contact state and the forces on S.
        """
        dofs, flexibility, scale = cset.dofs, cset.flexibility, cset.scale
        q_old, v_old, a_old = q[dofs], v[dofs], a[dofs]
        q_s = q_star[dofs] + flexibility @ cset.guess()
        tol = self.case.solver.tolerance
        last: tuple[FloatArray, float] | None = None  # the last full step's start and residual
        step: FloatArray = np.zeros(len(dofs))
        halvings = 0
        for _ in range(self.case.solver.max_iterations):
            qdot_s = nm.velocity(q_s, q_old, v_old, a_old)
            states = [
                w.contact.evaluate(geom, q_s[idx], qdot_s[idx], nm.a1)
                for w, geom, idx in zip(self.wheels, geoms, cset.index, strict=True)
            ]
            forces = cset.gather_forces(states)
            gaps, gi = self.model.gaps, cset.gap_index
            if gaps is not None and gi is not None:
                g_forces, g_jac = gaps.evaluate(q_s[gi], qdot_s[gi], nm.a1)
                forces[gi] += g_forces
            residual = q_s - q_star[dofs] - flexibility @ forces
            norm = float(np.max(np.abs(residual) * scale))
            if norm < tol:
                return states, forces
            if last is not None and norm >= last[1] and halvings < MAX_HALVINGS:
                # no decrease: back along the last step (backtracking; a piecewise-linear
                # law, a gap closing or the half-space's table, can make full steps cycle)
                step *= 0.5
                halvings += 1
                q_s = last[0] - step
                continue
            halvings = 0
            jacobian = cset.gather_jacobian(states)
            if gaps is not None and gi is not None:
                jacobian[np.ix_(gi, gi)] += g_jac
            tangent = np.eye(len(dofs)) - flexibility @ jacobian
            step = np.asarray(np.linalg.solve(tangent, residual), dtype=np.float64)
            last = (q_s, norm)
            q_s = q_s - step
        raise ConvergenceError(
            f"Newton–Raphson did not converge in {self.case.solver.max_iterations} iterations "
            f"(|residual| = {np.max(np.abs(residual) * scale):.3e} m); try a smaller dt"
        )


def contact_union(sets: Sequence[IntArray]) -> tuple[IntArray, tuple[IntArray, ...]]:
    """The union of the wheels' DOF sets, unique and in order of first appearance, and for
    each set the positions of its DOFs in the union (rail DOFs two wheels share appear once)."""
    position: dict[int, int] = {}
    for dofs in sets:
        for d in dofs:
            position.setdefault(int(d), len(position))
    union = np.fromiter(position, dtype=np.int64, count=len(position))
    index = tuple(np.array([position[int(d)] for d in dofs], dtype=np.int64) for dofs in sets)
    return union, index


def carried_forces(before: _ContactSet | None, dofs: IntArray) -> FloatArray:
    """The last forces of the set ``before`` on the DOFs it shares with ``dofs``, else zero."""
    forces = np.zeros(len(dofs))
    if before is not None:
        where = {int(d): i for i, d in enumerate(before.dofs)}
        for i, d in enumerate(dofs):
            j = where.get(int(d))
            if j is not None:
                forces[i] = before.forces[j]
    return forces


@dataclass
class _ContactSet:
    """The DOF set S (union over the wheels): A₀⁻¹ columns, G, recent contact forces."""

    key: IntArray  # the wheels' DOF sets one after the other: S changes when this does
    dofs: IntArray  # S, each DOF once
    index: tuple[IntArray, ...]  # per wheel: positions of its DOFs in S
    columns: FloatArray  # A₀⁻¹[:, S]
    flexibility: FloatArray  # G = A₀⁻¹[S, S]
    scale: FloatArray
    forces: FloatArray  # contact forces on S at the last step
    previous: FloatArray | None = None  # and at the step before
    gap_index: IntArray | None = None  # positions of the gapped links' DOFs in S

    @classmethod
    def start(
        cls,
        key: IntArray,
        sets: Sequence[IntArray],
        chol: BandedCholesky,
        scale: Callable[[IntArray], FloatArray],
        before: _ContactSet | None,
        gap_dofs: IntArray | None = None,
    ) -> _ContactSet:
        """A new set; the forces of the set ``before`` carry over on the DOFs both share.

        ``gap_dofs``: the gapped support links' DOFs, in S at every step (after the wheels').
        """
        gap_index = None
        if gap_dofs is None:
            dofs, index = contact_union(sets)
        else:
            dofs, every = contact_union([*sets, gap_dofs])
            index, gap_index = every[:-1], every[-1]
        columns = chol.inverse_columns(dofs)
        forces = carried_forces(before, dofs)
        return cls(
            key=key,
            dofs=dofs,
            index=index,
            columns=columns,
            flexibility=columns[dofs],
            scale=scale(dofs),
            forces=forces,
            gap_index=gap_index,
        )

    def gather_forces(self, states: Sequence[ContactState]) -> FloatArray:
        """Σ over the wheels of their contact forces, scattered into S (a new array)."""
        if len(states) == 1 and self.gap_index is None:
            return states[0].forces
        out = np.zeros(len(self.dofs))
        for state, idx in zip(states, self.index, strict=True):
            out[idx] += state.forces
        return out

    def gather_jacobian(self, states: Sequence[ContactState]) -> FloatArray:
        """Σ over the wheels of their contact tangents, scattered into S × S (a new array)."""
        if len(states) == 1 and self.gap_index is None:
            return states[0].jacobian
        out = np.zeros((len(self.dofs), len(self.dofs)))
        for state, idx in zip(states, self.index, strict=True):
            out[np.ix_(idx, idx)] += state.jacobian
        return out

    def guess(self) -> FloatArray:
        """Contact forces extrapolated linearly from the last two steps."""
        if self.previous is None:
            return self.forces
        return 2.0 * self.forces - self.previous

    def advance(self, forces: FloatArray) -> None:
        self.previous, self.forces = self.forces, forces


def prepare_contacts(case: Case) -> int:
    """Make every wheel's contact profile of ``case`` once, so that the half-space fits
    (:func:`simulator.contact_laws.cached_fit`, kept on disk) are there before the runs that
    need them: a library build fits each defect geometry once, in parallel, instead of in
    every process that runs it. Returns how many wheels need a fit (0 for round wheels and the
    ``line`` and ``trajectory`` laws, which need none)."""
    fitted = 0
    for spec in case.wheels:
        if not needs_halfspace_fit(case.contact, spec.wheel):
            continue
        contact_profile(
            case.contact,
            case.track,
            spec.wheel,
            wheel_hertz_constant(case, spec.wheel),
            contact_half_length(case.contact, spec.wheel),
        )
        fitted += 1
    return fitted


def _rough(case: Case) -> bool:
    """Whether the rail surface is anything but smooth."""
    track = case.track
    return bool(track.dipped_welds) or track.roughness is not None or track.rail_bending is not None


def simulate(case: Case, progress: Callable[[float], None] | None = None) -> Result:
    """Run ``case`` and return its :class:`~simulator.results.Result`."""
    return Simulation.build(case).run(progress)
