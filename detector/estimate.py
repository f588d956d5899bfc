"""Estimate: a wheel's defect and scale height from its impact signatures and the library.

For every wheel of a :class:`~detector.analysis.PassAnalysis`, the measured signature of each of
its impacts (the dynamic pad force at the nearest sensors, :class:`~detector.impacts.
ImpactSignature`) is compared with the library's prediction for every hypothesis — healthy, a
scale of height h and length L, a flat of length L — at the wheel's speed and static load
(interpolated between the library's grid points), at every place of the defect relative to the
sensors (interpolated between the library's impact positions), for every wheel radius of the
library (marginalised: the station does not know it). The likelihood of a hypothesis is a
Gaussian one whose variance is the station's noise floor plus a model error, tempered for the
correlation of neighbouring samples; with a prior, it gives a posterior over the height. A
model-discrepancy term in height (Kennedy & O'Hagan 2001), calibrated on a calibration set
(detector.calibration), adds what the library cannot know (the station's track, off-grid radii
and lengths, interpolation); from the result come the point estimate (median), the 90 %
interval, P(h > 0.5 mm) and P(h > 1.0 mm).
docs/detector.md ("Estimate") gives the method, every setting, and how it was calibrated.

A wheel without an impact is judged by what the station would have seen: the likelihood of a
hypothesis is the probability that its strike stays below the detection threshold of the
analysis, so a wheel with no impact is healthy unless a scale too small to be seen is possible
(at low speed and load the interval then says so).

Pure numerics; SI units inside but for the library's kN, km/h and mm (named so).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray
from scipy.ndimage import gaussian_filter1d
from scipy.optimize import least_squares
from scipy.special import ndtr

from detector.analysis import AnalysisConfig, Impact, PassAnalysis, WheelAnalysis
from detector.weigh import shape
from simulator.library import Library, LibraryError

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class EstimateConfig:
    """Settings of the estimate (docs/detector.md, "Estimate", gives each and its calibration)."""

    height_step_mm: float = 0.05
    """Resolution of the height posterior (the library's heights are interpolated) [mm]."""
    flat_length_step_mm: float = 5.0
    """Resolution of the flat-length posterior [mm]."""
    scale_length_step_mm: float = 0.0
    """Resolution of the scale lengths, interpolated between the library's and marginalised
    [mm]; 0: the library's own lengths only (a strike's features move with the length, and a
    waveform interpolated between lengths is not a physical one)."""
    xi0_min_m: float = -0.20
    xi0_max_m: float = 0.25
    xi0_step_m: float = 0.005
    """Where the wheel was, relative to the defect's centre, at the measured strike's peak:
    the nuisance that aligns a measured signature with the library's [m]."""
    model_error: float = 0.12
    """Model error of a predicted sample, relative to its value (fast path, interpolation
    between grid points, gains, weighing)."""
    model_error_peak: float = 0.04
    """Model error of every sample relative to the measured signature's peak (timing of the
    sharp steps where the wheel lands on and leaves the scale)."""
    correlation_s: float = 12.0e-3
    """Samples closer than this are not independent: the log-likelihood is divided by
    ``correlation_s`` × sample rate (smoothing, and model errors that span several samples)."""
    prior_healthy: float = 0.5
    """Prior probability of a healthy wheel."""
    prior_flat: float = 0.1
    """Prior probability of a flat; the rest is a scale, uniform in height and length."""
    unclassified_residual: float = 0.55
    """A wheel with an impact whose best match leaves a relative residual (RMS of measured −
    match, less the noise floor's share, over RMS of measured) above this is
    ``unclassified``: nothing in the library fits."""
    detection_spread: float = 0.2
    """Relative spread of a predicted strike's dynamic pad force against the detection
    threshold (the probability that a hypothesis would have been missed)."""
    track_tolerance: float = 0.10
    """Relative difference of influence-line peaks beyond which the station's track is taken
    as differing from the library's (a note; the model error grows by the difference)."""
    smooth_s: float = AnalysisConfig().impact_smooth_s
    """σ of the Gaussian smoothing the analysis applies to the dynamic part [s]."""
    detection_threshold_sigma: float = AnalysisConfig().impact_threshold_sigma
    detection_min_dynamic_n: float = AnalysisConfig().impact_min_dynamic_n
    reach_bays: float = AnalysisConfig().impact_reach_bays
    load_interpolation: str = "linear"
    """How the wheel's load is placed between the library's grid loads: the posteriors made at
    the grid loads around it are combined (their height quantile functions) — ``linear`` (the
    two loads around it, linear in load), ``quadratic`` (Lagrange through the three nearest
    grid loads) or ``log`` (the two around it, the heights combined geometrically, linear in
    log load: exact when a strike scales as h × load^α) — or the signatures of the two grid
    loads around it are interpolated before matching (``signature``: linear in load;
    ``signature-log``: linear in log load)."""
    speed_interpolation: str = "log"
    """Weights of the two grid speeds around the wheel's: ``linear`` in speed or ``log``
    (linear in log speed)."""
    height_combination: str = "geometric"
    """How the height quantile functions of the nodes are combined with their weights:
    ``arithmetic`` (a weighted mean) or ``geometric`` (a weighted mean of log heights where
    every node's quantile is above 0, else arithmetic). Geometric is exact when a strike's
    size scales as h × f(v, P) with log f linear in the weights' variable: the heights that
    explain one strike at two nodes then differ by a factor, not by an offset."""
    height_extension_mm: float = 0.25
    """The height prior is open above the library's highest scale: it continues, with the same
    density, this far beyond it, the signatures extrapolated linearly from the library's two
    highest heights [mm]. The report says when the interval reaches past the library's top."""
    discrepancy_mm: float = 0.0099
    """Model discrepancy (Kennedy & O'Hagan 2001, doi:10.1111/1467-9868.00294) in height:
    the true height of a defect is the library's height plus δ ~ N(0, σ_δ²), σ_δ = √(σ₀² +
    (κ h)²) × (1 + γ max(0, v − v_ref) / 100 km/h). σ₀ [mm] (calibrated on the calibration set,
    benchmarks/calibrate_discrepancy.py; docs/detector.md gives the values and the data)."""
    discrepancy_relative: float = 0.039
    """κ of the model discrepancy: its part proportional to the height."""
    discrepancy_speed: float = 0.56
    """γ of the model discrepancy: its growth with speed above ``discrepancy_speed_ref_kmh``
    (per 100 km/h)."""
    discrepancy_speed_ref_kmh: float = 60.0
    """v_ref of the model discrepancy [km/h]."""
    discrepancy_step_mm: float = 0.01
    """Grid on which the height distribution is convolved with the discrepancy [mm]."""
    overlap_s: float = 0.03
    """Strikes of two wheels of one rail closer in time than this may overlap on the same
    sensors (a strike rings for ~0.75 m of travel, the signature spans −5 … +15 ms): they are
    matched jointly (:meth:`Estimator.joint_estimates`) [s]."""
    overlap_reach_m: float = 4.0
    """… and closer than this along the rail [m]."""
    overlap_rounds: int = 5
    """Most rounds of the joint match's subtract-and-refit (it stops when no wheel's best
    match moves)."""

    def discrepancy_sigma_mm(
        self, height_mm: FloatArray, speed_kmh: float | FloatArray
    ) -> FloatArray:
        """σ_δ of the model discrepancy at these heights and speeds (broadcast) [mm]."""
        base = np.hypot(self.discrepancy_mm, self.discrepancy_relative * np.asarray(height_mm))
        excess = np.maximum(0.0, np.asarray(speed_kmh) - self.discrepancy_speed_ref_kmh) / 100.0
        return np.asarray(base * (1.0 + self.discrepancy_speed * excess))


@dataclass(frozen=True)
class Match:
    """The best-matching library curve for one impact (for reports and plots)."""

    kind: str
    height_mm: float
    length_mm: float
    radius_m: float
    xi0_m: float
    residual: float
    sleepers: tuple[int, ...]
    sample_rate_hz: float
    start_s: float
    measured_kn: NDArray[np.float32]
    predicted_kn: NDArray[np.float32]
    hypothesis: int = field(default=-1, repr=False, compare=False)
    """Index of the MAP hypothesis (internal: the joint match predicts from it)."""
    radius_index: int = field(default=-1, repr=False, compare=False)

    def as_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "height_mm": round(self.height_mm, 3),
            "length_mm": round(self.length_mm, 1),
            "radius_m": round(self.radius_m, 4),
            "xi0_m": round(self.xi0_m, 4),
            "sleepers": list(self.sleepers),
            "sample_rate_hz": self.sample_rate_hz,
            "start_s": self.start_s,
            "dynamic_kn": np.round(self.predicted_kn.astype(float), 2).tolist(),
        }


