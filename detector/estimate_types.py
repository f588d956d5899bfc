"""Estimate: its settings and what it says of a wheel.

:class:`EstimateConfig` (every setting of the estimate; docs/detector.md, "Estimate", gives each
and its calibration), :class:`Match` (the best-matching library curve of one impact) and
:class:`WheelEstimate` (the posterior summary of one wheel). Part of :mod:`detector.estimate`,
which re-exports them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from detector.analysis import AnalysisConfig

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
    discrepancy_mm: float = 0.0045
    """Model discrepancy (Kennedy & O'Hagan 2001, doi:10.1111/1467-9868.00294) in height:
    the true height of a defect is the library's height plus δ ~ N(0, σ_δ²), σ_δ = √(σ₀² +
    (κ h)²) × (1 + γ max(0, v − v_ref) / 100 km/h). σ₀ [mm] (calibrated on the calibration set,
    benchmarks/calibrate_discrepancy.py; docs/detector.md gives the values and the data)."""
    discrepancy_relative: float = 0.052
    """κ of the model discrepancy: its part proportional to the height."""
    discrepancy_speed: float = 0.0
    """γ of the model discrepancy: its growth with speed above ``discrepancy_speed_ref_kmh``
    (per 100 km/h). 0 since the half-space library (issue #28): the calibration set's records do
    not need it (maximum likelihood 3e-13, 95 % interval 0–2.0)."""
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
