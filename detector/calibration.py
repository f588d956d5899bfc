"""Calibration of the estimate's model-discrepancy term on a calibration set.

The library match gives a posterior over the height that carries the measurement noise only;
the station's track (±15 %), radii and lengths between the library's, and the interpolation
between its grid points add an error that it does not see. Following Kennedy & O'Hagan (2001),
"Bayesian calibration of computer models", J. R. Stat. Soc. B 63(3), 425–464,
doi:10.1111/1467-9868.00294, that error is a discrepancy term: the true height of a defect is
the library's height plus δ ~ N(0, σ_δ(h, v)²) with

    σ_δ(h, v) = √(σ₀² + (κ h)²) × (1 + γ max(0, v − v_ref) / 100 km/h)

(``EstimateConfig.discrepancy_sigma_mm``), and its parameters (σ₀, κ, γ) are estimated by
maximum likelihood (the plug-in estimate of Kennedy & O'Hagan's section 4.5) from wheels of known
height: each wheel's posterior without the term, convolved with it, evaluated at the true
height. The data are a *calibration set* made with other seeds than the test set's
(benchmarks/calibrate_discrepancy.py); nothing is fitted on the test set.

Only wheels that the estimate reports as defective (scale or flat) enter the fit: the term is
the error of a defect's height, and a wheel reported healthy has no such height (its mass at 0
is kept as it is). A small uniform outlier share (``outlier``) keeps one wheel that nothing
explains from setting the width for all.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize
from scipy.special import ndtr

from detector.estimate import EstimateConfig, WheelEstimate, cdf_at, with_discrepancy

FloatArray = NDArray[np.float64]

PARAMETERS = ("discrepancy_mm", "discrepancy_relative", "discrepancy_speed")


@dataclass(frozen=True)
class Record:
    """One calibration wheel: its posterior without the discrepancy term on a grid, and truth.

    ``mass`` is the posterior mass in the bins [k·step, (k+1)·step) of the height (above 0);
    ``p0`` the mass at 0 (healthy)."""

    speed_kmh: float
    true_mm: float
    p0: float
    mass: FloatArray
    step_mm: float
    group: int = -1
    """The pass the wheel came from (its index in the set; −1 unknown): the bootstrap resamples
    whole passes, since wheels of one pass share its speed, track and sensors."""

    @property
    def centres(self) -> FloatArray:
        return (np.arange(len(self.mass), dtype=np.float64) + 0.5) * self.step_mm


def record(
    estimate: WheelEstimate,
    speed_kmh: float,
    true_mm: float,
    step_mm: float = 0.01,
    group: int = -1,
) -> Record:
    """A calibration record of an estimate made *without* the discrepancy term."""
    if estimate._cdf is None:
        raise ValueError("record: the estimate carries no distribution")
    edges, cdf = estimate._cdf
    n = max(1, int(math.ceil(float(edges[-1]) / step_mm)))
    b = np.arange(n + 1, dtype=np.float64) * step_mm
    c = cdf_at(edges, cdf, b)
    return Record(float(speed_kmh), float(true_mm), float(c[0]), np.diff(c), step_mm, group)


ZERO_BELOW = 1e-6
"""A fitted parameter below this is 0: the fit works on the parameters' logarithms and cannot
reach 0 itself, so a term the records do not need ends at the optimiser's floor (1e-13 or so)."""


def rounded(x: float, digits: int = 2) -> float:
    """``x`` to ``digits`` significant digits (what the estimator's config carries: a library
    rebuild that moves signatures by 1e-4 must not move it); 0 below :data:`ZERO_BELOW`."""
    if abs(x) < ZERO_BELOW or not math.isfinite(x):
        return 0.0
    return round(x, digits - 1 - int(math.floor(math.log10(abs(x)))))