@dataclass(frozen=True)
class WheelEstimate:
    """What the estimate says of one wheel (heights in mm; a flat's height is its depth).

    Attributes
    ----------
    defect
        ``healthy``, ``scale``, ``flat`` or ``unclassified``.
    height_mm, low_mm, high_mm
        Posterior median and 90 % interval of the height (5 % and 95 % quantiles).
    p_exceeds
        P(h > x) for x = 0.5 and 1.0 mm, keyed ``"0.5"``, ``"1.0"``.
    p_kind
        Posterior probability of healthy, scale and flat.
    residual
        Relative residual of the best match (None without an impact).
    impact_force_kn
        Posterior mean of the library's peak contact force (without an impact: the static load).
    beyond_range
        The interval reaches the library's highest height (the height may be larger).
    match
        The best match of the wheel's strongest impact (None without an impact).
    joint_rounds, joint_settled
        Where its strikes overlap another wheel's: rounds of the joint match, and whether it
        settled (0 and True for a wheel matched alone).
    notes
        Anything the reader should know (clamped speed or load, track mismatch).
    """

    defect: str
    height_mm: float
    low_mm: float
    high_mm: float
    p_exceeds: dict[str, float]
    p_kind: dict[str, float]
    residual: float | None
    impact_force_kn: float
    beyond_range: bool
    match: Match | None
    notes: tuple[str, ...] = ()
    _cdf: tuple[FloatArray, FloatArray] | None = field(default=None, repr=False, compare=False)
    joint_rounds: int = 0
    """Rounds of the joint match with overlapping strikes of other wheels (0: matched alone)."""
    joint_settled: bool = True
    """The joint match reached its fixed point (no wheel's best match moved)."""

    def p_above(self, limit_mm: float) -> float:
        """P(h > limit_mm) from the posterior."""
        if self._cdf is None:
            return float(self.p_exceeds.get(f"{limit_mm:.1f}", 0.0))
        edges, cdf = self._cdf
        i = int(np.searchsorted(edges, limit_mm, side="right"))
        if i == 0:
            return 1.0
        if i >= len(edges):
            return 0.0
        e0, e1 = edges[i - 1], edges[i]
        c = cdf[i - 1] + (cdf[i] - cdf[i - 1]) * ((limit_mm - e0) / (e1 - e0) if e1 > e0 else 1.0)
        return float(np.clip(1.0 - c, 0.0, 1.0))


def _bracket(values: FloatArray, x: float) -> tuple[int, int, float]:
    """Linear-interpolation indices and weight of ``x`` on sorted ``values`` (clamped)."""
    if len(values) == 1 or x <= values[0]:
        return 0, 0, 0.0
    if x >= values[-1]:
        n = len(values) - 1
        return n, n, 0.0
    i = int(np.searchsorted(values, x, side="right")) - 1
    w = (x - values[i]) / (values[i + 1] - values[i])
    return i, i + 1, float(w)


def _fine_weights(native: FloatArray, fine: FloatArray, *, extrapolate: bool = False) -> FloatArray:
    """Matrix (fine × native) of linear interpolation from ``native`` points to ``fine`` ones
    (native sorted, starting at 0; beyond the last native point: the last, or with
    ``extrapolate`` the line through the last two)."""
    out = np.zeros((len(fine), len(native)))
    for i, x in enumerate(fine):
        if extrapolate and len(native) > 1 and x > native[-1]:
            w = (float(x) - native[-2]) / (native[-1] - native[-2])
            out[i, -2] += 1 - w
            out[i, -1] += w
            continue
        a, b, w = _bracket(native, float(x))
        out[i, a] += 1 - w
        out[i, b] += w
    return out


def _lagrange(nodes: FloatArray, x: float) -> FloatArray:
    """Lagrange weights of ``x`` on the points ``nodes`` (they sum to 1)."""
    out = np.ones(len(nodes))
    for i, xi in enumerate(nodes):
        for j, xj in enumerate(nodes):
            if i != j:
                out[i] *= (x - xj) / (xi - xj)
    return out


def load_weights(loads: FloatArray, load_kn: float, method: str) -> list[tuple[int, float]]:
    """The grid loads whose posteriors make the wheel's, with their weights (clamped to the
    library's range): see ``EstimateConfig.load_interpolation``."""
    la, lb, wl = _bracket(loads, load_kn)
    if la == lb:
        return [(la, 1.0)]
    if method == "linear":
        return [(la, 1 - wl), (lb, wl)]
    if method == "log":
        w = math.log(load_kn / loads[la]) / math.log(loads[lb] / loads[la])
        return [(la, 1 - w), (lb, w)]
    if method == "quadratic":
        if len(loads) < 3:
            return [(la, 1 - wl), (lb, wl)]
        # the three nearest grid loads: the bracket and the nearer of its neighbours
        lo = (
            la - 1
            if lb + 1 >= len(loads)
            or (la > 0 and load_kn - loads[la - 1] < loads[lb + 1] - load_kn)
            else la
        )
        lo = max(0, min(lo, len(loads) - 3))
        idx = np.arange(lo, lo + 3)
        return [
            (int(i), float(w)) for i, w in zip(idx, _lagrange(loads[idx], load_kn), strict=True)
        ]
    raise ValueError(f"load_interpolation: unknown method {method!r} (linear, quadratic, log)")


