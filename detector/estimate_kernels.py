"""Estimate: the likelihood kernels (numba), the inner loops of an impact's match.

The tempered Gaussian log-likelihood of predicted curves against a measured signature
(:func:`_tempered_loglik`), the library curves interpolated in position and wheel place
(:func:`_bilinear_curves`), both in one pass (:func:`_bilinear_loglik`), the fine hypotheses
mixed from the native curves and scored (:func:`_mixed_loglik`), and a light log-sum-exp
(docs/detector.md, "Speed"). Used by :class:`detector.estimate_wheel.WheelEstimator`.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, error_model="numpy")
def _tempered_loglik(
    curves: np.ndarray,
    measured: np.ndarray,
    valid: np.ndarray,
    var0: np.float32,
    err: np.float32,
    temper: float,
    out: np.ndarray,
) -> None:
    """out[h, r, g] = −½·Σ_{j,n} valid·(m − c)²/(var0 + (err·c)²) / temper over predicted curves
    c = curves[h, r, g] (J, N) and the measured signature m (J, N): each term in float32, their
    sum in float64 — the Gaussian model of :meth:`WheelEstimator._impact` in one pass, with no
    temporary arrays (it is most of an estimate's cost)."""
    n_h, n_r, n_g, n_j, n_n = curves.shape
    for h in range(n_h):
        for r in range(n_r):
            for g in range(n_g):
                acc = 0.0
                for j in range(n_j):
                    for n in range(n_n):
                        if valid[g, j, n]:
                            c = curves[h, r, g, j, n]
                            e = err * c
                            d = measured[j, n] - c
                            acc += d * d / (var0 + e * e)
                out[h, r, g] = -0.5 * acc / temper


@njit(cache=True, error_model="numpy")
def _bilinear_curves(
    flat: np.ndarray,
    base_a: np.ndarray,
    base_b: np.ndarray,
    wp: np.ndarray,
    ia: np.ndarray,
    wx: np.ndarray,
    valid: np.ndarray,
    out: np.ndarray,
) -> None:
    """out[c, g, j, n]: the library curves ``flat`` (c, p·K·S) interpolated bilinearly between
    the two (position, sensor) rows starting at ``base_a``/``base_b`` (g, J), weights 1 − wp
    and wp, and between samples ia and ia + 1 (g, N), weights 1 − wx and wx; 0 where not
    ``valid`` (g, J, N). float32, the four terms added in a fixed order."""
    n_c, n_g, n_j, n_n = out.shape
    one = np.float32(1.0)
    for c in range(n_c):
        for g in range(n_g):
            for j in range(n_j):
                a = base_a[g, j]
                b = base_b[g, j]
                w1 = wp[g, j]
                w0 = one - w1
                for n in range(n_n):
                    if not valid[g, j, n]:
                        out[c, g, j, n] = 0.0
                        continue
                    i = ia[g, n]
                    x1 = wx[g, n]
                    x0 = one - x1
                    v = flat[c, a + i] * (x0 * w0)
                    v += flat[c, a + i + 1] * (x1 * w0)
                    v += flat[c, b + i] * (x0 * w1)
                    v += flat[c, b + i + 1] * (x1 * w1)
                    out[c, g, j, n] = v


@njit(cache=True, error_model="numpy")
def _bilinear_loglik(
    curves_t: np.ndarray,
    base_a: np.ndarray,
    base_b: np.ndarray,
    wp: np.ndarray,
    ia: np.ndarray,
    wx: np.ndarray,
    valid: np.ndarray,
    measured: np.ndarray,
    var0: np.float32,
    err: np.float32,
    temper: float,
    out: np.ndarray,
) -> None:
    """out[c, g]: :func:`_tempered_loglik` of the curves :func:`_bilinear_curves` would make
    from ``curves_t`` (p·K·S, c: the library curves transposed, so that one sample of every
    curve is contiguous), in one pass and without writing the curves. The float32 operations
    of each curve's terms and their float64 sum are those of the two kernels, in the same
    order (so the same numbers); the loop over curves is innermost, where it vectorises. The
    first stage of an impact's match scores every native curve at every alignment and keeps
    only a few alignments."""
    n_c = curves_t.shape[1]
    n_g, n_j = base_a.shape
    n_n = ia.shape[1]
    one = np.float32(1.0)
    acc = np.empty(n_c)
    for g in range(n_g):
        acc[:] = 0.0
        for j in range(n_j):
            a = base_a[g, j]
            b = base_b[g, j]
            w1 = wp[g, j]
            w0 = one - w1
            for n in range(n_n):
                if not valid[g, j, n]:
                    continue
                i = ia[g, n]
                x1 = wx[g, n]
                x0 = one - x1
                wa0 = x0 * w0
                wa1 = x1 * w0
                wb0 = x0 * w1
                wb1 = x1 * w1
                m = measured[j, n]
                ra0 = curves_t[a + i]
                ra1 = curves_t[a + i + 1]
                rb0 = curves_t[b + i]
                rb1 = curves_t[b + i + 1]
                for c in range(n_c):
                    v = ra0[c] * wa0
                    v += ra1[c] * wa1
                    v += rb0[c] * wb0
                    v += rb1[c] * wb1
                    e = err * v
                    d = m - v
                    acc[c] += d * d / (var0 + e * e)
        for c in range(n_c):
            out[c, g] = -0.5 * acc[c] / temper


@njit(cache=True, error_model="numpy", fastmath={"reassoc", "nsz", "contract"})
def _mixed_loglik(
    curves: np.ndarray,
    index: np.ndarray,
    weight: np.ndarray,
    valid: np.ndarray,
    measured: np.ndarray,
    var0: np.float32,
    err: np.float32,
    temper: float,
    out: np.ndarray,
) -> None:
    """out[h, r, g]: :func:`_tempered_loglik` of the fine hypotheses' curves, each the sparse
    mix Σ_q weight[h, q] · curves[index[h, q], r, g] of the native curves (c, r, g, J, N),
    without making them. A sensor's terms are summed in float32 (reassociated, so that the
    sum over samples vectorises), the sensors' sums in float64: the numbers are those of the
    dense formula to float32 rounding (~1e-7 relative)."""
    _, n_r, n_g, n_j, n_n = curves.shape
    n_h, n_m = index.shape
    vals = np.empty(n_n, np.float32)
    zero = np.float32(0.0)
    for h in range(n_h):
        for r in range(n_r):
            for g in range(n_g):
                acc = 0.0
                for j in range(n_j):
                    vals[:] = zero
                    for q in range(n_m):
                        w = weight[h, q]
                        if w != zero:
                            row = curves[index[h, q], r, g, j]
                            for n in range(n_n):
                                vals[n] += w * row[n]
                    part = zero
                    for n in range(n_n):
                        v = vals[n]
                        e = err * v
                        d = measured[j, n] - v
                        term = d * d / (var0 + e * e)
                        part += term if valid[g, j, n] else zero
                    acc += float(part)
                out[h, r, g] = -0.5 * acc / temper


def _logsumexp(x: np.ndarray, axis: int) -> np.ndarray:
    """log Σ exp(x) along ``axis`` (scipy's without its per-call overhead; −inf rows stay
    −inf)."""
    top = np.max(x, axis=axis, keepdims=True)
    top = np.where(np.isfinite(top), top, 0.0)
    with np.errstate(divide="ignore"):
        return np.log(np.sum(np.exp(x - top), axis=axis)) + np.squeeze(top, axis=axis)
