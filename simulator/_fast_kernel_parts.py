"""The compiled helpers of the fast path's time loop (numba), called by
:func:`simulator._fast_kernel.march`.

The contact line's rail nodes (``_line_nodes``), the real parts of complex modal sums
(``_dot_split``, ``_modal_value``, ``_flex_modal``: the modes' share of G) and a modal force
accumulation (``_accumulate``), the rotation test for a rail DOF of S (``_is_rail_rotation``)
and the small dense solve of the Newton step (``_solve_in_place``). Moved here verbatim from
:mod:`simulator._fast_kernel` (same decorators), which imports them.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, fastmath=True)
def _line_nodes(x: float, xi_lo: float, xi_hi: float, le: float) -> tuple[int, int]:
    """First element under the contact line and the last rail node it needs."""
    first = int(math.floor((x + xi_lo) / le))
    last = int(math.floor((x + xi_hi) / le)) + 1
    return first, last


@njit(cache=True, fastmath=True)
def _dot_split(ar: np.ndarray, ai: np.ndarray, br: np.ndarray, bi: np.ndarray) -> float:
    """Re(Σ_m a_m·b_m) for a, b given by their real and imaginary parts."""
    acc = 0.0
    for m in range(ar.shape[0]):
        acc += ar[m] * br[m] - ai[m] * bi[m]
    return acc


@njit(cache=True, fastmath=True)
def _modal_value(phi_row: np.ndarray, coef: np.ndarray) -> float:
    """Re(Σ_m φ_m·c_m)."""
    acc = 0.0
    for m in range(coef.shape[0]):
        acc += phi_row[m].real * coef[m].real - phi_row[m].imag * coef[m].imag
    return acc


@njit(cache=True, fastmath=True)
def _is_rail_rotation(track_dof: int, rail_nodes: np.ndarray) -> bool:
    """Whether a track DOF is a rail node's rotation θ (rail nodes are numbered in order)."""
    lo = 0
    hi = rail_nodes.shape[0] - 1
    while lo <= hi:
        mid = (lo + hi) // 2
        if rail_nodes[mid, 0] == track_dof:
            return False
        if rail_nodes[mid, 1] == track_dof:
            return True
        if rail_nodes[mid, 0] < track_dof:
            lo = mid + 1
        else:
            hi = mid - 1
    return False


@njit(cache=True, fastmath=True)
def _solve_in_place(a: np.ndarray, b: np.ndarray, n: int) -> None:
    """Solve a[:n, :n]·x = b[:n] by Gaussian elimination with partial pivoting; x into b
    (a is overwritten). S has a few dozen DOFs at most: no allocation, no LAPACK call."""
    for col in range(n):
        piv = col
        big = abs(a[col, col])
        for r in range(col + 1, n):
            if abs(a[r, col]) > big:
                big = abs(a[r, col])
                piv = r
        if piv != col:
            for c in range(col, n):
                a[col, c], a[piv, c] = a[piv, c], a[col, c]
            b[col], b[piv] = b[piv], b[col]
        inv = 1.0 / a[col, col]
        for r in range(col + 1, n):
            f = a[r, col] * inv
            if f != 0.0:
                for c in range(col + 1, n):
                    a[r, c] -= f * a[col, c]
                b[r] -= f * b[col]
    for r in range(n - 1, -1, -1):
        acc = b[r]
        for c in range(r + 1, n):
            acc -= a[r, c] * b[c]
        b[r] = acc / a[r, r]


@njit(cache=True, fastmath=True)
def _flex_modal(
    ar: np.ndarray,
    ai: np.ndarray,
    br: np.ndarray,
    bi: np.ndarray,
    hr: np.ndarray,
    hi: np.ndarray,
    weight: np.ndarray,
) -> float:
    """Σ_m w_m·Re(a_m·b_m·h_m): the modes' share of G between two DOFs of S."""
    acc = 0.0
    for m in range(ar.shape[0]):
        pr = ar[m] * br[m] - ai[m] * bi[m]
        pi = ar[m] * bi[m] + ai[m] * br[m]
        acc += weight[m] * (pr * hr[m] - pi * hi[m])
    return acc


@njit(cache=True, fastmath=True)
def _accumulate(
    out_r: np.ndarray, out_i: np.ndarray, row_r: np.ndarray, row_i: np.ndarray, f: float
) -> None:
    """out += row·f (real and imaginary parts)."""
    for m in range(out_r.shape[0]):
        out_r[m] += row_r[m] * f
        out_i[m] += row_i[m] * f
