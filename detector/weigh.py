"""Weigh-in-motion: the quasi-static pad loads of every wheel, fitted jointly.

Model (docs/detector.md, "Quasi-static model"). The pad force at sensor j (track coordinate
q_j, on rail r_j) is

    F_j(t) = g_j · Σ_k P_k · S(u_k(t) − q_j) + c_j + d_j · (t − t_mid) + dynamic part,

summed over the wheels k on rail r_j, where u_k(t) = s(t) − b_k is where wheel k is
(:mod:`detector.speed`), P_k its static wheel load, S the track's influence line of pad force
for a moving unit load, g_j the channel's response (calibration and support, about 1), and
c_j + d_j·t its offset and drift.

The influence line is not taken from a model of the track: it is fitted from the pass itself, as
a cubic B-spline on [−L, L] (knots every ``knot_m`` near the load, coarser in the tails), free in
shape but for one constraint that fixes the scale between S and the loads:

    ∫ S(ξ) dξ = a   (a = sleeper spacing).

This holds for any track whose sleepers carry the whole load (static equilibrium: the pad forces
of all sleepers add up to the load, Σ_j S(x − x_j) = 1 for every x; integrate over one bay), at
any speed in the steady state (the rail's inertia forces integrate to zero over a passage). It
is checked against the simulator's static solve of the track in the tests. Equal g_j would make
every sensor share S; the g_j are free and normalised to a median of 1, so that gain errors and
a sensor under a badly supported sleeper do not bias the loads.

Offset and drift come first, from each channel's quiet samples (no wheel within ``quiet_m``:
before the train, after it, in long gaps), so that the shape's tails cannot lean on them; a
channel with too few (a short quiet recording) takes its offset a little nearer the wheels
(``near_quiet_m``), and a drift comes with its standard error (:func:`quiet_baseline`). The fit
then alternates least-squares steps: (A) loads (first round); (B) each channel's g; (C) loads and
the shape's α, β together (Gauss–Newton); (D) the axle offsets b_k (Gauss–Newton on S');
then (E) the loads of each rail are scaled so that the model's impulse ∫F dt over the pass
equals the measured one (the identity above makes the impulse exact whatever the shape; the
fitted shape only shares it out among the wheels). Samples
the dynamic part dominates (impacts: residual beyond ``outlier_sigma`` robust σ) get zero
weight after the second round, as do clipped samples throughout.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from detector.speed import Trajectory

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True)
class InfluenceLine:
    """The fitted influence line S(ξ) of pad force per newton of wheel load [-].

    S(ξ) = a (α² + β²) / (4α) · e^(−α|ξ|) (cos β|ξ| + (α/β) sin β|ξ|), whose integral is the
    sleeper spacing a for any α, β > 0 (:func:`shape`). ``xi_m`` is the distance of the wheel
    past the sensor along the travel [m].
    """

    alpha_per_m: float
    beta_per_m: float
    spacing_m: float
    reach_m: float

    def __call__(self, xi_m: FloatArray) -> FloatArray:
        return shape(
            np.asarray(xi_m, dtype=float),
            self.alpha_per_m,
            self.beta_per_m,
            self.spacing_m,
            self.reach_m,
        )

    def derivative(self, xi_m: FloatArray) -> FloatArray:
        """dS/dξ [1/m]."""
        return shape_derivative(
            np.asarray(xi_m, dtype=float),
            self.alpha_per_m,
            self.beta_per_m,
            self.spacing_m,
            self.reach_m,
        )

    def sampled(self, step_m: float = 0.01) -> tuple[FloatArray, FloatArray]:
        """(ξ [m], S(ξ)) on a regular grid, for plots and for fast interpolation."""
        xi = np.arange(-self.reach_m, self.reach_m + 0.5 * step_m, step_m)
        return xi, self(xi)

    @property
    def peak(self) -> float:
        """S(0): the share of a wheel's load on the sleeper it stands on."""
        a, b = self.alpha_per_m, self.beta_per_m
        return self.spacing_m * (a * a + b * b) / (4.0 * a)


