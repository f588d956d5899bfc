"""Estimate: the height posterior as a distribution.

A continuous CDF of the height from the fine hypotheses' posterior weights (:func:`_cdf`), a
piecewise-linear CDF evaluated anywhere (:func:`cdf_at`), and the model discrepancy in height
added to it (:func:`with_discrepancy`, Kennedy & O'Hagan 2001). Part of
:mod:`detector.estimate`, which re-exports the public names.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray
from scipy.special import ndtr

from detector.estimate_types import EstimateConfig

FloatArray = NDArray[np.float64]


def _cdf(heights: FloatArray, weights: FloatArray, step: float) -> tuple[FloatArray, FloatArray]:
    """A continuous CDF of the height: each fine hypothesis's mass spread over its cell
    (height ± step/2, the healthy wheel's and any 0 a point mass at 0)."""
    order = np.argsort(heights, kind="stable")
    h, w = heights[order], weights[order]
    uniq, inv = np.unique(np.round(h, 9), return_inverse=True)
    mass = np.bincount(inv, weights=w)
    edges = [0.0]
    cdf = [0.0]
    acc = 0.0
    for x, m in zip(uniq, mass, strict=True):
        if x <= 0:
            acc += m
            cdf[-1] = acc
            continue
        lo, hi = max(edges[-1], x - step / 2), x + step / 2
        if lo > edges[-1]:
            edges.append(lo)
            cdf.append(acc)
        acc += m
        edges.append(hi)
        cdf.append(acc)
    e, c = np.array(edges), np.minimum(np.array(cdf), 1.0)
    # np.interp on cdf needs increasing x: nudge flat stretches
    c = np.maximum.accumulate(c + 1e-12 * np.arange(len(c)))
    return e, c


def cdf_at(edges: FloatArray, cdf: FloatArray, x: FloatArray) -> FloatArray:
    """A piecewise-linear CDF (``edges`` non-decreasing, a repeated edge a jump) at ``x``: the
    mass at or below each x."""
    x = np.asarray(x, dtype=float)
    i = np.searchsorted(edges, x, side="right")
    inner = (i > 0) & (i < len(edges))
    j = np.clip(i, 1, len(edges) - 1)
    e0, e1 = edges[j - 1], edges[j]
    span = np.where(e1 > e0, e1 - e0, 1.0)
    t = np.where(e1 > e0, (x - e0) / span, 1.0)
    mid = cdf[j - 1] + (cdf[j] - cdf[j - 1]) * np.clip(t, 0.0, 1.0)
    return np.where(inner, mid, np.where(i == 0, 0.0, cdf[-1]))


def with_discrepancy(
    edges: FloatArray, cdf: FloatArray, speed_kmh: float, cfg: EstimateConfig
) -> tuple[FloatArray, FloatArray]:
    """The height distribution with the model discrepancy added (Kennedy & O'Hagan 2001,
    doi:10.1111/1467-9868.00294, in height): a defect whose library height is h' has the true
    height h = h' + δ, δ ~ N(0, σ_δ(h', v)²) (``EstimateConfig.discrepancy_sigma_mm``), truncated
    to h ≥ 0. The mass at 0 (a healthy wheel: no defect, so no defect height to be wrong about)
    is kept. Returns the new (edges, cdf) on a grid of ``discrepancy_step_mm``."""
    if cfg.discrepancy_mm <= 0 and cfg.discrepancy_relative <= 0:
        return edges, cdf
    step = cfg.discrepancy_step_mm
    # the support: beyond the height below which all but 1e-6 of the mass lies, and in bins
    # holding less than 1e-9, nothing counts (P(h > x) moves by < 1e-6)
    i_top = min(int(np.searchsorted(cdf, cdf[-1] - 1e-6)), len(edges) - 1)
    top = max(float(edges[i_top]), step)
    p0 = float(cdf_at(edges, cdf, np.array([0.0]))[0])
    n_in = max(1, int(math.ceil(top / step)))
    b_in = np.arange(n_in + 1, dtype=np.float64) * step
    mass = np.diff(cdf_at(edges, cdf, b_in))
    keep = mass > 1e-9
    centre = (0.5 * (b_in[1:] + b_in[:-1]))[keep]
    mass = mass[keep]
    if not len(mass):
        return edges, cdf
    sig = np.maximum(cfg.discrepancy_sigma_mm(centre, speed_kmh), 1e-6)
    n_out = n_in + int(math.ceil(5.0 * float(sig.max()) / step)) + 1
    b_out = np.arange(n_out + 1, dtype=np.float64) * step
    phi = ndtr((b_out[:, None] - centre[None, :]) / sig[None, :])  # (out edges, in bins)
    kernel = np.diff(phi, axis=0) / np.maximum(1.0 - phi[0][None, :], 1e-12)
    out = kernel @ mass
    new_cdf = p0 + np.concatenate([[0.0], np.cumsum(out)])
    new_cdf = np.minimum(np.maximum.accumulate(new_cdf + 1e-12 * np.arange(len(new_cdf))), 1.0)
    return b_out, new_cdf
