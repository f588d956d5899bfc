"""The fast path's march: the compiled loop's arguments and the state they hold between calls.

:class:`MarchState` holds the arguments of :func:`simulator._fast_kernel.march` at a step and
advances them (its argument order, :data:`_MARCH_ARGS`, is read from the kernel's signature);
:meth:`MarchState.fork` copies what the loop writes (:data:`MARCH_STATE`), and
:meth:`MarchState.with_profiles` puts another case's wheel profiles in (:data:`PROFILE_ARGS`,
the contact lines :data:`LINE_ARGS` kept). :class:`_PackedWheels` concatenates every wheel's
contact-line and profile arrays for the kernel; :func:`_fill` and :func:`_fill_peaks` put the
kernel's samples and running peaks into a :class:`~simulator.results.ResultRecorder`. Part of
:mod:`simulator.fast`, which re-exports these names.
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from simulator import _fast_kernel as kernel
from simulator.contact import ContactWindowError
from simulator.model import ROTATION
from simulator.results import ResultRecorder
from simulator.solver import ConvergenceError, Simulation

if TYPE_CHECKING:
    from simulator.fast_simulation import FastSimulation

FloatArray = NDArray[np.float64]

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
