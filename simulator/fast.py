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

import itertools
import time
from collections.abc import Callable, Sequence
from pathlib import Path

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
        totals = np.zeros((n_w, 4))
        stats = np.zeros(2, dtype=np.int64)
        q_v, v_v, a_v = q[veh].copy(), v[veh].copy(), a[veh].copy()
        s_idx = np.zeros((n_w, max_sw), dtype=np.int64)
        s_nw = np.zeros(n_w, dtype=np.int64)
        s_flex = np.zeros((max_s, max_s))
        s_scale = np.ones(max_s)
        nm_arr = np.array([nm.a0, nm.a1, nm.a2, nm.a3, nm.a4, nm.a5])
        rail_table = np.ascontiguousarray(lead.rail_table, dtype=np.float64)

        chunks = PROGRESS_CHUNKS if progress is not None else 1
        bounds = np.linspace(0, n_steps, chunks + 1).round().astype(int)
        for lo, hi in itertools.pairwise(bounds):
            status = kernel.march(
                int(lo),
                int(hi),
                h,
                nm_arr,
                sol.tolerance,
                sol.max_iterations,
                m_v,
                c_v,
                a_inv,
                model.gravity[veh].copy(),
                q_v,
                v_v,
                a_v,
                packed.w_int,
                packed.w_flt,
                packed.xi,
                packed.cos_alpha,
                packed.tan_alpha,
                packed.table_pos,
                packed.table,
                packed.slope,
                packed.curvature,
                packed.block_bounds,
                packed.element_force,
                contact_flt,
                reg,
                rail_table,
                float(lead.rail_step),
                float(le),
                float(lead.rail_phi),
                np.ascontiguousarray(layout.rail),
                weight,
                lam,
                decay,
                hold_old,
                hold_new,
                phi,
                residual,
                z,
                g_now,
                s_int,
                s_dof,
                s_idx,
                s_nw,
                s_flex,
                s_scale,
                s_force,
                s_force_prev,
                s_force_prev2,
                s_q,
                s_v,
                s_a,
                every,
                pressure_every,
                pad_z,
                pad_g,
                pad_rk,
                pad_rc,
                _recorded_sleeper_x(model.layout.sleeper_x, record_sleepers),
                PAD_REACH_BAYS * case.track.l_sl,
                rec_wheel,
                rec_q,
                rec_v,
                rec_a,
                rec_pad,
                rec_n,
                pressure,
                pressure_n,
                peaks,
                pressure_at_peak,
                totals,
                stats,
            )
            if status == kernel.WINDOW_END:
                raise ContactWindowError(
                    "a contact reached the end of its contact line or of the modelled rail: "
                    "lengthen contact.contact_length or add sleepers"
                )
            if status == kernel.NO_CONVERGENCE:
                raise ConvergenceError(
                    f"Newton–Raphson did not converge in {sol.max_iterations} iterations "
                    f"before t = {hi * h:.6f} s; try a smaller dt"
                )
            if progress is not None:
                progress(hi / n_steps)
        wall = time.perf_counter() - started
        _fill(recorder, self, rec_wheel, rec_q, rec_v, rec_a, rec_pad, int(rec_n[0]), every, h)
        recorder.pressure = pressure[: int(pressure_n[0])].astype(np.float32)
        recorder.pressure_time = np.arange(int(pressure_n[0])) * pressure_every * h
        recorder.n_pr = int(pressure_n[0])
        recorder.pressure_at_peak = pressure_at_peak
        _fill_peaks(recorder, self, peaks, rec_pad, int(rec_n[0]), every, h)
        result = recorder.finish(wall_time=wall, steps=n_steps)
        result.metadata["track_model"] = {
            "path": "fast",
            "modal_cutoff_hz": self.cutoff_hz,
            "modes": modal.n_modes,
        }
        result.metadata["newton_iterations_per_step"] = float(stats[0]) / max(n_steps, 1)
        result.metadata["contact_set_changes"] = int(stats[1])
        return result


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
                "block_bounds",
            )
        }
        n_w = len(sim.wheels)
        self.w_int = np.zeros((n_w, 12), dtype=np.int64)
        self.w_flt = np.zeros((n_w, 4))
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
            self.w_flt[i] = (sim.wheel_x(0.0, i), w.spec.wheel.r_w, c.k_l, c.element_length)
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