class LibraryModel:
    """A library arranged for matching: dynamic signatures (defect − healthy) on the grid.

    Axes: curve (each scale's length × height, each flat's length), radius, load, speed,
    position, sensor, sample. The library must hold every combination of its axes (a complete
    grid, as ``scalewatch library build`` makes).
    """

    def __init__(self, library: Library, config: EstimateConfig | None = None) -> None:
        cfg = config or EstimateConfig()
        self.library = library
        self.config = cfg
        a = library.arrays
        kinds = library.kinds()
        self.version = f"{library.name}@{library.model_hash[:12]}"
        self.spacing = float(library.manifest["layout"]["sleeper_spacing_m"])
        self.xi = np.asarray(a["xi_m"], dtype=float)
        self.dxi = float(self.xi[1] - self.xi[0])
        self.offsets = np.asarray(a["sensor_offset"], dtype=int)
        self.speeds = np.unique(a["speed_kmh"])
        self.loads = np.unique(a["load_kn"])
        self.radii = np.unique(a["radius_m"])
        self.positions = np.unique(a["position"])
        grid = library.manifest.get("grid", {})
        self.flat_shape = str((grid.get("flat") or {}).get("shape", "worn"))
        scale = kinds == "scale"
        flat = kinds == "flat"
        self.scale_lengths = np.unique(a["length_mm"][scale])
        self.scale_heights = np.unique(a["height_mm"][scale])
        self.flat_lengths = np.unique(a["length_mm"][flat])
        if not np.any(kinds == "healthy"):
            raise LibraryError(f"library {library.name} has no healthy entries: cannot match")
        curves: list[tuple[str, float, float]] = [
            ("scale", float(length), float(h))
            for length in self.scale_lengths
            for h in self.scale_heights
        ]
        curves += [("flat", float(length), 0.0) for length in self.flat_lengths]
        self.curves = curves
        shape_ = (len(self.radii), len(self.loads), len(self.speeds), len(self.positions))
        n_sens, n_samp = a["signature_kn"].shape[1:]
        sig = np.asarray(a["signature_kn"], dtype=np.float32)
        ir = np.searchsorted(self.radii, a["radius_m"])
        iw = np.searchsorted(self.loads, a["load_kn"])
        iv = np.searchsorted(self.speeds, a["speed_kmh"])
        ip = np.searchsorted(self.positions, a["position"])
        healthy = np.full((*shape_, n_sens, n_samp), np.nan, dtype=np.float32)
        healthy_force = np.full(shape_, np.nan)
        hm = kinds == "healthy"
        healthy[ir[hm], iw[hm], iv[hm], ip[hm]] = sig[hm]
        healthy_force[ir[hm], iw[hm], iv[hm], ip[hm]] = a["peak_contact_force_kn"][hm]
        if np.isnan(healthy_force).any():
            raise LibraryError(f"library {library.name}: the grid is not complete (healthy)")
        ic = np.full(len(kinds), -1)
        index = {c: i for i, c in enumerate(curves)}
        for i, (k, ln, h) in enumerate(zip(kinds, a["length_mm"], a["height_mm"], strict=True)):
            if k != "healthy":
                ic[i] = index[(str(k), float(ln), float(h) if k == "scale" else 0.0)]
        dyn = np.full((len(curves), *shape_, n_sens, n_samp), np.nan, dtype=np.float32)
        force = np.full((len(curves), *shape_), np.nan)
        m = ic >= 0
        dyn[ic[m], ir[m], iw[m], iv[m], ip[m]] = sig[m] - healthy[ir[m], iw[m], iv[m], ip[m]]
        force[ic[m], ir[m], iw[m], iv[m], ip[m]] = a["peak_contact_force_kn"][m]
        if np.isnan(force).any():
            raise LibraryError(
                f"library {library.name}: the grid is not complete (every defect at every "
                "radius, load, speed and position is needed for matching)"
            )
        self.healthy = healthy
        self.healthy_force = healthy_force  # (r, w, v, p) [kN]
        self.dynamic = dyn  # (c, r, w, v, p, K, S) [kN]
        self.force = force  # (c, r, w, v, p) [kN]
        self.detectable = self._detectable()  # (c, r, w, v, p) [kN]
        self.influence_peak = self._influence_peak()

    # -- what the analysis would have seen of each entry

    def _detectable(self) -> FloatArray:
        """Largest smoothed dynamic pad force at the sensors within reach of the wheel, over
        the window: what the analysis compares with its detection threshold [kN]."""
        cfg = self.config
        out = np.zeros(self.dynamic.shape[:5])
        reach = cfg.reach_bays * self.spacing
        for iv, v in enumerate(self.speeds):
            sigma = v / 3.6 * cfg.smooth_s / self.dxi
            d = self.dynamic[:, :, :, iv]
            d = gaussian_filter1d(d, sigma, axis=-1) if sigma > 0.3 else d
            for ip, p in enumerate(self.positions):
                dist = (self.offsets[:, None] - p) * self.spacing - self.xi[None, :]
                near = np.abs(dist) <= reach
                vals = np.where(near[None, None, None], d[:, :, :, ip], -np.inf)
                out[:, :, :, iv, ip] = np.maximum(vals.max(axis=(-1, -2)), 0.0)
        return out

    def _influence_peak(self) -> float:
        """S(0) of the library's track: the two-parameter influence line (detector.weigh)
        fitted to the healthy entries' pad forces at the lowest speed (quasi-static)."""
        h = self.healthy[0, -1, 0]  # radius 0, heaviest load, lowest speed: (p, K, S)
        load = float(self.loads[-1])
        xs, ys = [], []
        for ip, p in enumerate(self.positions):
            dist = self.xi[None, :] - (self.offsets[:, None] - p) * self.spacing
            xs.append(dist.ravel())
            ys.append((h[ip] / load).ravel())
        x, y = np.concatenate(xs), np.concatenate(ys)
        a = self.spacing

        def resid(q: FloatArray) -> FloatArray:
            return shape(x, q[0], q[1], a, 6.0) - y

        fit = least_squares(resid, x0=[1.3, 1.25], bounds=([0.05, 0.05], [20.0, 20.0]))
        al, be = fit.x
        return float(a * (al * al + be * be) / (4 * al))

    # -- interpolation at one wheel's speed and load

    def at(
        self, speed_kmh: float, load_kn: float, *, signatures: bool = True
    ) -> tuple[FloatArray, ...]:
        """Dynamic signatures (smoothed like the analysis's), peak contact forces and
        detectable forces at this speed and load: (c, r, p, K, S), (c, r, p), (c, r, p), and the
        healthy peak force (r, p)."""
        va, vb, wv = _bracket(self.speeds, speed_kmh)
        la, lb, wl = _bracket(self.loads, load_kn)

        def mix(x: np.ndarray) -> np.ndarray:
            # x has axes (..., r, w, v, p, ...) with w at axis 2 of (c, r, w, v, …)
            return (
                (1 - wl) * (1 - wv) * x[:, :, la, va]
                + (1 - wl) * wv * x[:, :, la, vb]
                + wl * (1 - wv) * x[:, :, lb, va]
                + wl * wv * x[:, :, lb, vb]
            )

        dyn = mix(self.dynamic) if signatures else np.empty(0)
        sigma = speed_kmh / 3.6 * self.config.smooth_s / self.dxi
        if signatures and sigma > 0.3:
            dyn = gaussian_filter1d(dyn, sigma, axis=-1)
        force = mix(self.force)
        det = mix(self.detectable)
        hf = mix(self.healthy_force[None])[0]
        return dyn, force, det, hf

    def at_node(
        self, iv: int, il: int | Sequence[tuple[int, float]], speed_kmh: float
    ) -> tuple[np.ndarray, np.ndarray, FloatArray]:
        """Dynamic signatures (c, r, p, K, S) at grid speed ``iv`` and load ``il`` (or the mix
        of grid loads ``[(il, weight), …]``), smoothed like the analysis's at ``speed_kmh``,
        their peak contact forces (c, r, p) and the healthy peak force (r, p)."""
        mix = [(il, 1.0)] if isinstance(il, int | np.integer) else list(il)
        dyn = sum(w * self.dynamic[:, :, i, iv] for i, w in mix)
        force = sum(w * self.force[:, :, i, iv] for i, w in mix)
        healthy = sum(w * self.healthy_force[:, i, iv] for i, w in mix)
        sigma = speed_kmh / 3.6 * self.config.smooth_s / self.dxi
        if sigma > 0.3:
            dyn = gaussian_filter1d(dyn, sigma, axis=-1)
        return np.asarray(dyn), np.asarray(force), np.asarray(healthy)

    def peak_force_kn(self, load_kn: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The largest peak contact force over lengths, radii and positions at this load, by
        scale height (0 = healthy) and speed: (heights, speeds, forces (h × v)) [mm, km/h, kN]."""
        la, lb, wl = _bracket(self.loads, load_kn)
        f = (1 - wl) * self.force[:, :, la] + wl * self.force[:, :, lb]  # (c, r, v, p)
        hf = (1 - wl) * self.healthy_force[:, la] + wl * self.healthy_force[:, lb]
        heights = np.concatenate([[0.0], self.scale_heights])
        out = np.zeros((len(heights), len(self.speeds)))
        out[0] = hf.max(axis=(0, 2))
        for ih, h in enumerate(self.scale_heights):
            idx = [i for i, c in enumerate(self.curves) if c[0] == "scale" and c[2] == h]
            out[ih + 1] = f[idx].max(axis=(0, 1, 3))
        return heights, self.speeds.astype(float), out

    def flat_peak_force_kn(self, load_kn: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """As :meth:`peak_force_kn` for flats, by flat depth [mm]."""
        la, lb, wl = _bracket(self.loads, load_kn)
        f = (1 - wl) * self.force[:, :, la] + wl * self.force[:, :, lb]
        hf = (1 - wl) * self.healthy_force[:, la] + wl * self.healthy_force[:, lb]
        depths = [0.0]
        rows = [hf.max(axis=(0, 2))]
        for ln in self.flat_lengths:
            i = self.curves.index(("flat", float(ln), 0.0))
            depths.append(self.flat_depth_mm(float(ln)))
            rows.append(f[i].max(axis=(0, 2)))
        return np.array(depths), self.speeds.astype(float), np.array(rows)

    def flat_depth_mm(self, length_mm: float) -> float:
        """Depth of a flat of this length on the library's mean wheel radius [mm]."""
        from simulator.scenario import flat_depth_m

        r = float(np.mean(self.radii))
        return 1e3 * flat_depth_m(length_mm * 1e-3, r, self.flat_shape)


@dataclass
class _Hypotheses:
    """The fine hypotheses: kind, height (scale height or flat depth), prior weight, and how
    each is made of the native curves (a weight row over curves)."""

    kind: list[str]
    height: FloatArray
    length: FloatArray
    log_prior: FloatArray
    mix: FloatArray  # (hypotheses × curves)
    mix_index: NDArray[np.int64] = field(init=False)
    """The native curves each hypothesis mixes (h × m; m: the most any one mixes, padded with
    curve 0 at weight 0): ``mix`` in sparse form, for the match kernel."""
    mix_weight: NDArray[np.float32] = field(init=False)

    def __post_init__(self) -> None:
        nonzero = self.mix != 0
        width = max(1, int(nonzero.sum(axis=1).max()))
        index = np.zeros((len(self.mix), width), dtype=np.int64)
        weight = np.zeros((len(self.mix), width), dtype=np.float32)
        for h, row in enumerate(self.mix):
            cols = np.flatnonzero(row)
            index[h, : len(cols)] = cols
            weight[h, : len(cols)] = row[cols]
        object.__setattr__(self, "mix_index", index)
        object.__setattr__(self, "mix_weight", weight)


def _hypotheses(model: LibraryModel) -> _Hypotheses:
    cfg = model.config
    n_c = len(model.curves)
    kinds: list[str] = ["healthy"]
    heights: list[float] = [0.0]
    lengths: list[float] = [0.0]
    rows: list[FloatArray] = [np.zeros(n_c)]
    priors: list[float] = [cfg.prior_healthy]
    h_max = float(model.scale_heights[-1]) + max(0.0, cfg.height_extension_mm)
    fine_h = np.arange(cfg.height_step_mm, h_max + 1e-9, cfg.height_step_mm)
    native_h = np.concatenate([[0.0], model.scale_heights])
    wh = _fine_weights(native_h, fine_h, extrapolate=True)
    lengths_native = model.scale_lengths
    if len(lengths_native) > 1 and cfg.scale_length_step_mm > 0:
        fine_len = np.arange(lengths_native[0], lengths_native[-1] + 1e-9, cfg.scale_length_step_mm)
    else:
        fine_len = lengths_native.astype(float)
    n_scale = len(fine_h) * len(fine_len)
    p_scale = 1.0 - cfg.prior_healthy - (cfg.prior_flat if len(model.flat_lengths) else 0.0)
    for ln in fine_len:
        la, lb, wl_ = _bracket(lengths_native, float(ln))
        cols_a = [
            model.curves.index(("scale", float(lengths_native[la]), float(h)))
            for h in model.scale_heights
        ]
        cols_b = [
            model.curves.index(("scale", float(lengths_native[lb]), float(h)))
            for h in model.scale_heights
        ]
        for i, h in enumerate(fine_h):
            row = np.zeros(n_c)
            row[cols_a] += (1 - wl_) * wh[i, 1:]
            row[cols_b] += wl_ * wh[i, 1:]
            kinds.append("scale")
            heights.append(float(h))
            lengths.append(float(ln))
            rows.append(row)
            priors.append(p_scale / n_scale)
    if len(model.flat_lengths):
        fine_l = np.arange(
            cfg.flat_length_step_mm, model.flat_lengths[-1] + 1e-9, cfg.flat_length_step_mm
        )
        native_l = np.concatenate([[0.0], model.flat_lengths])
        wl = _fine_weights(native_l, fine_l)
        cols = [model.curves.index(("flat", float(ln), 0.0)) for ln in model.flat_lengths]
        for i, ln in enumerate(fine_l):
            row = np.zeros(n_c)
            row[cols] = wl[i, 1:]
            kinds.append("flat")
            heights.append(model.flat_depth_mm(float(ln)))
            lengths.append(float(ln))
            rows.append(row)
            priors.append(cfg.prior_flat / len(fine_l))
    return _Hypotheses(
        kinds, np.array(heights), np.array(lengths), np.log(np.array(priors)), np.array(rows)
    )


@dataclass(frozen=True)
class _NodeCurves:
    """A grid node's dynamic signatures (c, r, p, K, S) laid out for the match kernels: one
    row per (curve, radius) (``flat``), and transposed, one row per (position, sensor, sample)
    (``flat_t``); made once per wheel and node, used by each of its impacts."""

    shape: tuple[int, ...]
    flat: NDArray[np.float32]
    flat_t: NDArray[np.float32]

    @classmethod
    def of(cls, dyn: np.ndarray) -> _NodeCurves:
        n_c, n_r = dyn.shape[:2]
        flat = np.ascontiguousarray(dyn, dtype=np.float32).reshape(n_c * n_r, -1)
        return cls(tuple(dyn.shape), flat, np.ascontiguousarray(flat.T))


def _alignment(
    model: LibraryModel, d: FloatArray, t: FloatArray, xi0s: FloatArray, v: float
) -> tuple[np.ndarray, ...]:
    """Where a measured signature's samples fall in the library's curves, at every alignment.

    ``d``: each sensor's distance ahead of the wheel at the strike's peak [m]; ``t``: the
    samples' times from the peak [s]; ``xi0s``: the alignments (the wheel's place relative to
    the defect's centre at the peak) [m]; ``v``: speed [m/s]. Each sensor's place ahead of the
    defect centre [bays] gives its sensor offset o and the defect centre's place p in its bay
    (0 … 1); p is interpolated between the library's positions (p = 1 is position 0 of the next
    bay: the sensor one lower). Returns the position and sensor rows of the two positions
    around p (pa, ka, pb, kb: (g, J)), whether both sensors are in the library (ok), the
    position weight wp (g, J), the sample index ia and weight wx in ξ (g, N) and whether ξ is
    inside the library's window (g, N)."""
    pos = model.positions
    ext_pos = np.append(pos, 1.0) if pos[0] == 0.0 else pos
    n_k = len(model.offsets)
    k0 = int(model.offsets[0])
    z = (d[None, :] + xi0s[:, None]) / model.spacing  # (g, J)
    o = np.ceil(z - 1e-9).astype(int)
    p = o - z
    ia_p = np.clip(np.searchsorted(ext_pos, p, side="right") - 1, 0, len(ext_pos) - 1)
    ib_p = np.minimum(ia_p + 1, len(ext_pos) - 1)
    span = ext_pos[ib_p] - ext_pos[ia_p]
    wp = np.where(span > 0, (p - ext_pos[ia_p]) / np.where(span > 0, span, 1.0), 0.0)
    wp = np.clip(wp, 0.0, 1.0)

    def sensor(ip: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        wrap = ip >= len(pos)
        k = np.where(wrap, o - 1, o) - k0
        return np.where(wrap, 0, ip), k

    pa, ka = sensor(ia_p)
    pb, kb = sensor(ib_p)
    ok = (ka >= 0) & (ka < n_k) & (kb >= 0) & (kb < n_k)
    ka, kb = np.clip(ka, 0, n_k - 1), np.clip(kb, 0, n_k - 1)
    xi = xi0s[:, None] + v * t[None, :]  # (g, N)
    ia = np.clip(np.searchsorted(model.xi, xi, side="right") - 1, 0, len(model.xi) - 2)
    wx = np.clip((xi - model.xi[ia]) / model.dxi, 0.0, 1.0).astype(np.float32)
    inside = (xi >= model.xi[0]) & (xi <= model.xi[-1])
    return pa, ka, pb, kb, ok, wp, ia, wx, inside


class Estimator:
    """Matches wheels against one library (build once, use for many passes)."""

    def __init__(self, library: Library | LibraryModel, config: EstimateConfig | None = None):
        self.model = library if isinstance(library, LibraryModel) else LibraryModel(library, config)
        self.config = self.model.config
        self.hyp = _hypotheses(self.model)

    @property
    def version(self) -> str:
        return self.model.version

    # -- the track

    def track_scale(self, analysis: PassAnalysis) -> tuple[float, str | None]:
        """Ratio of the pass's influence-line peak S(0) to the library's, and a note when the
        station's track differs from the library's by more than ``track_tolerance``.

        The measured dynamic pad forces are divided by this ratio before matching: the share of
        a strike that reaches the nearest pads grows with the track's stiffness as the static
        share S(0) does (docs/detector.md, "A station whose track differs")."""
        ratio = float(analysis.influence_line.peak) / self.model.influence_peak
        if abs(ratio - 1) <= self.config.track_tolerance:
            return ratio, None
        what = "stiffer" if ratio > 1 else "softer"
        return ratio, (
            f"the station's track is {what} than the library's (influence-line peak "
            f"{analysis.influence_line.peak:.3f} vs {self.model.influence_peak:.3f}): pad "
            f"forces scaled by {1 / ratio:.2f}, larger model error; a library of the matching "
            "track class would be better"
        )

    # -- one wheel

    def estimate(
        self,
        wheel: WheelAnalysis,
        analysis: PassAnalysis,
        *,
        radius_m: float | None = None,
    ) -> WheelEstimate:
        """The estimate of one wheel of ``analysis`` (``radius_m``: the wheel's radius when
        known, else every radius of the library is taken as equally likely). A wheel whose
        strike overlaps another wheel's is matched jointly with it (:meth:`joint_estimates`;
        each wheel at its own recorded radius there)."""
        key = _wheel_key(wheel)
        pairs = self._overlaps(analysis)
        if any(key in (_wheel_key(analysis.wheels[a]), _wheel_key(analysis.wheels[b]))
               for (a, _), (b, _) in pairs):  # fmt: skip
            joint = self.joint_estimates(analysis, pairs)
            for w, e in joint.items():
                if _wheel_key(analysis.wheels[w]) == key:
                    return e
        return self._estimate_one(wheel, analysis, radius_m=radius_m)

    # -- strikes that overlap: matched jointly

    def judged(self, wheel: WheelAnalysis) -> list[Impact]:
        """The impacts the estimate matches: the wheel's own that enough sensors saw."""
        return [i for i in wheel.wheel_impacts if i.observable]

    def _overlaps(self, analysis: PassAnalysis) -> list[tuple[tuple[int, int], tuple[int, int]]]:
        """Pairs of strikes ((wheel, impact), (wheel, impact)), indices into ``analysis.wheels``
        and each wheel's ``impacts``, of two wheels of one rail close enough in time and along
        the rail that each may ring in the other's signature."""
        cfg = self.config
        sign = 1.0 if analysis.direction == "increasing" else -1.0
        strikes = []
        for w, wheel in enumerate(analysis.wheels):
            if wheel.covered_m < wheel.circumference_m:
                continue  # not estimated
            judged = set(map(id, self.judged(wheel)))
            for i, imp in enumerate(wheel.impacts):
                if id(imp) in judged:
                    strikes.append((w, i, imp))
        pairs = []
        for n, (wa, ia, a) in enumerate(strikes):
            for wb, ib, b in strikes[n + 1 :]:
                if wb == wa or a.rail != b.rail:
                    continue
                if abs(a.time_s - b.time_s) > cfg.overlap_s:
                    continue
                if abs(sign * (a.position_m - b.position_m)) > cfg.overlap_reach_m + 1e-9:
                    continue
                pairs.append(((wa, ia), (wb, ib)))
        return pairs

    def joint_estimates(
        self,
        analysis: PassAnalysis,
        pairs: list[tuple[tuple[int, int], tuple[int, int]]] | None = None,
    ) -> dict[int, WheelEstimate]:
        """Estimates of the wheels whose strikes overlap another wheel's on the same sensors,
        by index into ``analysis.wheels`` (the others are not in it).

        The measured signature of a strike is the sum of the strikes that ring in it. Each
        wheel keeps its own hypotheses; the sum is matched by subtract-and-refit (backfitting,
        Hastie & Tibshirani 1990, *Generalized Additive Models*, ch. 4; a Gauss–Seidel sweep
        over the wheels): every wheel's strikes are matched with the other wheels' predicted
        strikes (their best match, at their own speed, load and alignment) taken out of its
        signatures, in pass order, each wheel's best match updated before the next is fitted,
        until no wheel's best match (hypothesis, radius, alignment: a discrete point) moves —
        a fixed point, where each wheel's estimate is the one given the others' — or
        ``overlap_rounds`` rounds (the note says so). The first wheel of the first round is
        matched alone (no prediction of the others yet)."""
        pairs = self._overlaps(analysis) if pairs is None else pairs
        if not pairs:
            return {}
        sources: dict[tuple[int, int], list[tuple[int, int]]] = {}
        for a, b in pairs:
            sources.setdefault(a, []).append(b)
            sources.setdefault(b, []).append(a)
        group = sorted({w for a, b in pairs for w in (a[0], b[0])})
        predictions: dict[tuple[int, int], tuple[Any, ...]] = {}
        node_cache: dict[tuple[int, Any, float], np.ndarray] = {}
        out: dict[int, WheelEstimate] = {}
        ratio = self.track_scale(analysis)[0]
        settled = False
        rounds = 0
        for rounds in range(1, max(1, self.config.overlap_rounds) + 1):
            moved = False
            for w in group:
                wheel = analysis.wheels[w]
                impacts = list(wheel.impacts)
                for i, imp in enumerate(impacts):
                    srcs = [s for s in sources.get((w, i), []) if s in predictions]
                    if srcs:
                        impacts[i] = self._less(imp, [predictions[s] for s in srcs], analysis)
                alone = dataclasses.replace(wheel, impacts=tuple(impacts))
                est = self._estimate_one(alone, analysis, radius_m=_radius_of(wheel))
                for i, imp in enumerate(impacts):
                    if (w, i) not in sources:
                        continue
                    pred = self._prediction(alone, imp, analysis, ratio, node_cache)
                    old = predictions.get((w, i))
                    if old is None or old[:4] != pred[:4]:
                        moved = True
                    predictions[(w, i)] = pred
                out[w] = est
            if not moved and rounds > 1:
                settled = True
                break
        for w, est in out.items():
            others = sorted({s[0] for (ww, _), ss in sources.items() if ww == w for s in ss})
            with_ = ", ".join(
                f"vehicle {analysis.wheels[o].vehicle} axle {analysis.wheels[o].axle} "
                f"{analysis.wheels[o].side}"
                for o in others
            )
            note = f"its strike overlaps that of {with_} on the same sensors: matched jointly " + (
                f"(settled after {rounds} rounds)"
                if settled
                else f"(still moving after {rounds} rounds: less certain)"
            )
            out[w] = dataclasses.replace(est, notes=(*est.notes, note), joint_rounds=rounds,
                                         joint_settled=settled)  # fmt: skip
        return out

    def _prediction(
        self,
        wheel: WheelAnalysis,
        imp: Impact,
        analysis: PassAnalysis,
        ratio: float,
        node_cache: dict[tuple[int, Any, float], np.ndarray],
    ) -> tuple[Any, ...]:
        """The best match of one strike (the other wheels' strikes taken out of it), at the
        wheel's heaviest grid node: (hypothesis, radius index, alignment, node, its curves,
        the strike, speed [m/s]) — what :meth:`_less` predicts it from."""
        cfg = self.config
        speed = wheel.speed_m_s * 3.6
        nodes = self.node_weights(speed, wheel.static_load_n / 1e3)
        (iv, il), _ = max(nodes.items(), key=lambda kv: kv[1])
        key = (iv, il, round(speed, 6))
        if key not in node_cache:
            node_cache[key] = self.model.at_node(iv, il, speed)[0]
        dyn_c = node_cache[key]
        _, track_note = self.track_scale(analysis)
        mismatch = max(0.0, abs(ratio - 1) - cfg.track_tolerance) if track_note else 0.0
        floor_kn = max(analysis.health.noise_floor_n.get(wheel.rail, 200.0), 1.0) / 1e3
        r_weights = self._radius_weights(_radius_of(wheel))
        _, m = self._impact(imp, _NodeCurves.of(dyn_c), r_weights, floor_kn, speed, ratio, mismatch)
        return (m.hypothesis, m.radius_index, round(m.xi0_m, 6), (iv, il), dyn_c, imp, speed / 3.6)

    def _less(
        self, target: Impact, sources: list[tuple[Any, ...]], analysis: PassAnalysis
    ) -> Impact:
        """``target`` with the predicted strikes of ``sources`` (other wheels') taken out of its
        signature."""
        sign = 1.0 if analysis.direction == "increasing" else -1.0
        ratio = self.track_scale(analysis)[0]
        sig = target.signature
        measured = np.asarray(sig.dynamic_n, dtype=float)
        present = np.any(measured != 0.0, axis=0)
        total = np.zeros_like(measured)
        t_rel = sig.start_s + np.arange(measured.shape[1]) / sig.sample_rate_hz
        for hyp_i, r_i, xi0, _node, dyn_c, src, v in sources:
            # target's sensors seen from the source wheel at its strike's peak, and the
            # target's samples in the source's time
            dq = sign * (target.position_m - src.position_m)
            d = np.asarray(sig.distance_m, dtype=float) + dq
            t = t_rel + (target.time_s - src.time_s)
            total += 1e3 * ratio * self.predict(dyn_c, hyp_i, r_i, xi0, d, t, v)
        corrected = np.where(present[None, :], measured - total, 0.0).astype(np.float32)
        return dataclasses.replace(target, signature=dataclasses.replace(sig, dynamic_n=corrected))

    def predict(
        self,
        dyn_c: np.ndarray,
        hypothesis: int,
        radius_index: int,
        xi0_m: float,
        distance_m: FloatArray,
        time_s: FloatArray,
        speed_m_s: float,
    ) -> FloatArray:
        """The library's dynamic pad force [kN] of one hypothesis at one radius and alignment,
        at sensors ``distance_m`` ahead of the wheel at the strike's peak and at times
        ``time_s`` from it; 0 outside the library's sensors and window. ``dyn_c``: a grid
        node's curves (c, r, p, K, S) (:meth:`LibraryModel.at_node`)."""
        model = self.model
        row = self.hyp.mix[hypothesis]
        cols = np.flatnonzero(row)
        if not len(cols):
            return np.zeros((len(distance_m), len(time_s)))
        curve = np.tensordot(row[cols], dyn_c[cols, radius_index], axes=(0, 0))  # (p, K, S)
        pa, ka, pb, kb, ok, wp, ia, wx, inside = _alignment(
            model, np.asarray(distance_m, dtype=float), np.asarray(time_s, dtype=float),
            np.array([xi0_m]), speed_m_s,
        )  # fmt: skip
        i0, x1 = ia[0], wx[0].astype(float)
        a = curve[pa[0], ka[0]]  # (J, S)
        b = curve[pb[0], kb[0]]
        va = a[:, i0] * (1 - x1) + a[:, i0 + 1] * x1
        vb = b[:, i0] * (1 - x1) + b[:, i0 + 1] * x1
        w1 = wp[0][:, None]
        out = (1 - w1) * va + w1 * vb
        return np.asarray(np.where(ok[0][:, None] & inside[0][None, :], out, 0.0))

    def estimate_alone(
        self,
        wheel: WheelAnalysis,
        analysis: PassAnalysis,
        *,
        radius_m: float | None = None,
    ) -> WheelEstimate:
        """The estimate of one wheel on its own signatures (no joint match: for a wheel whose
        strikes overlap no other's, or to compare)."""
        return self._estimate_one(wheel, analysis, radius_m=radius_m)

    def _estimate_one(
        self,
        wheel: WheelAnalysis,
        analysis: PassAnalysis,
        *,
        radius_m: float | None = None,
    ) -> WheelEstimate:
        """The estimate of one wheel on its own signatures."""
        model, cfg, hyp = self.model, self.config, self.hyp
        speed = wheel.speed_m_s * 3.6
        load = wheel.static_load_n / 1e3
        notes: list[str] = []
        if not model.speeds[0] <= speed <= model.speeds[-1]:
            notes.append(
                f"speed {speed:.0f} km/h outside the library's {model.speeds[0]:g}–"
                f"{model.speeds[-1]:g} km/h: its nearest speed is used"
            )
        if not model.loads[0] * 0.97 <= load <= model.loads[-1] * 1.03:
            notes.append(
                f"wheel load {load:.0f} kN outside the library's {model.loads[0]:g}–"
                f"{model.loads[-1]:g} kN: its nearest load is used"
            )
        ratio, track_note = self.track_scale(analysis)
        if track_note:
            notes.append(track_note)
        mismatch = max(0.0, abs(ratio - 1) - cfg.track_tolerance) if track_note else 0.0
        force, det, hforce = model.at(speed, load, signatures=False)[1:]
        r_weights = self._radius_weights(radius_m)
        floor_kn = max(analysis.health.noise_floor_n.get(wheel.rail, 200.0), 1.0) / 1e3
        impacts = self.judged(wheel)
        hf_mean = float((r_weights[:, None] * hforce).sum(axis=0).mean())
        # force of every hypothesis: position-averaged, radius-weighted
        f_curve = np.einsum("r,crp->c", r_weights, force) / force.shape[2]
        f_hyp = hyp.mix @ f_curve + (1 - hyp.mix.sum(axis=1)) * hf_mean
        if not impacts:
            loglik = self._not_detected(det, r_weights, floor_kn)
            return self._summarise(loglik, f_hyp, None, None, notes, speed)
        # the signatures are not interpolated between grid speeds and loads (their sharp
        # features move with speed and load): the posterior is made at each of the grid nodes
        # around the wheel's speed and load (two speeds × two or three loads), and the heights
        # are interpolated between them, quantile by quantile
        nodes = self.node_weights(speed, load)
        ctx = (impacts, r_weights, floor_kn, speed, ratio, mismatch)
        parts = [(weight, *self.node_part(iv, il, *ctx)) for (iv, il), weight in nodes.items()]
        return self._combine(parts, notes, speed)

    def node_weights(self, speed_kmh: float, load_kn: float) -> dict[tuple[int, Any], float]:
        """The nodes (speed index, load index, or for the ``signature*`` load interpolations
        the grid loads' weights in the signatures) whose posteriors make the wheel's, with
        their weights: linear in speed, and in load as ``load_interpolation`` says."""
        model, method = self.model, self.config.load_interpolation
        by_speed = load_weights(model.speeds, speed_kmh, self.config.speed_interpolation)
        corners: dict[tuple[int, Any], float] = {}
        if method.startswith("signature"):
            inner = "log" if method == "signature-log" else "linear"
            mixed = tuple(load_weights(model.loads, load_kn, inner))
            for iv, fv in by_speed:
                if fv != 0:
                    corners[(iv, mixed)] = corners.get((iv, mixed), 0.0) + fv
            return corners
        by_load = load_weights(model.loads, load_kn, method)
        for iv, fv in by_speed:
            for il, fl in by_load:
                if fv != 0 and fl != 0:
                    corners[(iv, il)] = corners.get((iv, il), 0.0) + fv * fl
        return corners

    def node_part(
        self,
        iv: int,
        il: int | Sequence[tuple[int, float]],
        impacts: Sequence[Impact],
        r_weights: FloatArray,
        floor_kn: float,
        speed: float,
        ratio: float,
        mismatch: float,
    ) -> tuple[FloatArray, FloatArray, Match | None]:
        """log-likelihood of every hypothesis at grid node (speed ``iv``, load ``il``) for the
        wheel's impacts, each hypothesis's peak contact force there, and the best match of the
        strongest impact."""
        model, hyp = self.model, self.hyp
        dyn_c, force_c, healthy_c = model.at_node(iv, il, speed)
        curves = _NodeCurves.of(dyn_c)
        hf_c = float((r_weights[:, None] * healthy_c).sum(axis=0).mean())
        f_c = np.einsum("r,crp->c", r_weights, force_c) / force_c.shape[2]
        f_hyp_c = hyp.mix @ f_c + (1 - hyp.mix.sum(axis=1)) * hf_c
        total = np.zeros(len(hyp.kind))
        best: tuple[float, Match | None] = (-math.inf, None)
        for imp in impacts:
            ll, m = self._impact(imp, curves, r_weights, floor_kn, speed, ratio, mismatch)
            total += ll
            if imp.dynamic_pad_force_n > best[0]:
                best = (imp.dynamic_pad_force_n, m)
        return total, f_hyp_c, best[1]

    def _combine(
        self,
        parts: list[tuple[float, FloatArray, FloatArray, Match | None]],
        notes: list[str],
        speed_kmh: float,
    ) -> WheelEstimate:
        """One estimate from the posteriors at several grid nodes (weights sum to 1; with
        quadratic load interpolation some are negative): the quantile functions of the height
        are combined with the weights (geometrically with ``load_interpolation = "log"``)."""
        hyp, cfg = self.hyp, self.config
        levels = np.linspace(0.0, 1.0, 1001)
        quants = []
        weights = []
        p_kind = {"healthy": 0.0, "scale": 0.0, "flat": 0.0}
        force = 0.0
        residual = 0.0
        kinds = np.array(hyp.kind)
        best_w, match = -math.inf, None
        for weight, loglik, f_hyp, m in parts:
            lp = loglik + hyp.log_prior
            w = np.exp(lp - lp.max())
            w /= w.sum()
            for k in p_kind:
                p_kind[k] += weight * float(w[kinds == k].sum())
            edges, cdf = _cdf(hyp.height, w, cfg.height_step_mm)
            quants.append(np.interp(levels, cdf, edges))
            weights.append(weight)
            force += weight * float(w @ f_hyp)
            if m is not None:
                residual += weight * m.residual
                if weight > best_w:
                    best_w, match = weight, m
        q = np.array(quants)
        wts = np.array(weights)[:, None]
        quant = (wts * q).sum(axis=0)
        if cfg.height_combination == "geometric" or cfg.load_interpolation == "log":
            positive = np.all(q > 0, axis=0)
            logq = np.log(np.where(positive, q, 1.0))
            quant = np.where(positive, np.exp((wts * logq).sum(axis=0)), quant)
        p_kind = {k: min(1.0, max(0.0, v)) for k, v in p_kind.items()}
        total = sum(p_kind.values())
        p_kind = {k: v / total for k, v in p_kind.items()} if total > 0 else p_kind
        residual = max(0.0, residual)
        quant = np.maximum(quant, 0.0)
        edges = np.maximum.accumulate(quant)
        cdf = levels
        return self._summarise_cdf(edges, cdf, p_kind, force, match, residual, notes, speed_kmh)

    def _radius_weights(self, radius_m: float | None) -> FloatArray:
        radii = self.model.radii
        w = np.zeros(len(radii))
        if radius_m is None:
            w[:] = 1.0 / len(radii)
        else:
            a, b, t = _bracket(radii, radius_m)
            w[a] += 1 - t
            w[b] += t
        return w

    def _not_detected(self, det: FloatArray, r_weights: FloatArray, floor_kn: float) -> FloatArray:
        """log P(no impact found | hypothesis): its strike stays below the threshold."""
        cfg = self.config
        threshold = max(cfg.detection_min_dynamic_n / 1e3, cfg.detection_threshold_sigma * floor_kn)
        a = np.einsum("hc,crp->hrp", self.hyp.mix, det)  # (h, r, p)
        spread = cfg.detection_spread * a + floor_kn
        p = ndtr((threshold - a) / spread)
        p = np.einsum("r,hrp->h", r_weights, p) / det.shape[2]
        return np.log(np.clip(p, 1e-300, 1.0))

    def _impact(
        self,
        imp: Impact,
        curves: _NodeCurves,
        r_weights: FloatArray,
        floor_kn: float,
        speed_kmh: float,
        ratio: float,
        mismatch: float,
    ) -> tuple[FloatArray, Match]:
        """log-likelihood of every hypothesis for one impact, and the best match."""
        model, cfg, hyp = self.model, self.config, self.hyp
        sig = imp.signature
        measured = np.asarray(sig.dynamic_n, dtype=float) / 1e3 / ratio  # (J, N) kN
        n_s = measured.shape[1]
        t = sig.start_s + np.arange(n_s) / sig.sample_rate_hz
        d = np.asarray(sig.distance_m, dtype=float)
        v = speed_kmh / 3.6
        xi0s = np.arange(cfg.xi0_min_m, cfg.xi0_max_m + 1e-9, cfg.xi0_step_m)
        pa, ka, pb, kb, ok, wp, ia, wx, inside = _alignment(model, d, t, xi0s, v)
        n_k = len(model.offsets)
        # bilinear in (position, ξ), gathered straight from the flattened (p, K, S) axes
        n_c, n_r, _, _, n_x = curves.shape
        flat, flat_t = curves.flat, curves.flat_t
        present = np.any(measured != 0.0, axis=0)  # samples inside the recording
        valid = ok[:, :, None] & inside[:, None, :] & present[None, None, :]
        base_a = ((pa * n_k + ka) * n_x).astype(np.int64)
        base_b = ((pb * n_k + kb) * n_x).astype(np.int64)
        wp32 = wp.astype(np.float32)
        ia64 = ia.astype(np.int64)
        measured32 = measured.astype(np.float32)
        peak = float(np.abs(measured).max())
        var0 = np.float32(floor_kn**2 + (cfg.model_error_peak * peak) ** 2)
        temper = max(1.0, cfg.correlation_s * sig.sample_rate_hz)

        err32 = np.float32(cfg.model_error + mismatch)
        # stage 1: the native curves at every alignment, interpolated and scored in one pass
        # (no curves kept), and a healthy wheel (a zero curve); keep the alignments where some
        # curve fits within 25 log units of the best
        n_g = len(xi0s)
        ll_curves = np.empty((n_c * n_r, n_g))
        _bilinear_loglik(
            flat_t, base_a, base_b, wp32, ia64, wx, valid, measured32, var0, err32,
            float(temper), ll_curves,
        )  # fmt: skip
        ll_healthy = np.empty((1, 1, n_g))
        zero = np.zeros((1, 1, n_g, *measured.shape), dtype=np.float32)
        _tempered_loglik(zero, measured32, valid, var0, err32, float(temper), ll_healthy)
        best_g = np.maximum(ll_curves.max(axis=0), ll_healthy[0, 0])
        keep = np.flatnonzero(best_g >= best_g.max() - 25.0)
        # the native curves (c, r, kept g, J, N) at the kept alignments
        sub = np.empty((n_c * n_r, len(keep), *wp.shape[1:], n_s), dtype=np.float32)
        _bilinear_curves(
            flat, base_a[keep], base_b[keep], wp32[keep], ia64[keep], wx[keep], valid[keep], sub
        )
        sub = sub.reshape(n_c, n_r, *sub.shape[1:])
        # stage 2: every fine hypothesis (a sparse linear mix of the native curves) at the kept
        # alignments, mixed and scored in one pass
        ll = np.empty((len(hyp.kind), n_r, len(keep)))
        _mixed_loglik(
            sub,
            hyp.mix_index,
            hyp.mix_weight,
            np.ascontiguousarray(valid[keep]),
            measured32,
            var0,
            err32,
            float(temper),
            ll,
        )
        # the fit's own quality: where the best match misses by more than the noise model
        # allows (reduced chi-square above 1), every variance is scaled up by it (Birge ratio)
        n_valid = max(1, int(valid[keep].sum(axis=(1, 2)).max()))
        birge = max(1.0, -2.0 * temper * float(ll.max()) / n_valid)
        self.last_birge = birge
        ll = ll / birge
        ll_g = _logsumexp(ll, axis=2) - math.log(len(xi0s))  # (h, r)
        with np.errstate(divide="ignore"):
            ll_h = _logsumexp(ll_g + np.log(r_weights)[None, :], axis=1)
        # best match: the MAP hypothesis at its best radius and alignment
        post = ll + hyp.log_prior[:, None, None]
        hi, ri, gk = np.unravel_index(int(np.argmax(post)), post.shape)
        gi = int(keep[gk])
        best = np.einsum("c,cjn->jn", hyp.mix[hi].astype(np.float32), sub[:, ri, gk])
        mask = valid[gi]
        num = float((((measured - best) * mask) ** 2).sum())
        den = float(((measured * mask) ** 2).sum())
        # the misfit beyond what the station's own noise floor explains (a perfect match
        # still leaves the noise): sensor noise must not make a good match "unclassified"
        noise = float(mask.sum()) * (floor_kn / ratio) ** 2
        residual = math.sqrt(max(num - noise, 0.0) / den) if den > 0 else 1.0
        match = Match(
            kind=hyp.kind[hi],
            height_mm=float(hyp.height[hi]),
            length_mm=float(hyp.length[hi]),
            radius_m=float(model.radii[ri]),
            xi0_m=float(xi0s[gi]),
            residual=residual,
            sleepers=tuple(sig.sleepers),
            sample_rate_hz=float(sig.sample_rate_hz),
            start_s=float(sig.start_s),
            measured_kn=(measured * ratio).astype(np.float32),
            predicted_kn=(np.where(mask, best, 0.0) * ratio).astype(np.float32),
            hypothesis=int(hi),
            radius_index=int(ri),
        )
        return ll_h, match

    def _summarise(
        self,
        loglik: FloatArray,
        f_hyp: FloatArray,
        match: Match | None,
        residual: float | None,
        notes: list[str],
        speed_kmh: float,
    ) -> WheelEstimate:
        hyp, cfg = self.hyp, self.config
        lp = loglik + hyp.log_prior
        w = np.exp(lp - lp.max())
        w /= w.sum()
        kinds = np.array(hyp.kind)
        p_kind = {k: float(w[kinds == k].sum()) for k in ("healthy", "scale", "flat")}
        edges, cdf = _cdf(hyp.height, w, cfg.height_step_mm)
        return self._summarise_cdf(
            edges, cdf, p_kind, float(w @ f_hyp), match, residual, notes, speed_kmh
        )

    def _summarise_cdf(
        self,
        edges: FloatArray,
        cdf: FloatArray,
        p_kind: dict[str, float],
        force: float,
        match: Match | None,
        residual: float | None,
        notes: list[str],
        speed_kmh: float,
    ) -> WheelEstimate:
        cfg, model = self.config, self.model
        edges, cdf = with_discrepancy(edges, cdf, speed_kmh, cfg)

        def quantile(q: float) -> float:
            return float(np.interp(q, cdf, edges))

        def above(x: float) -> float:
            i = np.searchsorted(edges, x, side="right")
            if i == 0:
                return 1.0
            if i >= len(edges):
                return 0.0
            e0, e1 = edges[i - 1], edges[i]
            c = cdf[i - 1] + (cdf[i] - cdf[i - 1]) * ((x - e0) / (e1 - e0) if e1 > e0 else 1.0)
            return float(np.clip(1.0 - c, 0.0, 1.0))

        q05, q50, q95 = quantile(0.05), quantile(0.5), quantile(0.95)
        low, mid, high = min(q05, q50), q50, max(q95, q50)
        p_ex = {f"{x:.1f}": above(x) for x in (0.5, 1.0)}
        if match is None:
            defect = "healthy" if p_kind["healthy"] >= 0.5 else max(p_kind, key=lambda k: p_kind[k])
        else:
            defect = max(("scale", "flat"), key=lambda k: p_kind[k])
            if p_kind["healthy"] > 0.5:
                defect = "healthy"
            if residual is not None and residual > cfg.unclassified_residual:
                defect = "unclassified"
                notes.append(
                    f"best match leaves a residual of {residual:.2f} (threshold "
                    f"{cfg.unclassified_residual:g}): nothing in the library explains the impact"
                )
        top = float(model.scale_heights[-1])
        beyond = bool(high >= top - 1e-9 and p_kind["scale"] > 0.05)
        if beyond:
            notes.append(f"the interval reaches the library's highest scale ({top:g} mm)")
        return WheelEstimate(
            defect=defect,
            height_mm=mid,
            low_mm=low,
            high_mm=high,
            p_exceeds=p_ex,
            p_kind=p_kind,
            residual=residual,
            impact_force_kn=force,
            beyond_range=beyond,
            match=match,
            notes=tuple(notes),
            _cdf=(edges, cdf),
        )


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


def estimate_pass(
    analysis: PassAnalysis, estimator: Estimator, wheels: Sequence[WheelAnalysis] | None = None
) -> list[WheelEstimate]:
    """Estimates of ``wheels`` (default: every wheel of the analysis); wheels whose strikes
    overlap are matched jointly, once."""
    joint = estimator.joint_estimates(analysis)
    by_key = {_wheel_key(analysis.wheels[w]): e for w, e in joint.items()}
    return [
        by_key.get(_wheel_key(w)) or estimator.estimate_alone(w, analysis)
        for w in (wheels or analysis.wheels)
    ]


def _radius_of(wheel: WheelAnalysis) -> float | None:
    """The wheel's radius from the vehicle register, where the pass records it."""
    r = getattr(wheel, "wheel_radius_m", None)
    return None if r is None else float(r)


def _wheel_key(wheel: WheelAnalysis) -> tuple[int, int, str]:
    return (wheel.axle_index, wheel.vehicle, wheel.rail)


def select_library(analysis: PassAnalysis, estimators: Sequence[Estimator]) -> Estimator:
    """Of several libraries (one per track class), the one whose track's influence line is
    nearest the pass's: the pass's quasi-static response picks its track class."""
    if not estimators:
        raise LibraryError("no library to select from")
    peak = float(analysis.influence_line.peak)
    return min(estimators, key=lambda e: abs(math.log(peak / e.model.influence_peak)))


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
