"""Time integration of one wheel on the modal track: an exponential integrator.

Between two steps the contact force is taken linear in time (first-order hold). Every linear
part is then integrated exactly: each complex track mode, ẏ = λy + g(x)·F, by
y⁺ = e^{λh}·y + (I₀ − I₁)·g(x_k)·F_k + I₁·g(x_{k+1})·F_{k+1}, I₀ = (e^{λh} − 1)/λ,
I₁ = (e^{λh} − 1 − λh)/(λ²h); the two-mass vehicle by the matrix exponential of its state
(van Loan 1978, IEEE Trans. Autom. Control 23, 395–404, for the hold). The only unknown of a
step is F_{k+1}: the rail under the wheel and the wheel are both affine in it,
δ = δ* − G·F, so Hertz's law F = C_H·δ^{3/2} is one scalar equation, solved by Newton in δ
(monotone from above: δ + G·C_H·δ^{3/2} is increasing and convex). Exponential integrators of
this kind: Hochbruck & Ostermann (2010), Acta Numerica 19, 209–286. This replaces the
project's Newmark + Newton–Raphson on the full system.
"""

from __future__ import annotations

import math

import numba
import numpy as np
import scipy.linalg as sla
from numpy.typing import NDArray

from .params import G, VehicleParams

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]


def mode_steps(lam: ComplexArray, h: float) -> tuple[ComplexArray, ComplexArray, ComplexArray]:
    """e^{λh}, I₀ − I₁ and I₁ of the first-order hold (series for small |λh|)."""
    z = lam * h
    e = np.exp(z)
    small = np.abs(z) < 1e-4
    zs = np.where(small, 1.0, z)
    i0 = np.where(small, h * (1 + z / 2 + z**2 / 6), (e - 1) / np.where(small, 1.0, lam))
    i1 = np.where(small, h * (0.5 + z / 6 + z**2 / 24), (e - 1 - z) / (zs**2) * h)
    return e, i0 - i1, i1


def vehicle_matrices(v: VehicleParams) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Masses, stiffness and damping of the vehicle chain, the contact mass first.

    Two masses (default): unsprung m_u, sprung m_s on the primary suspension. With
    ``m_contact`` > 0 three: the contact mass on the wheel's own stiffness ``k_wheel`` (Table
    A1's m_bg1 on k_bg12, c_bg1) below the rest of the unsprung mass.
    """
    if v.m_contact > 0:
        masses = np.array([v.m_contact, v.m_unsprung - v.m_contact, v.m_sprung])
        links = [(0, 1, v.k_wheel, v.c_wheel), (1, 2, v.k_primary, v.c_primary)]
    else:
        masses = np.array([v.m_unsprung, v.m_sprung])
        links = [(0, 1, v.k_primary, v.c_primary)]
    n = len(masses)
    k = np.zeros((n, n))
    c = np.zeros((n, n))
    for i, j, kk, cc in links:
        for mat, val in ((k, kk), (c, cc)):
            mat[i, i] += val
            mat[j, j] += val
            mat[i, j] -= val
            mat[j, i] -= val
    return masses, k, c


def vehicle_steps(
    v: VehicleParams, h: float
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Φ, and the hold's constant (gravity), F_k and F_{k+1} columns of the vehicle chain.

    State [z_1 … z_n, ż_1 … ż_n], downwards positive, the contact mass first; the contact force
    F pushes it up.
    """
    masses, k, c = vehicle_matrices(v)
    n = len(masses)
    a = np.zeros((2 * n, 2 * n))
    a[:n, n:] = np.eye(n)
    a[n:, :n] = -k / masses[:, None]
    a[n:, n:] = -c / masses[:, None]
    b = np.zeros((2 * n, 2))
    b[n:, 0] = G
    b[n, 1] = -1 / masses[0]
    big = np.zeros((2 * n + 4, 2 * n + 4))
    big[: 2 * n, : 2 * n] = a * h
    big[: 2 * n, 2 * n : 2 * n + 2] = b * h
    big[2 * n : 2 * n + 2, 2 * n + 2 :] = np.eye(2)
    ex = sla.expm(big)
    phi = ex[: 2 * n, : 2 * n]
    g1, g2 = ex[: 2 * n, 2 * n : 2 * n + 2], ex[: 2 * n, 2 * n + 2 :]
    g0 = g1 - g2  # multiplies u_k; g2 multiplies u_{k+1}
    const = g0[:, 0] + g2[:, 0]  # gravity is constant
    return phi, const, g0[:, 1].copy(), g2[:, 1].copy()


@numba.njit(cache=True)
def _interp_row(tab: ComplexArray, i: int, f: float, out: ComplexArray) -> None:
    for m in range(tab.shape[1]):
        out[m] = tab[i, m] * (1.0 - f) + tab[i + 1, m] * f


