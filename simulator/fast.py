"""The fast path: a compiled time loop on the reduced (complex-modal) track.

The same model as :mod:`simulator.solver` (vehicle chains, line contacts, Newmark on the vehicle,
Newton–Raphson on the contact set S), with the track replaced by its complex modes up to a
cut-off (default 3 kHz) plus the static residual of the others (:mod:`simulator.reduced_track`).
Each mode is stepped exactly for a force that varies linearly over the step (first-order hold),
so the rail under the contacts answers q_S = q*_S + G·F_S with G = Re(φ_S·diag(w·P₁/h)·φ_Sᵀ) +
R_SS: the full model's Schur complement, on a few hundred modes instead of the whole track. The
whole time loop — vehicle predictor, modal predictor, contact set, Newton, update, recording —
runs in one numba function (:mod:`simulator._fast_kernel`); the track's state is never
reconstructed except where it is recorded (the pads, at the output rate).

What the fast path supports and what it refuses (``refusal``):

* supported: one wheel or many, shared bogie frames, scales and flats (any profile), rail
  roughness, dipped welds, initial rail bending, sleeper-to-sleeper support stiffness (voided
  sleepers), Timoshenko rail, rail axial force (all of these live in the track's matrices or the
  rail surface, which the modes and the contact see as the full model does);
* refused: unilateral support gaps (``track.gaps``): a gap makes the track itself nonlinear, so
  it has no modes; such cases run on the full model (:func:`simulator.solver.simulate`).

Differences from the full model, by design: the peak pad force is taken from the pad forces at
the output rate (refined by a parabola through the highest sample and its neighbours) rather than
from every step; the velocity and acceleration of a rail DOF entering S at the far end of a
contact line come from the modes (no force acts there). ``benchmarks/bench_simulator.py`` and
``tests/test_fast_path.py`` measure the agreement with the full model.
"""

from __future__ import annotations

import inspect
import itertools
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from simulator import _fast_kernel as kernel
from simulator.contact import ContactWindowError
from simulator.model import ROTATION, VEHICLE_DOFS
from simulator.newmark import NewmarkCoefficients
from simulator.params import Case
from simulator.reduced_track import ModalTrack
from simulator.results import Result, ResultRecorder
from simulator.solver import ConvergenceError, Simulation, contact_union
from simulator.wheel import WheelProfile

FloatArray = NDArray[np.float64]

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


_MARCH_ARGS = tuple(inspect.signature(kernel.march.py_func).parameters)[2:]
"""The compiled loop's arguments after (step0, step1), in order."""

MARCH_STATE = (
    "q_v",
    "v_v",
    "a_v",
    "elf_all",
    "z",
    "g_now",
    "s_int",
    "s_dof",
    "s_idx",
    "s_nw",
    "s_flex",
    "s_scale",
    "s_force",
    "s_force_prev",
    "s_force_prev2",
    "s_q",
    "s_v",
    "s_a",
    "rec_wheel",
    "rec_q",
    "rec_v",
    "rec_a",
    "rec_pad",
    "rec_n",
    "pressure",
    "pressure_n",
    "peaks",
    "pressure_at_peak",
    "totals",
    "stats",
)
"""The arguments the compiled loop writes: everything that lives across its steps (vehicle
state, modal coordinates and their force, the contact set S and its history, the recorders,
the peaks, the counters). A copy of them at a step is the complete state of the run there."""

PROFILE_ARGS = ("tab_all", "slope_all", "curv_all", "stiff_all", "bounds_all")
"""The arguments that hold the wheels' profiles (the only inputs a fork replaces)."""

LINE_ARGS = ("w_int", "w_flt", "xi_all", "cos_all", "tan_all", "tpos_all")
"""The wheels' contact lines: a fork needs them the same (siblings of one contact line)."""


