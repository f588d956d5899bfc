"""The estimate's compiled kernels against the plain array formulas they replace."""

from __future__ import annotations

import numpy as np

from detector.estimate import _bilinear_curves, _tempered_loglik


def test_tempered_loglik_is_the_gaussian_model() -> None:
    rng = np.random.default_rng(5)
    curves = rng.normal(0, 20, (3, 2, 7, 4, 50)).astype(np.float32)
    measured = rng.normal(0, 20, (4, 50)).astype(np.float32)
    valid = rng.random((7, 4, 50)) > 0.2
    var0, err, temper = np.float32(0.6), np.float32(0.08), 120.0
    out = np.empty((3, 2, 7))
    _tempered_loglik(curves, measured, valid, var0, err, temper, out)
    r2 = (measured - curves) ** 2 / (var0 + (err * curves) ** 2) * valid[None, None]
    expected = -0.5 * r2.sum(axis=(-1, -2), dtype=np.float64) / temper
    np.testing.assert_allclose(out, expected, rtol=1e-6)


def test_bilinear_curves_interpolate_in_position_and_sample() -> None:
    rng = np.random.default_rng(6)
    n_c, n_rows, n_x, n_g, n_j, n_n = 3, 5, 40, 6, 4, 30
    flat = rng.normal(0, 10, (n_c, n_rows * n_x)).astype(np.float32)
    row_a = rng.integers(0, n_rows - 1, (n_g, n_j))
    wp = rng.random((n_g, n_j)).astype(np.float32)
    ia = rng.integers(0, n_x - 1, (n_g, n_n))
    wx = rng.random((n_g, n_n)).astype(np.float32)
    valid = rng.random((n_g, n_j, n_n)) > 0.1
    out = np.empty((n_c, n_g, n_j, n_n), dtype=np.float32)
    _bilinear_curves(flat, row_a * n_x, (row_a + 1) * n_x, wp, ia, wx, valid, out)
    curves = flat.reshape(n_c, n_rows, n_x).astype(np.float64)
    for c, g, j, n in np.ndindex(out.shape):
        ra, i, p, x = row_a[g, j], ia[g, n], wp[g, j], wx[g, n]
        at_a = (1 - x) * curves[c, ra, i] + x * curves[c, ra, i + 1]
        at_b = (1 - x) * curves[c, ra + 1, i] + x * curves[c, ra + 1, i + 1]
        expected = ((1 - p) * at_a + p * at_b) if valid[g, j, n] else 0.0
        assert abs(out[c, g, j, n] - expected) <= 1e-5 * (1 + abs(expected))