@numba.njit(cache=True)
def run(
    e: ComplexArray,
    a0: ComplexArray,
    a1: ComplexArray,
    wt: FloatArray,
    g_tab: ComplexArray,
    c_tab: ComplexArray,
    r_tab: FloatArray,
    pad: ComplexArray,
    pad_r: FloatArray,
    x0_tab: float,
    dx_tab: float,
    traj: FloatArray,
    traj_half: float,
    traj_step: float,
    traj_angle: float,
    radius: float,
    c_h: float,
    phi_v: FloatArray,
    const_v: FloatArray,
    f0_v: FloatArray,
    f1_v: FloatArray,
    x_start: float,
    psi_start: float,
    speed: float,
    h: float,
    n_steps: int,
    out_every: int,
    y: ComplexArray,
    veh: FloatArray,
    force: float,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Integrate; returns the pad forces (outputs, pads), the contact force and Δz at every
    ``out_every``-th step (the first at the start)."""
    nm = len(e)
    npad = pad.shape[0]
    n_out = n_steps // out_every + 1
    pads = np.zeros((n_out, npad))
    f_out = np.zeros(n_out)
    dz_out = np.zeros(n_out)
    g_now = np.empty(nm, dtype=np.complex128)
    g_next = np.empty(nm, dtype=np.complex128)
    c_next = np.empty(nm, dtype=np.complex128)
    two_pi = 2.0 * math.pi
    ntr = len(traj)

    def locate(x: float) -> tuple[int, float]:
        u = (x - x0_tab) / dx_tab
        i = int(u)
        return i, u - i

    def lift(psi: float) -> float:
        s = (psi - traj_angle + math.pi) % two_pi - math.pi
        u = (s + traj_half) / traj_step
        if u < 0.0 or u >= ntr - 1:
            return 0.0
        j = int(u)
        f = u - j
        return traj[j] * (1.0 - f) + traj[j + 1] * f

    i, f = locate(x_start)
    _interp_row(g_tab, i, f, g_now)
    # the first output: the initial state
    for p in range(npad):
        acc = 0.0
        for m in range(nm):
            acc += wt[m] * (pad[p, m] * y[m]).real
        pads[0, p] = acc + (pad_r[i, p] * (1.0 - f) + pad_r[i + 1, p] * f) * force
    f_out[0] = force
    dz_out[0] = lift(psi_start)
    k_out = 1
    for k in range(1, n_steps + 1):
        x = x_start + speed * h * k
        psi = psi_start + speed * h * k / radius
        i, f = locate(x)
        _interp_row(g_tab, i, f, g_next)
        _interp_row(c_tab, i, f, c_next)
        r_x = r_tab[i] * (1.0 - f) + r_tab[i + 1] * f
        # the step without F_{k+1}
        w_star = 0.0
        gt = r_x
        for m in range(nm):
            y[m] = e[m] * y[m] + a0[m] * g_now[m] * force
            w_star += wt[m] * (c_next[m] * y[m]).real
            gt += wt[m] * (c_next[m] * a1[m] * g_next[m]).real
        nv = len(veh)
        v_star = np.empty(nv)
        for a in range(nv):
            acc = const_v[a] + f0_v[a] * force
            for b in range(nv):
                acc += phi_v[a, b] * veh[b]
            v_star[a] = acc
        dz = lift(psi)
        d0 = v_star[0] - w_star + dz
        comp = gt - f1_v[0]  # rail compliance + wheel compliance (f1_v[0] < 0)
        if d0 <= 0.0:
            new_force = 0.0
        else:
            d = d0
            for _ in range(50):
                sq = math.sqrt(d)
                res = d + comp * c_h * d * sq - d0
                step = res / (1.0 + 1.5 * comp * c_h * sq)
                d -= step
                if d <= 0.0:
                    d = 1e-15
                if abs(step) < 1e-15:
                    break
            new_force = c_h * d * math.sqrt(d)
        for m in range(nm):
            y[m] += a1[m] * g_next[m] * new_force
            g_now[m] = g_next[m]
        for a in range(len(veh)):
            veh[a] = v_star[a] + f1_v[a] * new_force
        force = new_force
        if k % out_every == 0 and k_out < n_out:
            for p in range(npad):
                acc = 0.0
                for m in range(nm):
                    acc += wt[m] * (pad[p, m] * y[m]).real
                pads[k_out, p] = acc + (pad_r[i, p] * (1.0 - f) + pad_r[i + 1, p] * f) * force
            f_out[k_out] = force
            dz_out[k_out] = dz
            k_out += 1
    return pads, f_out, dz_out