@dataclass
class MarchState:
    """The compiled loop's arguments at step ``step`` of ``n_steps``: :meth:`advance` steps
    them; :meth:`fork` copies the state, :meth:`with_profiles` puts another wheel's profile
    in (the shared prefix of :func:`simulate_family`)."""

    args: dict[str, Any]
    n_steps: int
    max_iterations: int
    step: int = 0

    def advance(self, lo: int, hi: int) -> None:
        """Steps lo+1 … hi (``lo`` must be the current step)."""
        if lo != self.step or not lo <= hi <= self.n_steps:
            raise ValueError(f"cannot step {lo} → {hi}: the march is at step {self.step}")
        status = kernel.march(lo, hi, *(self.args[name] for name in _MARCH_ARGS))
        if status == kernel.WINDOW_END:
            raise ContactWindowError(
                "a contact reached the end of its contact line or of the modelled rail: "
                "lengthen contact.contact_length or add sleepers"
            )
        if status == kernel.NO_CONVERGENCE:
            raise ConvergenceError(
                f"Newton–Raphson did not converge in {self.max_iterations} iterations "
                f"before t = {hi * self.args['h']:.6f} s; try a smaller dt"
            )
        self.step = hi

    def fork(self) -> MarchState:
        """A copy whose stepping leaves this one as it is (the written arrays copied)."""
        args = dict(self.args)
        for name in MARCH_STATE:
            args[name] = self.args[name].copy()
        return replace(self, args=args)

    def with_profiles(self, sim: FastSimulation) -> MarchState:
        """This state with ``sim``'s wheel profiles (its contact lines must be this state's)."""
        packed = _PackedWheels(sim)
        line = dict(
            zip(
                LINE_ARGS,
                (
                    packed.w_int,
                    packed.w_flt,
                    packed.xi,
                    packed.cos_alpha,
                    packed.tan_alpha,
                    packed.table_pos,
                ),
                strict=True,
            )
        )
        for name, value in line.items():
            if not np.array_equal(value, self.args[name]):
                raise ValueError(f"{name}: the wheels' contact lines differ from the fork's")
        args = dict(self.args)
        args.update(
            tab_all=packed.table,
            slope_all=packed.slope,
            curv_all=packed.curvature,
            stiff_all=packed.stiffness,
            bounds_all=packed.block_bounds,
        )
        return replace(self, args=args)


class _PackedWheels:
    """Every wheel's contact-line arrays, concatenated, with their offsets (for the kernel)."""

    def __init__(self, sim: Simulation) -> None:
        parts: dict[str, list[FloatArray]] = {
            k: []
            for k in (
                "xi",
                "cos_alpha",
                "tan_alpha",
                "table_pos",
                "table",
                "slope",
                "curvature",
                "stiffness",
                "block_bounds",
            )
        }
        n_w = len(sim.wheels)
        self.w_int = np.zeros((n_w, 12), dtype=np.int64)
        self.w_flt = np.zeros((n_w, 5))
        offsets = {"pts": 0, "tab": 0, "bm": 0, "el": 0}
        for i, w in enumerate(sim.wheels):
            c, prof = w.contact, w.profile
            n_pts, n_tab, n_bm = len(c.xi), len(prof.table), len(prof.block_bounds)
            o = offsets
            self.w_int[i] = (
                w.dofs[3],
                w.dofs[ROTATION],
                o["pts"],
                o["pts"] + n_pts,
                o["tab"],
                o["tab"] + n_tab,
                o["bm"],
                o["bm"] + n_bm,
                prof.block,
                o["el"],
                o["el"] + c.n_elements,
                c.params.round_tread_merge,
            )
            self.w_flt[i] = (sim.wheel_x(0.0, i), w.spec.wheel.r_w, c.k_l, c.element_length, c.roll)
            o["pts"] += n_pts
            o["tab"] += n_tab
            o["bm"] += n_bm
            o["el"] += c.n_elements
            parts["xi"].append(c.xi)
            parts["cos_alpha"].append(c.cos_alpha)
            parts["tan_alpha"].append(c.tan_alpha)
            parts["table_pos"].append(c._table_pos)
            parts["table"].append(prof.table)
            parts["slope"].append(prof.slope_table)
            parts["curvature"].append(prof.curvature_table)
            parts["stiffness"].append(prof.stiffness_table)
            parts["block_bounds"].append(prof.block_bounds)
        joined = {
            k: np.ascontiguousarray(np.concatenate(v, axis=0), dtype=np.float64)
            for k, v in parts.items()
        }
        self.xi = joined["xi"]
        self.cos_alpha = joined["cos_alpha"]
        self.tan_alpha = joined["tan_alpha"]
        self.table_pos = joined["table_pos"]
        self.table = joined["table"]
        self.slope = joined["slope"]
        self.curvature = joined["curvature"]
        self.stiffness = joined["stiffness"]
        self.block_bounds = joined["block_bounds"]
        self.element_force = np.zeros(offsets["el"])


