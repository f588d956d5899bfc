"""One wheel rolling over the modal track: set-up, static equilibrium, the run."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .hertz import hertz_constant, static_approach
from .kernel import mode_steps, run, vehicle_matrices, vehicle_steps
from .params import ContactParams, G, VehicleParams
from .profile import Defect, trajectory
from .track import ModalTrack

FloatArray = NDArray[np.float64]


@dataclass
class WheelRun:
    """A run's outputs every ``out_dt`` from its start: pad forces at the chosen sleepers [N]
    (outputs, sleepers), the contact force [N] and the defect's lift Δz [m]."""

    out_dt: float
    pads: FloatArray
    force: FloatArray
    lift: FloatArray


def simulate(
    track: ModalTrack,
    sleepers: list[int] | FloatArray,
    vehicle: VehicleParams,
    radius: float,
    defect: Defect | None,
    x_start: float,
    distance: float,
    speed: float,
    *,
    psi_start: float = 0.0,
    dt: float = 2e-5,
    out_every: int = 5,
    contact: ContactParams | None = None,
) -> WheelRun:
    """Roll one wheel from ``x_start`` over ``distance`` [m] at ``speed`` [m/s], starting from
    static equilibrium (the track deflected under the static load, the wheel in balance on it).

    ``sleepers``: model sleeper indices whose pad forces are recorded; ``psi_start``: the
    material angle in contact at the start [rad] (the defect's ``angle`` is measured from ψ = 0).
    """
    p = track.params
    if not (5 * p.sleeper_spacing <= x_start <= p.length - 5 * p.sleeper_spacing - distance):
        raise ValueError("x_start: the wheel must stay five bays inside the model track")
    idx = np.asarray(sleepers, dtype=np.int64)
    c_h = hertz_constant(radius, contact)
    q = vehicle.static_load
    e, a0, a1 = mode_steps(track.lam, dt)
    phi_v, const_v, f0_v, f1_v = vehicle_steps(vehicle, dt)
    traj = trajectory(defect, radius)
    # static equilibrium at x_start
    u = (x_start - track.x0) / track.dx
    i = int(u)
    f = u - i
    g0 = track.g[i] * (1 - f) + track.g[i + 1] * f
    y = (-g0 * q / track.lam).astype(np.complex128)
    w0 = (track.static_w[i] * (1 - f) + track.static_w[i + 1] * f) * q
    z_u = w0 + static_approach(q, c_h) - float(traj.at(np.array([psi_start]))[0])
    masses, k_v, _ = vehicle_matrices(vehicle)
    # static deflections of the chain under gravity, the contact mass at z_u
    n_v = len(masses)
    rel = np.linalg.solve(k_v[1:, 1:], masses[1:] * G)
    rel0 = np.linalg.solve(k_v[1:, 1:], -k_v[1:, :1] @ np.ones(1))
    veh = np.zeros(2 * n_v)
    veh[0] = z_u
    veh[1:n_v] = rel + rel0 * z_u
    n_steps = int(math.ceil(distance / speed / dt / out_every)) * out_every
    pads, force, lift = run(
        e,
        a0,
        a1,
        track.weight,
        track.g,
        track.c,
        track.resid,
        np.ascontiguousarray(track.pad[idx]),
        np.ascontiguousarray(track.pad_resid[:, idx]),
        track.x0,
        track.dx,
        traj.values,
        traj.half_width,
        traj.step,
        traj.angle,
        radius,
        c_h,
        phi_v,
        const_v,
        f0_v,
        f1_v,
        x_start,
        psi_start,
        speed,
        dt,
        n_steps,
        out_every,
        y,
        veh,
        q,
    )
    return WheelRun(dt * out_every, pads, force, lift)
