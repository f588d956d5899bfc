"""The fast path's simulation: its contact line, what it refuses, and the run on the modal track.

:class:`FastSimulation` is a :class:`~simulator.solver.Simulation` with the modal track
(:class:`~simulator.reduced_track.ModalTrack`): :meth:`~FastSimulation.build_fast` builds it
(the contact line of :func:`fast_contact`, refused with :class:`FastPathUnsupported` for what
:func:`refusal` names), :meth:`~FastSimulation.start` packs the compiled loop's arguments at
t = 0 into a :class:`~simulator.fast_march.MarchState`, :meth:`~FastSimulation.finish` makes
the result, :meth:`~FastSimulation.sibling` the simulation of a case that differs only in its
wheels' defects. Part of :mod:`simulator.fast` (the method is described there), which
re-exports these names.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from simulator.fast_march import FloatArray, MarchState, _fill, _fill_peaks, _PackedWheels
from simulator.model import VEHICLE_DOFS
from simulator.newmark import NewmarkCoefficients
from simulator.params import Case
from simulator.reduced_track import ModalTrack
from simulator.results import Result, ResultRecorder
from simulator.solver import Simulation, contact_union

DEFAULT_CUTOFF_HZ = 3000.0
CONTACT_ELEMENT_LENGTH = 1.0e-3
ROUND_TREAD_MERGE = 6  # 6 mm elements where the wheel is round under the line (contact.py)
CONTACT_ELEMENTS_MIN = 20
PROGRESS_CHUNKS = 100
PAD_REACH_BAYS = 15  # pads farther from every wheel carry < 10⁻⁴ of its load: recorded as 0


class FastPathUnsupported(ValueError):
    """The case uses an effect the fast path does not model (see :func:`refusal`)."""


def fast_contact(
    case: Case,
    element_length: float | None = CONTACT_ELEMENT_LENGTH,
    merge: int = ROUND_TREAD_MERGE,
) -> Case:
    """``case`` with the fast path's contact line: elements of ``element_length`` (1 mm by
    default, at least :data:`CONTACT_ELEMENTS_MIN`) instead of Simulator I's 0.1 mm, integrated
    ``merge`` at a time while the wheel is round under the whole line and the rail smooth.

    The contact patch of a 100 kN wheel is about 20 mm long, so 1 mm quadratic elements with the
    exact integral of the positive part still resolve it: on the paper's impact they move the
    peak contact force by 0.02 % and the pad forces by 0.05 % (docs/validation.md), at a tenth of
    the cost of every contact evaluation. On a round tread the penetration is Hertz's parabola
    less the rail's cubic, which 6 mm quadratic elements still follow: merging them there moves
    the paper case's contact force by at most 0.16 N and its pad forces by 0.014 N over the
    whole run (10⁻⁶ of them), and takes 30 % off its time, since a defect passes under the line
    only once a revolution. ``None`` keeps the case's own discretisation.
    """
    if element_length is None:
        return case
    contact = case.contact.model_copy(
        update={
            "element_length_max": element_length,
            "n_elements_min": CONTACT_ELEMENTS_MIN,
            "round_tread_merge": merge,
        }
    )
    return case.model_copy(update={"contact": contact})


def refusal(case: Case) -> str | None:
    """Why the fast path cannot run ``case``, or None when it can."""
    if case.track.gaps:
        return (
            "track.gaps: unilateral support gaps make the track nonlinear and the fast path's "
            "modal track cannot hold them; run this case on the full model "
            "(simulator.solver.simulate, or `scalewatch simulate` without --fast)"
        )
    return None


class FastSimulation(Simulation):
    """A :class:`~simulator.solver.Simulation` stepped by the compiled modal loop."""

    modal: ModalTrack
    cutoff_hz: float

    @classmethod
    def build_fast(
        cls,
        case: Case,
        cutoff_hz: float = DEFAULT_CUTOFF_HZ,
        cache_dir: Path | None = None,
        contact_element_length: float | None = CONTACT_ELEMENT_LENGTH,
    ) -> FastSimulation:
        """Everything for a fast run of ``case`` (its contact line as :func:`fast_contact`)."""
        reason = refusal(case)
        if reason is not None:
            raise FastPathUnsupported(reason)
        base = Simulation.build(fast_contact(case, contact_element_length))
        sim = cls(case=base.case, model=base.model, wheels=base.wheels)
        sim.modal = ModalTrack.cached(case.track, cutoff_hz, cache_dir)
        sim.cutoff_hz = cutoff_hz
        n_v = VEHICLE_DOFS * case.n_wheels
        if not np.array_equal(sim.model.layout.rail, sim.modal.layout.rail + n_v):
            raise AssertionError("the modal track's DOFs do not follow the vehicle's")
        return sim

    def sibling(self, case: Case) -> FastSimulation:
        """The fast simulation of ``case``, a case that differs from this one's only in the
        wheels' defects: the linear model and the modal track are this one's (they do not
        depend on the defects), the wheels' profiles and contact lines ``case``'s own."""
        if _without_defects(case) != _without_defects(self.case):
            raise ValueError(
                "a sibling case must differ from the simulation's case only in wheel.defects"
            )
        base = Simulation.build(case, model=self.model)
        sim = type(self)(case=base.case, model=base.model, wheels=base.wheels)
        sim.modal = self.modal
        sim.cutoff_hz = self.cutoff_hz
        return sim

    def run(
        self,
        progress: Callable[[float], None] | None = None,
        record_sleepers: Sequence[int] | None = None,
    ) -> Result:
        """Integrate from static equilibrium over the case's duration on the fast path.

        ``record_sleepers`` (numbers from 1): the only pads whose forces are computed; the
        others are recorded as 0, as are pads out of every wheel's reach (a station needs only
        its sensors' pads, and each recorded pad costs a pass over the modes).
        """
        started = time.perf_counter()
        state = self.start(record_sleepers)
        n_steps = state.n_steps
        chunks = PROGRESS_CHUNKS if progress is not None else 1
        bounds = np.linspace(0, n_steps, chunks + 1).round().astype(int)
        for lo, hi in itertools.pairwise(bounds):
            state.advance(int(lo), int(hi))
            if progress is not None:
                progress(hi / n_steps)
        return self.finish(state, time.perf_counter() - started)

    def start(self, record_sleepers: Sequence[int] | None = None) -> MarchState:
        """The compiled loop's state at t = 0 (static equilibrium, the contact set, empty
        recorders): :meth:`MarchState.advance` steps it, :meth:`finish` makes the result."""
        case, model, modal = self.case, self.model, self.modal
        sol = case.solver
        h = sol.dt
        n_steps = int(round(sol.duration / h))
        nm = NewmarkCoefficients(dt=h, beta=sol.beta, gamma=sol.gamma)
        n_w = len(self.wheels)
        n_v = VEHICLE_DOFS * n_w
        veh = slice(0, n_v)
        m_v = model.mass[veh][:, veh].toarray()
        c_v = model.damping[veh][:, veh].toarray()
        k_v = model.stiffness[veh][:, veh].toarray()
        a_inv = np.linalg.inv(nm.a0 * m_v + nm.a1 * c_v + k_v)

        lam = modal.eigenvalues
        weight = np.where(np.abs(lam.imag) > 1e-9 * np.abs(lam), 2.0, 1.0)
        decay = np.exp(lam * h)
        p0 = (decay - 1) / lam
        p1 = (decay - 1 - lam * h) / lam**2
        hold_old, hold_new = p0 - p1 / h, p1 / h
        phi = np.ascontiguousarray(modal.shapes)
        residual = np.ascontiguousarray(modal.residual)

        q, v, a = self.initial_state()
        geoms = self.geometries(0.0)
        states = [
            w.contact.evaluate(g, q[g.dofs], v[g.dofs], nm.a1)
            for w, g in zip(self.wheels, geoms, strict=True)
        ]
        f_track = np.zeros(phi.shape[0])
        for state, geom in zip(states, geoms, strict=True):
            on_track = geom.dofs >= n_v
            f_track[geom.dofs[on_track] - n_v] += state.forces[on_track]
        g_now = phi.T @ f_track
        z = -g_now / lam

        # the contact set at t = 0 (the kernel rebuilds G at its first step)
        s_dofs, index = contact_union([g.dofs for g in geoms])
        forces0 = np.zeros(len(s_dofs))
        for state, idx in zip(states, index, strict=True):
            forces0[idx] += state.forces
        le = model.layout.element_length
        max_nodes = max(int(np.ceil(2 * w.contact.half_length / le)) + 3 for w in self.wheels)
        max_sw = 2 + 2 * max_nodes
        max_s = n_w * max_sw
        s_int = np.full(2 + 2 * n_w, -1, dtype=np.int64)
        s_int[0], s_int[1] = len(s_dofs), 0
        s_dof = np.zeros(max_s, dtype=np.int64)
        s_dof[: len(s_dofs)] = s_dofs

        def padded(values: FloatArray) -> FloatArray:
            out = np.zeros(max_s)
            out[: len(values)] = values
            return out

        s_force, s_force_prev, s_force_prev2 = (padded(forces0) for _ in range(3))
        s_q, s_v, s_a = padded(q[s_dofs]), padded(v[s_dofs]), padded(a[s_dofs])

        packed = _PackedWheels(self)
        contact_flt = np.array(
            [
                case.speed,
                self.wheels[0].contact.chi,
                case.contact.penetration_velocity_max,
                case.contact.mu_x0,
                case.contact.mu_x,
                case.contact.gamma_v,
                case.contact.k_s,
            ]
        )
        reg = 0 if case.contact.friction_regularisation == "atan" else 1
        lead = self.wheels[0].contact

        # pads: k·(w_r − w_s) + c·(ẇ_r − ẇ_s) from the modes and the residual
        layout = modal.layout
        rail_w = layout.rail[layout.sleeper_node, 0]
        sl = layout.sleeper
        d_phi = phi[rail_w] - phi[sl]
        k_p, c_p = model.pad_stiffness[:, None], model.pad_damping[:, None]
        pad_z = np.ascontiguousarray(weight * (k_p + c_p * lam) * d_phi)
        pad_g = np.ascontiguousarray(weight * c_p * d_phi)
        d_res = residual[rail_w] - residual[sl]
        pad_rk = np.ascontiguousarray(k_p * d_res)
        pad_rc = np.ascontiguousarray(c_p * d_res)

        recorder = ResultRecorder(self, n_steps)
        every, pressure_every = recorder.every, recorder.pressure_every
        n_rec = n_steps // every + 1
        n_pr = n_steps // pressure_every + 1
        rec_wheel = np.zeros((n_rec, n_w, 4))
        rec_q, rec_v, rec_a = (np.zeros((n_rec, n_v)) for _ in range(3))
        rec_pad = np.zeros((n_rec, len(sl)))
        pressure = np.zeros((n_pr, lead.n_elements))
        for i, st in enumerate(states):
            rec_wheel[0, i] = (st.normal_force, st.friction_force, st.slip_speed, st.radius)
        rec_q[0], rec_v[0], rec_a[0] = q[veh], v[veh], a[veh]
        rec_pad[0] = model.pad_forces(q, v)
        pressure[0] = states[0].element_force / lead.element_length
        rec_n = np.array([1], dtype=np.int64)
        pressure_n = np.array([1], dtype=np.int64)
        peaks = np.zeros(2 * n_w + 6)
        for i, st in enumerate(states):
            peaks[2 * i] = st.normal_force
        peaks[2 * n_w] = abs(states[0].friction_force)
        peaks[2 * n_w + 1] = abs(states[0].slip_speed)
        pressure_at_peak = states[0].element_force / lead.element_length
        args: dict[str, Any] = {
            "h": h,
            "nm": np.array([nm.a0, nm.a1, nm.a2, nm.a3, nm.a4, nm.a5]),
            "tol": sol.tolerance,
            "max_iter": sol.max_iterations,
            "m_v": m_v,
            "c_v": c_v,
            "a_inv": a_inv,
            "f_v": model.gravity[veh].copy(),
            "q_v": q[veh].copy(),
            "v_v": v[veh].copy(),
            "a_v": a[veh].copy(),
            "w_int": packed.w_int,
            "w_flt": packed.w_flt,
            "xi_all": packed.xi,
            "cos_all": packed.cos_alpha,
            "tan_all": packed.tan_alpha,
            "tpos_all": packed.table_pos,
            "tab_all": packed.table,
            "slope_all": packed.slope,
            "curv_all": packed.curvature,
            "stiff_all": packed.stiffness,
            "bounds_all": packed.block_bounds,
            "elf_all": packed.element_force,
            "contact_flt": contact_flt,
            "reg": reg,
            "rail_table": np.ascontiguousarray(lead.rail_table, dtype=np.float64),
            "rail_step": float(lead.rail_step),
            "rail_le": float(le),
            "rail_phi": float(lead.rail_phi),
            "rail_nodes": np.ascontiguousarray(layout.rail),
            "weight_z": weight,
            "lam": lam,
            "decay": decay,
            "hold_old": hold_old,
            "hold_new": hold_new,
            "phi": phi,
            "residual": residual,
            "z": z,
            "g_now": g_now,
            "s_int": s_int,
            "s_dof": s_dof,
            "s_idx": np.zeros((n_w, max_sw), dtype=np.int64),
            "s_nw": np.zeros(n_w, dtype=np.int64),
            "s_flex": np.zeros((max_s, max_s)),
            "s_scale": np.ones(max_s),
            "s_force": s_force,
            "s_force_prev": s_force_prev,
            "s_force_prev2": s_force_prev2,
            "s_q": s_q,
            "s_v": s_v,
            "s_a": s_a,
            "every": every,
            "pressure_every": pressure_every,
            "pad_z": pad_z,
            "pad_g": pad_g,
            "pad_rk": pad_rk,
            "pad_rc": pad_rc,
            "sleeper_x": _recorded_sleeper_x(model.layout.sleeper_x, record_sleepers),
            "pad_reach": PAD_REACH_BAYS * case.track.l_sl,
            "rec_wheel": rec_wheel,
            "rec_q": rec_q,
            "rec_v": rec_v,
            "rec_a": rec_a,
            "rec_pad": rec_pad,
            "rec_n": rec_n,
            "pressure": pressure,
            "pressure_n": pressure_n,
            "peaks": peaks,
            "pressure_at_peak": pressure_at_peak,
            "totals": np.zeros((n_w, 4)),
            "stats": np.zeros(2, dtype=np.int64),
        }
        return MarchState(args=args, n_steps=n_steps, max_iterations=sol.max_iterations)

    def finish(self, state: MarchState, wall: float) -> Result:
        """The result of a finished march of this simulation's case (``wall``: its time)."""
        if state.step != state.n_steps:
            raise ValueError(f"the march is at step {state.step} of {state.n_steps}")
        arg = state.args
        h, every, n_steps = arg["h"], arg["every"], state.n_steps
        rec_n, pressure_n = int(arg["rec_n"][0]), int(arg["pressure_n"][0])
        recorder = ResultRecorder(self, n_steps)
        _fill(
            recorder,
            self,
            arg["rec_wheel"],
            arg["rec_q"],
            arg["rec_v"],
            arg["rec_a"],
            arg["rec_pad"],
            rec_n,
            every,
            h,
        )
        recorder.pressure = arg["pressure"][:pressure_n].astype(np.float32)
        recorder.pressure_time = np.arange(pressure_n) * arg["pressure_every"] * h
        recorder.n_pr = pressure_n
        recorder.pressure_at_peak = arg["pressure_at_peak"]
        _fill_peaks(recorder, self, arg["peaks"], arg["rec_pad"], rec_n, every, h)
        result = recorder.finish(wall_time=wall, steps=n_steps)
        result.metadata["track_model"] = {
            "path": "fast",
            "modal_cutoff_hz": self.cutoff_hz,
            "modes": self.modal.n_modes,
        }
        stats = arg["stats"]
        result.metadata["newton_iterations_per_step"] = float(stats[0]) / max(n_steps, 1)
        result.metadata["contact_set_changes"] = int(stats[1])
        return result


def _recorded_sleeper_x(sleeper_x: FloatArray, record: Sequence[int] | None) -> FloatArray:
    """The sleepers' positions for the kernel's reach test, a pad left out placed out of reach."""
    x = np.array(sleeper_x, dtype=np.float64)
    if record is not None:
        keep = np.zeros(len(x), dtype=bool)
        keep[np.asarray(record, dtype=np.int64) - 1] = True
        x[~keep] = 1e30
    return np.ascontiguousarray(x)


def _without_defects(case: Case) -> Any:
    """The case's parameters with every wheel's defects left out."""

    def strip(node: Any) -> Any:
        if isinstance(node, dict):
            return {k: strip(v) for k, v in node.items() if k != "defects"}
        if isinstance(node, list):
            return [strip(v) for v in node]
        return node

    return strip(case.model_dump(mode="json"))