def _fill(
    rec: ResultRecorder,
    sim: Simulation,
    wheel: FloatArray,
    q: FloatArray,
    v: FloatArray,
    a: FloatArray,
    pads: FloatArray,
    n: int,
    every: int,
    h: float,
) -> None:
    """Put the kernel's samples into the recorder's arrays (the full model's channels)."""
    wheel, q, v, a, pads = wheel[:n], q[:n], v[:n], a[:n], pads[:n]
    n_w = len(sim.wheels)
    mass = np.array([w.dofs[:4] for w in sim.wheels])
    rot = np.array([w.rotation for w in sim.wheels])
    radius = wheel[:, :, 3].copy()
    for i, w in enumerate(sim.wheels):
        lost = radius[:, i] < 0
        if lost.any():
            dev, _ = w.profile.deviation(q[lost, rot[i]])
            radius[lost, i] = w.spec.wheel.r_w + dev
    t = np.arange(n) * every * h
    sc = rec.scalars
    sc["time"] = t
    sc["wheel_x"] = np.array([sim.wheel_x(float(x)) for x in t])
    sc["normal_force"] = wheel[:, 0, 0].copy()
    sc["friction_force"] = wheel[:, 0, 1].copy()
    sc["slip_speed"] = wheel[:, 0, 2].copy()
    sc["radius"] = radius[:, 0].copy()
    sc["omega"] = v[:, rot[0]].copy()
    sc["omega_dot"] = a[:, rot[0]].copy()
    rec.vectors["displacement"] = q[:, mass[0]].copy()
    rec.vectors["velocity"] = v[:, mass[0]].copy()
    rec.vectors["acceleration"] = a[:, mass[0]].copy()
    rec.vectors["pad_force"] = pads.copy()
    wa = rec.wheel_arrays
    wa["normal_force_wheels"] = wheel[:, :, 0].copy()
    wa["friction_force_wheels"] = wheel[:, :, 1].copy()
    wa["slip_speed_wheels"] = wheel[:, :, 2].copy()
    wa["radius_wheels"] = radius
    wa["omega_wheels"] = v[:, rot].copy()
    wa["omega_dot_wheels"] = a[:, rot].copy()
    wa["displacement_wheels"] = q[:, mass].reshape(n, n_w, 4)
    wa["velocity_wheels"] = v[:, mass].reshape(n, n_w, 4)
    wa["acceleration_wheels"] = a[:, mass].reshape(n, n_w, 4)
    rec.n_rec = n