def _stack(records: Sequence[Record]) -> tuple[FloatArray, ...]:
    """The records as arrays: masses (n × bins, zero-padded), bin centres, speeds, truths,
    defect shares."""
    n_b = max(len(r.mass) for r in records)
    step = records[0].step_mm
    if any(abs(r.step_mm - step) > 1e-12 for r in records):
        raise ValueError("records: one grid step for all")
    mass = np.zeros((len(records), n_b))
    for i, r in enumerate(records):
        mass[i, : len(r.mass)] = r.mass
    centres = (np.arange(n_b, dtype=np.float64) + 0.5) * step
    speed = np.array([r.speed_kmh for r in records], dtype=np.float64)
    true = np.array([r.true_mm for r in records], dtype=np.float64)
    cont = np.maximum(1e-12, 1.0 - np.array([r.p0 for r in records], dtype=np.float64))
    return mass, centres, speed, true, cont


def log_likelihood(
    records: Sequence[Record] | tuple[FloatArray, ...],
    cfg: EstimateConfig,
    outlier: float = 0.02,
    top_mm: float = 4.0,
) -> float:
    """Σ log of each record's true height's density under its posterior with the discrepancy
    term of ``cfg`` (the same convolution as :func:`detector.estimate.with_discrepancy`, on
    the record's grid), mixed with a uniform outlier share over 0 … ``top_mm``. The density is
    that of the defect part (the term applies to a defect's height, not to a healthy wheel)."""
    mass, g, speed, true, cont = records if isinstance(records, tuple) else _stack(records)
    sig = np.maximum(cfg.discrepancy_sigma_mm(g[None, :], speed[:, None]), 1e-6)
    norm = np.maximum(1.0 - ndtr(-g[None, :] / sig), 1e-12)
    z = (true[:, None] - g[None, :]) / sig
    dens = np.exp(-0.5 * z * z) / (math.sqrt(2 * math.pi) * sig * norm)
    p = (mass * dens).sum(axis=1) / cont
    return float(np.log((1 - outlier) * p + outlier / top_mm).sum())


def fit_discrepancy(
    records: Sequence[Record],
    base: EstimateConfig | None = None,
    *,
    outlier: float = 0.02,
    start: tuple[float, float, float] = (0.05, 0.05, 0.5),
) -> dict[str, float]:
    """Maximum-likelihood (σ₀, κ, γ) of the discrepancy term on ``records`` (Nelder–Mead on
    their logarithms; deterministic). Returns the ``EstimateConfig`` fields by name."""
    base = base or EstimateConfig()
    if not records:
        raise ValueError("fit_discrepancy: no records")

    def cfg_of(x: FloatArray) -> EstimateConfig:
        s0, k, g = np.exp(x)
        return replace(
            base,
            discrepancy_mm=float(s0),
            discrepancy_relative=float(k),
            discrepancy_speed=float(g),
        )

    stacked = _stack(records)

    def neg(x: FloatArray) -> float:
        return -log_likelihood(stacked, cfg_of(x), outlier)

    x0 = np.log(np.maximum(np.array(start, dtype=float), 1e-4))
    res = minimize(neg, x0, method="Nelder-Mead", options={"xatol": 1e-3, "fatol": 1e-3})
    best = cfg_of(res.x)
    return {name: float(getattr(best, name)) for name in PARAMETERS}


def coverage(
    records: Sequence[Record], cfg: EstimateConfig, level: float = 0.9
) -> tuple[float, FloatArray]:
    """Share of records whose true height lies in the central ``level`` interval of the
    posterior with the discrepancy term (exactly as the estimate reports it), and each
    record's interval (n × 2) [mm]."""
    lo_q, hi_q = (1 - level) / 2, 1 - (1 - level) / 2
    inside, out = [], []
    for r in records:
        edges = np.arange(len(r.mass) + 1, dtype=np.float64) * r.step_mm
        cdf = r.p0 + np.concatenate([[0.0], np.cumsum(r.mass)])
        cdf = np.maximum.accumulate(cdf + 1e-12 * np.arange(len(cdf)))
        e, c = with_discrepancy(edges, cdf, r.speed_kmh, cfg)
        lo, mid, hi = (float(np.interp(q, c, e)) for q in (lo_q, 0.5, hi_q))
        lo, hi = min(lo, mid), max(hi, mid)
        out.append((lo, hi))
        inside.append(lo <= r.true_mm <= hi)
    return float(np.mean(inside)) if inside else math.nan, np.array(out)


