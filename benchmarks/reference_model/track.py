"""The track: a sine-series Euler–Bernoulli rail on discrete pads, sleepers and ballast, in
complex modal coordinates.

Discretisation (Rayleigh–Ritz): the rail of length L (the modelled sleepers plus half a bay at
each end, simply supported there) is w(x, t) = Σ_n q_n(t)·sin(nπx/L), n = 1…N (six terms per
bay); its modal mass m·L/2 and stiffness EI(nπ/L)⁴·L/2 are exact. Each sleeper j (mass m_sl) is
held on the rail at x_j by the pad (k_pad, c_pad) and on one roadbed mass, which rests on the
ground (params.two_level_roadbed; with ``m_ballast = 0`` one spring-dashpot instead). This is
the "modal rail on discrete supports" of Nielsen & Igeland (1995), J. Sound Vib. 187, 825–839
(doi:10.1006/jsvi.1995.0566), with Zhai's roadbed mass (Zhai & Sun 1994), the project's rail
element (Hermite finite elements) replaced.

Modal reduction: the undamped modes below twice the cut-off (a symmetric eigenproblem), then
the reduced first-order form ṡ = A·s + B·f diagonalised
(complex modes: the pad and ballast damping is not proportional; Foss 1958, J. Appl. Mech. 25,
361–364). The modes with |λ| ≤ 2π·cutoff (6 kHz) are integrated exactly (see kernel.py); the
rest respond quasi-statically through the residual flexibility (exact static flexibility minus
the kept modes' static part: Craig & Kurdila 2006, *Fundamentals of Structural Dynamics*, §15.3,
mode-acceleration method), so the static deflection and pad loads are exact for the Ritz model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import scipy.linalg as sla
from numpy.typing import NDArray

from .params import TrackParams

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]


def _sines(p: TrackParams, x: FloatArray) -> FloatArray:
    n = np.arange(1, p.n_terms + 1)
    return np.sin(np.outer(np.atleast_1d(x), n) * math.pi / p.length)  # (len(x), N)


def matrices(p: TrackParams) -> tuple[FloatArray, FloatArray, FloatArray]:
    """M, C, K of the Ritz model: the N rail terms, the sleepers, then (with ``m_ballast``) the
    ballast masses."""
    nt, ns = p.n_terms, p.n_sleepers
    nb = ns if p.m_ballast > 0 else 0
    n = nt + ns + nb
    kn = (np.arange(1, nt + 1) * math.pi / p.length) ** 4 * p.e_rail * p.i_rail * p.length / 2
    phi = _sines(p, np.array(p.sleeper_x())).T  # (N, ns)
    m = np.zeros((n, n))
    c = np.zeros((n, n))
    k = np.zeros((n, n))
    m[:nt, :nt] = np.eye(nt) * p.m_rail * p.length / 2
    sl = slice(nt, nt + ns)
    m[sl, sl] = np.eye(ns) * p.m_sleeper
    eye = np.eye(ns)
    for mat, pad, bal, sub in (
        (k, p.k_pad, p.k_ballast, p.k_subgrade),
        (c, p.c_pad, p.c_ballast, p.c_subgrade),
    ):
        mat[:nt, :nt] += pad * phi @ phi.T
        mat[:nt, sl] -= pad * phi
        mat[sl, :nt] -= pad * phi.T
        mat[sl, sl] += eye * (pad + bal)
        if nb:
            bl = slice(nt + ns, n)
            mat[sl, bl] -= eye * bal
            mat[bl, sl] -= eye * bal
            mat[bl, bl] += eye * (bal + sub)
    if nb:
        m[nt + ns :, nt + ns :] = eye * p.m_ballast
    k[:nt, :nt] += np.diag(kn)
    return m, c, k


@dataclass(frozen=True)
class ModalTrack:
    """The reduced track and its tables along x (``x0 + i·dx``).

    ``lam`` kept eigenvalues (one of each complex pair, real ones too), ``weight`` 2 for a
    pair, 1 for a real mode; ``g`` (nx, modes): modal load of a unit force at x; ``c`` (nx,
    modes): rail deflection at x per modal coordinate; ``resid`` (nx,): residual static
    flexibility at x; ``pad`` (sleepers, modes): pad force per modal coordinate (all sleepers);
    ``pad_resid`` (nx, sleepers); ``static_w`` (nx,) and ``static_pad`` (nx, sleepers): the
    exact static rail deflection under, and pad forces of, a unit load at x.
    """

    params: TrackParams
    lam: ComplexArray
    weight: FloatArray
    x0: float
    dx: float
    g: ComplexArray
    c: ComplexArray
    resid: FloatArray
    pad: ComplexArray
    pad_resid: FloatArray
    static_w: FloatArray
    static_pad: FloatArray

    @property
    def x(self) -> FloatArray:
        return self.x0 + self.dx * np.arange(len(self.resid))

    @property
    def sleeper_x(self) -> FloatArray:
        return np.array(self.params.sleeper_x())


def build(p: TrackParams) -> ModalTrack:
    """Diagonalise the track and tabulate it (about a second for 32 sleepers)."""
    m, c, k = matrices(p)
    nt, ns = p.n_terms, p.n_sleepers
    n = m.shape[0]
    # undamped modes first (symmetric: cheap), those below twice the cut-off kept
    omega2, psi = sla.eigh(k, m)
    red = omega2 <= (2 * 2 * math.pi * p.cutoff_hz) ** 2
    psi_r = psi[:, red]  # mass-normalised
    r = psi_r.shape[1]
    a = np.zeros((2 * r, 2 * r))
    a[:r, r:] = np.eye(r)
    a[r:, :r] = -np.diag(omega2[red])
    a[r:, r:] = -psi_r.T @ c @ psi_r
    lam, v_red = sla.eig(a)
    w_red = np.linalg.inv(v_red)
    # back to the Ritz coordinates: s = [u; u̇] = blockdiag(ψ, ψ)·s_red
    v = np.vstack([psi_r @ v_red[:r], psi_r @ v_red[r:]])  # (2n, 2r)
    w_in = w_red[:, r:] @ psi_r.T  # modal load of a force vector in the Ritz coordinates
    real = np.abs(lam.imag) <= 1e-9 * np.abs(lam)
    keep = (np.abs(lam) <= 2 * math.pi * p.cutoff_hz) & ((lam.imag > 0) | real)
    lam_k, v_k, w_k = lam[keep], v[:, keep], w_in[keep, :]
    weight = np.where(real[keep], 1.0, 2.0)
    # tables along x
    nx = int(round(p.length / p.table_step)) + 1
    xs = np.linspace(0.0, p.length, nx)
    s = _sines(p, xs)  # (nx, N)
    g = s @ w_k[:, :nt].T  # (nx, modes)
    cx = s @ v_k[:nt, :]  # (nx, modes)
    phi_s = _sines(p, np.array(p.sleeper_x())).T  # (N, ns)
    disp_rail_s = phi_s.T @ v_k[:nt, :]  # rail at the sleepers, per mode
    vel_rail_s = phi_s.T @ v_k[n : n + nt, :]
    sleeper_disp, sleeper_vel = v_k[nt : nt + ns, :], v_k[n + nt : n + nt + ns, :]
    pad = p.k_pad * (disp_rail_s - sleeper_disp) + p.c_pad * (vel_rail_s - sleeper_vel)
    # exact statics of the Ritz model: K u = [φ(x); 0]
    rhs = np.zeros((n, nx))
    rhs[:nt] = s.T
    u = sla.solve(k, rhs, assume_a="pos")
    static_w = np.einsum("in,ni->i", s, u[:nt])
    static_pad = p.k_pad * (u[:nt].T @ phi_s - u[nt : nt + ns].T)  # (nx, ns)
    y_static = -g / lam_k  # kept modes' static response per unit load
    kept_w = np.real(np.einsum("im,im,m->i", cx, y_static, weight))
    kept_pad = np.real((y_static * weight) @ pad.T)  # (nx, ns)
    return ModalTrack(
        params=p,
        lam=lam_k,
        weight=weight,
        x0=0.0,
        dx=float(xs[1] - xs[0]),
        g=np.ascontiguousarray(g),
        c=np.ascontiguousarray(cx),
        resid=static_w - kept_w,
        pad=np.ascontiguousarray(pad),
        pad_resid=np.ascontiguousarray(static_pad - kept_pad),
        static_w=static_w,
        static_pad=np.ascontiguousarray(static_pad),
    )


@lru_cache(maxsize=8)
def cached(p: TrackParams) -> ModalTrack:
    """:func:`build`, kept per parameter set for the process."""
    return build(p)


def winkler_deflection(p: TrackParams, load: float) -> tuple[float, float]:
    """Hetényi's (1946) infinite beam on a Winkler foundation: deflection under a point load
    and the share of the load on the sleeper under it, the supports smeared as k = k_s/l_sl
    with k_s the pad and roadbed in series. Returns (w₀ [m], share)."""
    k_s = 1.0 / (1.0 / p.k_pad + 1.0 / p.k_ballast + (1.0 / p.k_subgrade if p.m_ballast else 0))
    k = k_s / p.sleeper_spacing
    beta = (k / (4 * p.e_rail * p.i_rail)) ** 0.25
    w0 = load * beta / (2 * k)
    return w0, k_s * w0 / load