def _fill_peaks(
    rec: ResultRecorder,
    sim: Simulation,
    peaks: FloatArray,
    pads: FloatArray,
    n: int,
    every: int,
    h: float,
) -> None:
    """The running peaks of the kernel, and the pad peak refined between samples."""
    n_w = len(sim.wheels)
    pk = rec.peaks
    pk["normal_force_wheels"] = [float(peaks[2 * i]) for i in range(n_w)]
    pk["normal_force_time_wheels"] = [float(peaks[2 * i + 1]) for i in range(n_w)]
    pk["normal_force"] = float(peaks[0])
    pk["normal_force_time"] = float(peaks[1])
    pk["normal_force_x"] = sim.wheel_x(float(peaks[1]))
    pk["friction_force"] = float(peaks[2 * n_w])
    pk["slip_speed"] = float(peaks[2 * n_w + 1])
    rec._acc_peak = np.asarray(peaks[2 * n_w + 2 : 2 * n_w + 6], dtype=np.float64)
    pads = pads[:n]
    i, sleeper = np.unravel_index(int(np.argmax(pads)), pads.shape)
    value, offset = float(pads[i, sleeper]), 0.0
    if 0 < i < n - 1:
        lo, mid, hi = pads[i - 1, sleeper], pads[i, sleeper], pads[i + 1, sleeper]
        curvature = lo - 2 * mid + hi
        if curvature < 0:
            offset = 0.5 * (lo - hi) / curvature
            value = float(mid - 0.25 * (lo - hi) * offset)
    pk["pad_force"] = value
    pk["pad_force_time"] = float((i + offset) * every * h)
    pk["pad_force_sleeper"] = int(sleeper) + 1


def _recorded_sleeper_x(sleeper_x: FloatArray, record: Sequence[int] | None) -> FloatArray:
    """The sleepers' positions for the kernel's reach test, a pad left out placed out of reach."""
    x = np.array(sleeper_x, dtype=np.float64)
    if record is not None:
        keep = np.zeros(len(x), dtype=bool)
        keep[np.asarray(record, dtype=np.int64) - 1] = True
        x[~keep] = 1e30
    return np.ascontiguousarray(x)


def simulate(
    case: Case,
    progress: Callable[[float], None] | None = None,
    *,
    cutoff_hz: float = DEFAULT_CUTOFF_HZ,
    cache_dir: Path | None = None,
    contact_element_length: float | None = CONTACT_ELEMENT_LENGTH,
    record_sleepers: Sequence[int] | None = None,
) -> Result:
    """Run ``case`` on the fast path; :class:`FastPathUnsupported` if it cannot (see
    :func:`refusal`). The result's case is the one that ran (its contact line included).
    ``record_sleepers``: as :meth:`FastSimulation.run`."""
    sim = FastSimulation.build_fast(case, cutoff_hz, cache_dir, contact_element_length)
    return sim.run(progress, record_sleepers)


def _without_defects(case: Case) -> Any:
    """The case's parameters with every wheel's defects left out."""

    def strip(node: Any) -> Any:
        if isinstance(node, dict):
            return {k: strip(v) for k, v in node.items() if k != "defects"}
        if isinstance(node, list):
            return [strip(v) for v in node]
        return node

    return strip(case.model_dump(mode="json"))


FORK_MARGIN_BLOCKS = 2
"""Profile blocks kept clear beyond those the contact kernel reads (it reads the blocks under
the contact line and one more each side) when the fork step is planned from nominal rolling."""

CHECK_MARGIN_BLOCKS = 1
"""… and when the fork is checked against the rotation the prefix really had."""


def _live_blocks(profile: WheelProfile) -> NDArray[np.int64]:
    """The blocks of ``profile``'s table the contact kernel would see as not round."""
    bounds = profile.block_bounds
    return np.flatnonzero((bounds[:, 1] != 0.0) | (bounds[:, 0] > 0.0))


def _read_blocks(u: FloatArray, tp_lo: float, tp_hi: float, block: int, margin: int) -> Any:
    """Blocks (unwrapped: not reduced modulo the revolution) the contact kernel reads at table
    positions ``u`` of the rotation (φ·n/2π), widened by ``margin`` blocks each side."""
    lo = np.floor((u + tp_lo) / block).astype(np.int64) - 1 - margin
    hi = np.floor((u + tp_hi) / block).astype(np.int64) + 1 + margin
    return lo, hi


def _hits(live: NDArray[np.int64], lo: int, hi: int, n_blocks: int) -> bool:
    """Whether any live block (mod ``n_blocks``) lies in the unwrapped range lo … hi."""
    if hi - lo + 1 >= n_blocks:
        return live.size > 0
    wrapped = np.arange(lo, hi + 1) % n_blocks
    return bool(np.isin(wrapped, live).any())