def shape(xi: FloatArray, alpha: float, beta: float, spacing: float, reach: float) -> FloatArray:
    """Influence line of pad force of a beam on a two-parameter foundation, ∫S dξ = a.

    S(ξ) = a (α² + β²)/(4α) · e^(−α|ξ|)(cos β|ξ| + (α/β) sin β|ξ|): the deflection line of a
    beam on a Pasternak (two-parameter) foundation, Kerr (1964), "Elastic and viscoelastic
    foundation models", J. Appl. Mech. 31(3), doi:10.1115/1.3629667; α = β is the Winkler beam
    (Hetényi 1946). Smooth at ξ = 0; zero beyond ``reach`` [m]. It fits the simulator's static
    solve of the track within 0.6 % of its peak (docs/detector.md).
    """
    z = np.abs(xi)
    amp = spacing * (alpha * alpha + beta * beta) / (4.0 * alpha)
    out = amp * np.exp(-alpha * z) * (np.cos(beta * z) + (alpha / beta) * np.sin(beta * z))
    return np.where(z < reach, out, 0.0)


def shape_derivative(
    xi: FloatArray, alpha: float, beta: float, spacing: float, reach: float
) -> FloatArray:
    """dS/dξ of :func:`shape` [1/m]."""
    z = np.abs(xi)
    amp = spacing * (alpha * alpha + beta * beta) / (4.0 * alpha)
    # d/dz [e^(−αz)(cos βz + (α/β) sin βz)] = −(α² + β²)/β · e^(−αz) sin βz
    dz = -amp * (alpha * alpha + beta * beta) / beta * np.exp(-alpha * z) * np.sin(beta * z)
    return np.where(z < reach, np.sign(xi) * dz, 0.0)


@dataclass(frozen=True)
class WeighResult:
    """The fitted quasi-static model (internal to the analysis)."""

    loads_n: FloatArray  # (n_axles, 2): static wheel load, columns left rail, right rail
    load_error_n: FloatArray  # (n_axles, 2): standard error from the fit's residual
    gain: FloatArray  # (n_channels,)
    gain_error: FloatArray
    offset_n: FloatArray  # c_j at t = 0 [N]
    drift_n_per_s: FloatArray
    drift_error_n_per_s: FloatArray  # standard error of d_j (∞: not fitted)
    influence: InfluenceLine
    offsets_m: FloatArray  # refined axle offsets b_k
    residual_n: FloatArray  # robust σ of each channel's residual (slow rate) [N]


@dataclass
class _Pairs:
    """Every (channel, wheel, sample) where the wheel is within reach of the channel."""

    row: IntArray  # index into the flattened (channel, sample) rows
    wheel: IntArray  # k * 2 + rail
    axle: IntArray
    xi: FloatArray


def _windows(
    s_t: FloatArray, offsets: FloatArray, q: FloatArray, reach: float
) -> tuple[IntArray, IntArray]:
    """First and end sample (lo, hi) of each (channel, axle) where the axle is within ``reach``
    of the channel: s_t[lo:hi] lies in (b + q − reach, b + q + reach); shape (n_ch, n_ax)."""
    centre = offsets[None, :] + q[:, None]
    lo = np.searchsorted(s_t, (centre - reach).ravel(), side="right").reshape(centre.shape)
    hi = np.searchsorted(s_t, (centre + reach).ravel(), side="left").reshape(centre.shape)
    return lo.astype(np.int64), np.maximum(hi, lo).astype(np.int64)


def _pairs(
    s_t: FloatArray,
    offsets: FloatArray,
    q: FloatArray,
    rail_idx: IntArray,
    channels: IntArray,
    reach: float,
) -> _Pairs:
    """The pairs, channel by channel and axle by axle (vectorised: no loop over either)."""
    m = len(s_t)
    lo, hi = _windows(s_t, offsets, q[channels], reach)
    counts = (hi - lo).ravel()
    total = int(counts.sum())
    n_ax = len(offsets)
    ch = np.repeat(np.repeat(channels, n_ax), counts)
    ax = np.repeat(np.tile(np.arange(n_ax, dtype=np.int64), len(channels)), counts)
    first = np.cumsum(counts) - counts
    idx = np.arange(total, dtype=np.int64) + np.repeat(lo.ravel() - first, counts)
    return _Pairs(ch * m + idx, 2 * ax + rail_idx[ch], ax, s_t[idx] - offsets[ax] - q[ch])


def _model_rows(pairs: _Pairs, values: FloatArray, n_rows: int) -> FloatArray:
    return np.asarray(np.bincount(pairs.row, weights=values, minlength=n_rows), dtype=np.float64)


def _weighted(
    pairs: _Pairs, values: FloatArray, cols: IntArray, n_cols: int, sqrt_w: FloatArray, n_rows: int
) -> sp.csr_matrix:
    """√w·A for the sparse design matrix A with one entry per pair (built once, CSR)."""
    return sp.csr_matrix((values * sqrt_w[pairs.row], (pairs.row, cols)), shape=(n_rows, n_cols))