def save_records(path: str, records: Sequence[Record], meta: dict[str, Any] | None = None) -> None:
    """The records as one compressed .npz (ragged masses concatenated), with ``meta`` (where
    they came from) as JSON."""
    np.savez_compressed(
        path,
        meta=np.array(json.dumps(meta or {})),
        speed_kmh=np.array([r.speed_kmh for r in records]),
        true_mm=np.array([r.true_mm for r in records]),
        p0=np.array([r.p0 for r in records]),
        step_mm=np.array([r.step_mm for r in records]),
        lengths=np.array([len(r.mass) for r in records]),
        group=np.array([r.group for r in records], dtype=np.int64),
        mass=np.concatenate([r.mass for r in records]) if records else np.zeros(0),
    )


def load_meta(path: str) -> dict[str, Any]:
    """What :func:`save_records` was given as ``meta``."""
    with np.load(path) as z:
        return dict(json.loads(str(z["meta"]))) if "meta" in z.files else {}


def load_records(path: str) -> list[Record]:
    with np.load(path) as z:
        ends = np.cumsum(z["lengths"])
        starts = ends - z["lengths"]
        groups = z["group"] if "group" in z.files else np.full(len(ends), -1)
        return [
            Record(float(v), float(t), float(p), z["mass"][a:b].astype(float), float(s), int(g))
            for v, t, p, s, a, b, g in zip(
                z["speed_kmh"],
                z["true_mm"],
                z["p0"],
                z["step_mm"],
                starts,
                ends,
                groups,
                strict=True,
            )
        ]


def bootstrap_discrepancy(
    records: Sequence[Record],
    base: EstimateConfig | None = None,
    *,
    n: int = 200,
    seed: int = 0,
    level: float = 0.95,
) -> dict[str, tuple[float, float]]:
    """Percentile bootstrap intervals (Efron & Tibshirani 1993, ch. 13) of the maximum-likelihood
    (σ₀, κ, γ) and of σ_δ at 1 mm / 60 km/h and 2 mm / 100 km/h: ``n`` refits on the records of
    passes drawn with replacement (a cluster bootstrap: a pass's wheels share its speed, track
    and sensors, so they are not independent; records without a pass count one each)."""
    base = base or EstimateConfig()
    groups: dict[int, list[Record]] = {}
    for i, r in enumerate(records):
        groups.setdefault(r.group if r.group >= 0 else -1 - i, []).append(r)
    keys = sorted(groups)
    rng = np.random.default_rng(seed)
    draws: dict[str, list[float]] = {
        name: [] for name in (*PARAMETERS, "sigma_1mm_60", "sigma_2mm_100")
    }
    for _ in range(n):
        pick = rng.choice(len(keys), size=len(keys), replace=True)
        sample = [r for k in pick for r in groups[keys[k]]]
        fit = fit_discrepancy(sample, base)
        cfg = replace(
            base,
            discrepancy_mm=fit["discrepancy_mm"],
            discrepancy_relative=fit["discrepancy_relative"],
            discrepancy_speed=fit["discrepancy_speed"],
        )
        for name in PARAMETERS:
            draws[name].append(fit[name])
        draws["sigma_1mm_60"].append(float(cfg.discrepancy_sigma_mm(np.array([1.0]), 60.0)[0]))
        draws["sigma_2mm_100"].append(float(cfg.discrepancy_sigma_mm(np.array([2.0]), 100.0)[0]))
    q = ((1 - level) / 2 * 100, (1 + level) / 2 * 100)
    return {
        k: (float(np.percentile(v, q[0])), float(np.percentile(v, q[1]))) for k, v in draws.items()
    }