def _wheel_lines(sim: FastSimulation) -> list[tuple[int, float, float, int, int]]:
    """Per wheel: its rotation DOF, the table positions of the contact line's ends, the
    profile's block size and table length."""
    out = []
    for w in sim.wheels:
        tp = w.contact._table_pos
        n_tab = len(w.profile.table) - 1
        out.append((w.rotation, float(tp[0]), float(tp[-1]), w.profile.block, n_tab))
    return out


def fork_step(state: MarchState, lead: FastSimulation, members: Sequence[FastSimulation]) -> int:
    """The last step up to which every member's run is the lead's, planned at t = 0.

    The contact kernel reads a wheel's profile only on the table blocks under its contact line
    (and one more each side); until a defect's first non-round block comes there, a wheel with
    the defect and the lead (on the same contact line) compute the same numbers. Under nominal
    rolling from the state at t = 0 (rotation φ₀, rate Ω₀) the blocks read at step s start
    at ⌊(φ(s)·n/2π + a_hi)/B⌋ + 1 ahead (a_hi the table position of the line's leading end);
    the fork is the last step before that reaches, with :data:`FORK_MARGIN_BLOCKS` more, the
    first non-round block of any member. So it keeps the contact line's half-length, the
    defect's whole extent (a scale's first touch √(2·R·h) ahead of its apex, a flat's ends,
    the profile's slope and curvature spilling a table point beyond), the block rounding and a
    margin clear. 0 when a defect is under the line at t = 0 or the wheel does not roll
    forward. :func:`fork_holds` checks it against the rotation the prefix really had.
    """
    if state.step != 0:
        raise ValueError("the fork is planned from the state at t = 0")
    q_v, v_v = state.args["q_v"], state.args["v_v"]
    h = float(state.args["h"])
    last = state.n_steps
    for index, (rot, tp_lo, tp_hi, block, n_tab) in enumerate(_wheel_lines(lead)):
        rate = float(v_v[rot]) * n_tab / (2 * math.pi) * h  # table positions per step
        u0 = float(q_v[rot]) * n_tab / (2 * math.pi)
        n_blocks = n_tab // block
        lo0, hi0 = _read_blocks(np.array([u0]), tp_lo, tp_hi, block, FORK_MARGIN_BLOCKS)
        for member in members:
            live = _live_blocks(member.wheels[index].profile)
            if live.size == 0:
                continue
            if rate <= 0 or _hits(live, int(lo0[0]), int(hi0[0]), n_blocks):
                return 0
            # the first live block ahead of the range read at t = 0
            ahead = live + n_blocks * np.ceil((int(hi0[0]) + 1 - live) / n_blocks)
            b_next = float(ahead.min())
            # the range reaches b_next once u + tp_hi ≥ (b_next − 1 − margin)·B
            s_touch = ((b_next - 1 - FORK_MARGIN_BLOCKS) * block - tp_hi - u0) / rate
            last = min(last, max(0, math.ceil(s_touch) - 1))
    return int(last)