def _solve(n: FloatArray, rhs: FloatArray) -> FloatArray:
    n = n + 1e-10 * np.diag(np.maximum(np.diag(n), 1e-30))
    return np.asarray(np.linalg.lstsq(n, rhs, rcond=None)[0])


def _normal_solve(b: sp.csr_matrix, yw: FloatArray) -> FloatArray:
    """Least squares of √w·A·x ≈ √w·y from its normal equations (b = √w·A, yw = √w·y)."""
    bt = b.T.tocsr()
    return _solve((bt @ b).toarray(), bt @ yw)


def _shape_terms(
    xi: FloatArray, alpha: float, beta: float, spacing: float, reach: float
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """S, ∂S/∂α, ∂S/∂β and dS/dξ of :func:`shape`, sharing one exp, sin and cos."""
    z = np.abs(xi)
    inside = z < reach
    amp = spacing * (alpha * alpha + beta * beta) / (4.0 * alpha)
    e = np.exp(-alpha * z) * inside
    c, s_ = np.cos(beta * z), np.sin(beta * z)
    ratio = alpha / beta
    s_val = amp * e * (c + ratio * s_)
    a2b2 = alpha * alpha + beta * beta
    d_alpha = (2.0 * alpha / a2b2 - 1.0 / alpha) * s_val + amp * e * (
        -z * (c + ratio * s_) + s_ / beta
    )
    d_beta = (2.0 * beta / a2b2) * s_val + amp * e * (
        -z * s_ + ratio * z * c - (alpha / (beta * beta)) * s_
    )
    d_xi = np.sign(xi) * (-amp * a2b2 / beta) * e * s_
    return s_val, d_alpha, d_beta, d_xi


def quiet_baseline(
    slow: FloatArray,
    t: FloatArray,
    s_t: FloatArray,
    offsets: FloatArray,
    q: FloatArray,
    weight: FloatArray,
    quiet_m: float,
    near_quiet_m: float | None = None,
    min_samples: int = 10,
) -> tuple[FloatArray, FloatArray, NDArray[np.bool_], FloatArray]:
    """Offset at t = 0 [N] and drift [N/s] of each channel from its quiet samples.

    Quiet: no wheel within ``quiet_m`` of the sensor (before the train arrives, after it has
    gone, in long gaps). A straight line through them; the offset alone (no drift, the median)
    when they span less than a fifth of the pass. A channel with fewer than ``min_samples`` of
    them (a short quiet recording: with 2 m before and after the train, the sensors in the
    middle of a 5 m zone are never 4.5 m from every wheel) takes the samples with no wheel
    within ``near_quiet_m`` instead (a wheel's pad force there is ≈ 0.1 % of its load); it
    counts as without quiet samples (``has_quiet`` False: left out of the loads' impulse,
    :func:`fit_quasi_static` step E). Returns (offset, drift, has_quiet, drift_error): the
    drift's standard error [N/s] from the line's robust residual (∞ where no drift is fitted),
    so that a line through a handful of samples at one end is not taken for a drift.
    """
    n_ch, m = slow.shape
    off = np.zeros(n_ch)
    drift = np.zeros(n_ch)
    drift_err = np.full(n_ch, np.inf)
    has = np.zeros(n_ch, dtype=bool)
    span = float(t[-1] - t[0])
    distances = [quiet_m] if near_quiet_m is None else [quiet_m, near_quiet_m]
    windows = [_windows(s_t, offsets, q, d) for d in distances]
    for j in range(n_ch):
        ok = np.zeros(m, dtype=bool)
        tier = -1
        for level, (lo, hi) in enumerate(windows):
            cover = np.zeros(m + 1, dtype=np.int64)
            np.add.at(cover, lo[j], 1)
            np.add.at(cover, hi[j], -1)
            ok = (np.cumsum(cover[:m]) == 0) & (weight[j] > 0)
            if int(ok.sum()) >= min_samples:
                tier = level
                break
        if tier < 0:
            continue
        has[j] = tier == 0
        tt, yy = t[ok], slow[j, ok]
        if float(tt.max() - tt.min()) > 0.2 * span:
            d, c = np.polyfit(tt, yy, 1)
            resid = yy - (c + d * tt)
            sigma = max(1.4826 * float(np.median(np.abs(resid))), 1.0)
            drift_err[j] = sigma / float(np.sqrt(np.sum((tt - tt.mean()) ** 2)))
        else:
            d, c = 0.0, float(np.median(yy))
        off[j], drift[j] = c, d
    return off, drift, has, drift_err


def fit_quasi_static(
    slow: FloatArray,
    t: FloatArray,
    q: FloatArray,
    rails: list[str],
    fit_channels: NDArray[np.bool_],
    weight: FloatArray,
    trajectory: Trajectory,
    spacing_m: float,
    *,
    reach_m: float = 4.5,
    quiet_m: float = 4.5,
    iterations: int = 6,
    outlier_sigma: float = 5.0,
    low_response: float = 0.5,
    near_quiet_m: float | None = 4.0,
) -> WeighResult:
    """Fit the quasi-static model to the slow loads (see the module docstring).

    Parameters
    ----------
    slow
        Calibrated loads at the slow rate, (n_channels, n) [N].
    t
        Times of the slow samples [s].
    q
        Travel coordinate of each channel [m].
    rails
        Rail of each channel.
    fit_channels
        Channels whose loads and shape count (dead ones do not; every channel gets its g).
    weight
        Weight of each slow sample (0 for clipped samples), (n_channels, n).
    trajectory
        The train's travel (:func:`detector.speed.fit_trajectory`).
    spacing_m
        Sleeper spacing a [m]: the integral of S.
    reach_m
        Distance beyond which S is taken as zero [m].
    quiet_m
        A sensor is quiet when no wheel is nearer than this [m] (:func:`quiet_baseline`).
    near_quiet_m
        The offset of a channel with too few quiet samples comes from those with no wheel
        nearer than this [m] (None: such a channel keeps offset 0).
    iterations
        Rounds of the steps.
    outlier_sigma
        Samples whose residual exceeds this many robust σ are dropped after the second round.
    low_response
        Channels whose g falls below this take no part in the loads and the shape.
    """
    n_ch, m = slow.shape
    n_ax = len(trajectory.offsets_m)
    rail_idx = np.array([0 if r == "left" else 1 for r in rails], dtype=np.int64)
    s_t = np.asarray(trajectory.spline(t))
    if np.any(np.diff(s_t) <= 0):  # the train must move forwards over the slow samples
        s_t = np.maximum.accumulate(s_t + 1e-9 * np.arange(m))
    offsets = trajectory.offsets_m.copy()
    off, drift, has_quiet, drift_err = quiet_baseline(
        slow, t, s_t, offsets, q, weight, quiet_m, near_quiet_m
    )
    meas = slow - off[:, None] - drift[:, None] * t[None, :]
    y = meas.reshape(-1)
    alpha, beta = 1.2, 1.2
    gain = np.ones(n_ch)
    gain_err = np.full(n_ch, np.inf)
    loads = np.zeros(2 * n_ax)
    w_all = weight.copy()
    all_ch = np.arange(n_ch, dtype=np.int64)
    n_rows = n_ch * m
    n_w = 2 * n_ax
    residual_sigma = np.full(n_ch, np.inf)
    shape_ok = fit_channels.copy()

    def sqrt_weights() -> FloatArray:
        return np.sqrt((w_all * shape_ok[:, None]).reshape(-1) + 1e-12)

    for it in range(iterations):
        pairs = _pairs(s_t, offsets, q, rail_idx, all_ch, reach_m)
        ch_of_pair = pairs.row // m
        sv, ds_a, ds_b, _ = _shape_terms(pairs.xi, alpha, beta, spacing_m, reach_m)
        if it == 0:  # (A) loads
            sw = sqrt_weights()
            b_load = _weighted(pairs, gain[ch_of_pair] * sv, pairs.wheel, n_w, sw, n_rows)
            loads = _normal_solve(b_load, sw * y)
        # (B) each channel's response g_j
        model = _model_rows(pairs, loads[pairs.wheel] * sv, n_rows).reshape(n_ch, m)
        den = np.sum(w_all * model**2, axis=1)
        num = np.sum(w_all * model * meas, axis=1)
        for j in all_ch:
            if den[j] <= 0:
                continue
            wj = w_all[j]
            gain[j] = float(num[j]) / float(den[j])
            r = meas[j] - gain[j] * model[j]
            sig = 1.4826 * float(np.median(np.abs(r[wj > 0]))) if np.any(wj > 0) else np.inf
            residual_sigma[j] = sig
            gain_err[j] = sig / np.sqrt(den[j])
        healthy = fit_channels & (gain > low_response)
        if np.any(healthy):
            med = float(np.median(gain[healthy]))
            if med > 0:
                gain /= med
                gain_err /= med
                loads *= med
        shape_ok = fit_channels & (gain > low_response)
        sw = sqrt_weights()
        yw = sw * y
        g_pair = gain[ch_of_pair]
        gp = g_pair * loads[pairs.wheel]
        # (C) loads and the shape α, β together: one Gauss-Newton step (∫S = a throughout),
        # y ≈ a_load·P + J·(δα, δβ) with J at the current loads; normal equations by blocks
        b_load = _weighted(pairs, g_pair * sv, pairs.wheel, n_w, sw, n_rows)
        jac = np.column_stack(
            [sw * _model_rows(pairs, gp * ds_a, n_rows), sw * _model_rows(pairs, gp * ds_b, n_rows)]
        )
        bt = b_load.T.tocsr()
        nmat = np.zeros((n_w + 2, n_w + 2))
        nmat[:n_w, :n_w] = (bt @ b_load).toarray()
        cross = bt @ jac
        nmat[:n_w, n_w:] = cross
        nmat[n_w:, :n_w] = cross.T
        nmat[n_w:, n_w:] = jac.T @ jac
        sol = _solve(nmat, np.concatenate([bt @ yw, jac.T @ yw]))
        loads = sol[:n_w]
        alpha = float(np.clip(alpha + np.clip(sol[-2], -0.3, 0.3), 0.2, 10.0))
        beta = float(np.clip(beta + np.clip(sol[-1], -0.3, 0.3), 0.2, 10.0))
        # (D) axle offsets (a wheel pair shares its axle's offset)
        last = it == iterations - 1
        if last and it != 1:
            break
        sv, _, _, dv = _shape_terms(pairs.xi, alpha, beta, spacing_m, reach_m)
        gp = g_pair * loads[pairs.wheel]
        r = y - _model_rows(pairs, gp * sv, n_rows)
        if not last:
            b_off = _weighted(pairs, -gp * dv, pairs.axle, n_ax, sw, n_rows)
            step_b = _normal_solve(b_off, sw * r)
            offsets = offsets + np.clip(step_b, -0.2, 0.2)
        if it == 1:  # from now on, impacts do not pull the quasi-static fit
            r2 = r.reshape(n_ch, m)
            for j in all_ch:
                ok = weight[j] > 0
                if not np.any(ok):
                    continue
                sig = 1.4826 * float(np.median(np.abs(r2[j][ok])))
                w_all[j] = weight[j] * (np.abs(r2[j]) <= outlier_sigma * max(sig, 1.0))
    # (E) impulse: per rail, the loads are scaled so that the model's impulse (∫ over the
    # pass) equals the measured one on every responsive channel, with nominal calibration
    # (g = 1): Σ_j ∫(F_j − c_j − d_j t) dt = Σ_k P_k a / v_k · (number of sensors) holds
    # whatever the exact shape of S, and wherever the load goes among the instrumented
    # sleepers (a voided one passes its share to its neighbours).
    pairs = _pairs(s_t, offsets, q, rail_idx, all_ch, reach_m)
    sv = shape(pairs.xi, alpha, beta, spacing_m, reach_m)
    model = _model_rows(pairs, loads[pairs.wheel] * sv, n_rows).reshape(n_ch, m)
    mask = weight > 0
    responsive = (gain > 0.02) & (gain > 5.0 * gain_err) & has_quiet
    for rr in (0, 1):
        sel = responsive & (rail_idx == rr)
        if not np.any(sel):
            continue
        num_r = float(np.sum(meas[sel] * mask[sel]))
        den_r = float(np.sum(model[sel] * mask[sel]))
        if den_r > 0 and num_r > 0:
            loads.reshape(n_ax, 2)[:, rr] *= num_r / den_r
    # standard errors of the loads from the normal matrix of step (A)
    ch_of_pair = pairs.row // m
    sw = np.sqrt((w_all * shape_ok[:, None]).reshape(-1))
    b_load = _weighted(pairs, gain[ch_of_pair] * sv, pairs.wheel, n_w, sw, n_rows)
    nmat = (b_load.T.tocsr() @ b_load).toarray()
    good_sig = residual_sigma[np.isfinite(residual_sigma) & shape_ok]
    sig = float(np.median(good_sig)) if good_sig.size else 0.0
    cov_diag = np.diag(np.linalg.pinv(nmat)) * sig**2
    return WeighResult(
        loads_n=loads.reshape(n_ax, 2),
        load_error_n=np.sqrt(np.maximum(cov_diag, 0.0)).reshape(n_ax, 2),
        gain=gain,
        gain_error=gain_err,
        offset_n=off,
        drift_n_per_s=drift,
        drift_error_n_per_s=drift_err,
        influence=InfluenceLine(alpha, beta, spacing_m, reach_m),
        offsets_m=offsets,
        residual_n=residual_sigma,
    )
