"""The estimate's compiled kernels against the plain array formulas they replace."""

from __future__ import annotations

import numpy as np
from scipy.special import logsumexp

from detector.estimate import (
    _bilinear_curves,
    _bilinear_loglik,
    _Hypotheses,
    _logsumexp,
    _mixed_loglik,
    _tempered_loglik,
)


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


def test_bilinear_loglik_scores_the_curves_without_making_them() -> None:
    """The fused first-stage kernel gives exactly (bit for bit) the log-likelihood of the
    curves the two kernels make and score, invalid samples left out."""
    rng = np.random.default_rng(7)
    n_c, n_rows, n_x, n_g, n_j, n_n = 5, 6, 50, 9, 4, 40
    flat = rng.normal(0, 10, (n_c, n_rows * n_x)).astype(np.float32)
    row_a = rng.integers(0, n_rows - 1, (n_g, n_j))
    base_a, base_b = row_a * n_x, (row_a + 1) * n_x
    wp = rng.random((n_g, n_j)).astype(np.float32)
    ia = rng.integers(0, n_x - 1, (n_g, n_n))
    wx = rng.random((n_g, n_n)).astype(np.float32)
    valid = rng.random((n_g, n_j, n_n)) > 0.15
    measured = rng.normal(0, 10, (n_j, n_n)).astype(np.float32)
    var0, err, temper = np.float32(0.7), np.float32(0.12), 120.0
    curves = np.empty((n_c, n_g, n_j, n_n), dtype=np.float32)
    _bilinear_curves(flat, base_a, base_b, wp, ia, wx, valid, curves)
    expected = np.empty((n_c, 1, n_g))
    _tempered_loglik(curves[:, None], measured, valid, var0, err, temper, expected)
    fused = np.empty((n_c, n_g))
    flat_t = np.ascontiguousarray(flat.T)
    _bilinear_loglik(flat_t, base_a, base_b, wp, ia, wx, valid, measured, var0, err, temper, fused)
    np.testing.assert_array_equal(fused, expected[:, 0])
    assert np.all(fused < 0)


def test_mixed_loglik_is_the_dense_mix_scored() -> None:
    """The second-stage kernel (sparse mix of the native curves, scored without making the
    fine curves) against the dense product and the Gaussian model, to float32 rounding; a
    hypothesis mixing nothing is the healthy (zero) curve."""
    rng = np.random.default_rng(8)
    n_c, n_r, n_g, n_j, n_n = 7, 2, 5, 4, 60
    curves = rng.normal(0, 15, (n_c, n_r, n_g, n_j, n_n)).astype(np.float32)
    mix = np.zeros((9, n_c))
    for h in range(1, 9):  # row 0 healthy; the others mix one to three native curves
        cols = rng.choice(n_c, size=1 + h % 3, replace=False)
        mix[h, cols] = rng.random(len(cols))
    hyp = _Hypotheses(["healthy"] + ["scale"] * 8, np.zeros(9), np.zeros(9), np.zeros(9), mix)
    assert hyp.mix_index.shape == (9, 3)
    measured = rng.normal(0, 15, (n_j, n_n)).astype(np.float32)
    valid = rng.random((n_g, n_j, n_n)) > 0.2
    var0, err, temper = np.float32(0.9), np.float32(0.12), 120.0
    out = np.empty((9, n_r, n_g))
    _mixed_loglik(curves, hyp.mix_index, hyp.mix_weight, valid, measured, var0, err, temper, out)
    fine = np.einsum("hc,crgjn->hrgjn", mix, curves.astype(np.float64))
    r2 = (measured - fine) ** 2 / (var0 + (err * fine) ** 2) * valid[None, None]
    expected = -0.5 * r2.sum(axis=(-1, -2)) / temper
    np.testing.assert_allclose(out, expected, rtol=1e-5)
    healthy = -0.5 * ((measured**2 / var0) * valid).sum(axis=(-1, -2)) / temper
    np.testing.assert_allclose(out[0], np.broadcast_to(healthy, (n_r, n_g)), rtol=1e-5)


def test_logsumexp_matches_scipy_and_keeps_minus_infinity() -> None:
    rng = np.random.default_rng(9)
    x = rng.normal(0, 300, (6, 4, 11))
    x[2, 1] = -np.inf
    for axis in (1, 2):
        np.testing.assert_allclose(_logsumexp(x, axis=axis), logsumexp(x, axis=axis))
    assert _logsumexp(x, axis=2)[2, 1] == -np.inf