def fork_holds(state: MarchState, lead: FastSimulation, member: FastSimulation) -> bool:
    """Whether the lead's march, now at its fork step, never read a block of ``member``'s
    profiles that is not round: the blocks read at the rotation of every recorded sample up to
    the fork and at the fork itself, with :data:`CHECK_MARGIN_BLOCKS` more each side, the
    rotation between two samples moving by at most one block (checked)."""
    args = state.args
    every = int(args["every"])
    n_rec = state.step // every + 1
    for index, (rot, tp_lo, tp_hi, block, n_tab) in enumerate(_wheel_lines(lead)):
        live = _live_blocks(member.wheels[index].profile)
        if live.size == 0:
            continue
        rotation = np.append(args["rec_q"][:n_rec, rot], args["q_v"][rot])
        u = rotation * n_tab / (2 * math.pi)
        if np.any(np.abs(np.diff(u)) > block):
            return False
        lo, hi = _read_blocks(u, tp_lo, tp_hi, block, CHECK_MARGIN_BLOCKS)
        if _hits(live, int(lo.min()), int(hi.max()), n_tab // block):
            return False
    return True


@dataclass
class FamilyRun:
    """What :func:`simulate_family` did for one case."""

    result: Result
    forked_at: int  # the step its march continued from a shared state (0: its own run)
    sharing: int  # cases that shared that prefix (1: none)
    compute_s: float  # its own time, with its share of the prefix


def simulate_family(
    cases: Sequence[Case],
    *,
    cutoff_hz: float = DEFAULT_CUTOFF_HZ,
    cache_dir: Path | None = None,
    contact_element_length: float | None = CONTACT_ELEMENT_LENGTH,
    record_sleepers: Sequence[int] | None = None,
    force_fork_step: int | None = None,
) -> list[FamilyRun]:
    """Run cases that differ only in their wheels' defects, sharing the common prefix.

    The cases of one speed, load, radius and track (a cell of a library grid) start from the
    same state and run the same window; until a defect first comes under its contact line the
    runs are the same numbers. The cases are grouped by contact line (a high scale or a long
    flat lengthens it: :func:`simulator.contact.contact_half_length`); each group's first case
    marches to the group's fork step (:func:`fork_step`), and every case of the group goes on
    from a copy of that state with its own profile, after :func:`fork_holds` has confirmed the
    fork against the prefix's rotation (a case for which it does not hold runs alone). Each
    result equals ``simulate(case, …)``'s, bit for bit. ``force_fork_step``: fork there
    instead (tests: a fork past a defect's first touch must be refused). Results in the order
    of ``cases``.
    """
    if not cases:
        return []
    started = time.perf_counter()
    first = cases[0]
    reason = refusal(first)
    if reason is not None:
        raise FastPathUnsupported(reason)
    lead = FastSimulation.build_fast(first, cutoff_hz, cache_dir, contact_element_length)
    sims = [lead]
    for case in cases[1:]:
        try:
            sims.append(lead.sibling(fast_contact(case, contact_element_length)))
        except ValueError as exc:
            raise ValueError(f"simulate_family: {exc} (case {len(sims)})") from exc
    groups: dict[tuple[tuple[float, int], ...], list[int]] = {}
    for i, sim in enumerate(sims):
        line = tuple((w.contact.half_length, w.contact.n_elements) for w in sim.wheels)
        groups.setdefault(line, []).append(i)
    setup_s = time.perf_counter() - started
    runs: dict[int, FamilyRun] = {}
    for members in groups.values():
        group_started = time.perf_counter()
        head = sims[members[0]]
        state = head.start(record_sleepers)
        fork = fork_step(state, head, [sims[i] for i in members])
        if force_fork_step is not None:
            fork = min(force_fork_step, state.n_steps)
        alone = list(members) if len(members) == 1 or fork == 0 else []
        shared: list[int] = []
        if not alone:
            state.advance(0, fork)
            # the prefix is every member's only if neither the lead's profile nor the
            # member's was read anywhere but on round tread
            if fork_holds(state, head, head):
                for i in members:
                    (shared if fork_holds(state, head, sims[i]) else alone).append(i)
            else:
                alone = list(members)
        prefix_s = time.perf_counter() - group_started
        for i in shared:
            t0 = time.perf_counter()
            branch = state.fork().with_profiles(sims[i])
            branch.advance(fork, branch.n_steps)
            share = time.perf_counter() - t0 + (prefix_s + setup_s) / len(shared)
            runs[i] = FamilyRun(sims[i].finish(branch, share), fork, len(shared), share)
        for i in alone:
            t0 = time.perf_counter()
            result = sims[i].run(record_sleepers=record_sleepers)
            own = time.perf_counter() - t0 + setup_s / len(sims)
            runs[i] = FamilyRun(result, 0, 1, own)
    return [runs[i] for i in range(len(sims))]
