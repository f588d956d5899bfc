"""The estimate's model-discrepancy term, its calibration, the load interpolation and the open top.

Expectations are independent of the code under test: a Gaussian convolved with a Gaussian is a
Gaussian whose variance is the sum; a maximum-likelihood fit on records drawn with a known
discrepancy finds it again; Lagrange weights reproduce a quadratic; a power law is exact in log
load. The committed calibration (tests/data/assess/discrepancy-records.npz, from
benchmarks/calibrate_discrepancy.py on the calibration set) must give the estimator's defaults,
and the held-out test set's records (tests/data/assess/test-records.npz, the same script on the
benchmark's test set, never fitted) must be covered at 85–95 % by the intervals it gives: that
is the coverage evidence (issue #29), the calibration records' own coverage only says the fit
converged.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import replace
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from detector.calibration import (
    PARAMETERS,
    Record,
    bootstrap_discrepancy,
    coverage,
    fit_discrepancy,
    load_meta,
    load_records,
    rounded,
    save_records,
)
from detector.estimate import (
    EstimateConfig,
    Estimator,
    LibraryModel,
    _hypotheses,
    load_weights,
    with_discrepancy,
)

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data" / "assess"
Z90 = 1.6448536269514722
OFF = dict(discrepancy_mm=0.0, discrepancy_relative=0.0, discrepancy_speed=0.0)


def _gaussian_cdf(mu: float, s: float, p0: float = 0.0, step: float = 0.005) -> tuple:
    """A posterior N(mu, s²) on a grid (mass 1 − p0), and a point mass p0 at 0."""
    from scipy.special import ndtr

    edges = np.arange(0.0, mu + 8 * s, step)
    cdf = p0 + (1 - p0) * (ndtr((edges - mu) / s) - ndtr(-mu / s)) / (1 - ndtr(-mu / s))
    return edges, np.maximum.accumulate(cdf + 1e-12 * np.arange(len(cdf)))


def _interval(edges: np.ndarray, cdf: np.ndarray) -> tuple[float, float, float]:
    return tuple(float(np.interp(q, cdf, edges)) for q in (0.05, 0.5, 0.95))  # type: ignore[return-value]


def test_without_the_term_nothing_changes() -> None:
    e, c = _gaussian_cdf(1.2, 0.05)
    e2, c2 = with_discrepancy(e, c, 80.0, replace(EstimateConfig(), **OFF))
    assert e2 is e and c2 is c


@pytest.mark.parametrize("height", [0.8, 1.5, 2.5])
@pytest.mark.parametrize("speed", [40.0, 100.0])
def test_the_term_widens_the_interval_as_a_gaussian_sum(height: float, speed: float) -> None:
    """σ² adds: the 90 % half-width becomes 1.645 √(s² + σ_δ²), σ_δ as documented."""
    cfg = replace(
        EstimateConfig(),
        discrepancy_mm=0.06,
        discrepancy_relative=0.05,
        discrepancy_speed=1.0,
        discrepancy_speed_ref_kmh=60.0,
    )
    s = 0.04
    lo, mid, hi = _interval(*with_discrepancy(*_gaussian_cdf(height, s), speed, cfg))
    sigma = math.hypot(0.06, 0.05 * height) * (1 + max(0.0, speed - 60.0) / 100.0)
    assert float(cfg.discrepancy_sigma_mm(np.array([height]), speed)[0]) == pytest.approx(sigma)
    assert mid == pytest.approx(height, abs=0.01)
    # σ_δ varies with h across the kernel: a few % of slack
    assert (hi - lo) / 2 == pytest.approx(Z90 * math.hypot(s, sigma), rel=0.04)


def test_the_healthy_mass_stays_at_zero() -> None:
    cfg = replace(EstimateConfig(), discrepancy_mm=0.1, discrepancy_relative=0.1)
    e, c = with_discrepancy(*_gaussian_cdf(2.0, 0.05, p0=0.7), 60.0, cfg)
    assert float(np.interp(0.0, e, c)) == pytest.approx(0.7, abs=1e-6)
    assert float(np.interp(1.0, e, c)) == pytest.approx(0.7, abs=1e-4)
    assert c[-1] == pytest.approx(1.0, abs=1e-6)
    assert e[0] == 0.0 and np.all(np.diff(c) >= 0)


def _synthetic_records(truth: EstimateConfig, n: int = 400, seed: int = 7) -> list[Record]:
    """Records whose library height is off the truth by δ ~ N(0, σ_δ(h, v)²) (posterior width
    0.04 mm): what the calibration should find again."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        h = float(rng.uniform(0.2, 3.0))
        v = float(rng.uniform(30.0, 110.0))
        sig = float(truth.discrepancy_sigma_mm(np.array([h]), v)[0])
        centre = max(0.06, h + sig * float(rng.standard_normal()))
        e, c = _gaussian_cdf(centre, 0.04, step=0.01)
        b = np.arange(int(math.ceil(e[-1] / 0.01)) + 1) * 0.01
        mass = np.diff(np.interp(b, e, c))
        out.append(Record(v, h, 0.0, mass, 0.01))
    return out


def test_the_fit_finds_a_known_discrepancy_again_and_is_reproducible(tmp_path: Path) -> None:
    truth = replace(
        EstimateConfig(), discrepancy_mm=0.08, discrepancy_relative=0.06, discrepancy_speed=1.5
    )
    records = _synthetic_records(truth, n=800)
    fit = fit_discrepancy(records, replace(EstimateConfig(), **OFF))
    found = replace(EstimateConfig(), **fit)
    # the three parameters trade off against each other; σ_δ itself is what must come back
    for h in (0.5, 1.5, 2.5):
        for v in (40.0, 80.0, 110.0):
            want = float(truth.discrepancy_sigma_mm(np.array([h]), v)[0])
            got = float(found.discrepancy_sigma_mm(np.array([h]), v)[0])
            assert got == pytest.approx(want, rel=0.15), (h, v)
    # the records round-trip through the file, and the fit on them is the same
    save_records(str(tmp_path / "r.npz"), records)
    loaded = load_records(str(tmp_path / "r.npz"))
    assert len(loaded) == len(records)
    off = replace(EstimateConfig(), **OFF)
    assert fit_discrepancy(loaded[:200], off) == pytest.approx(
        fit_discrepancy(records[:200], off), rel=1e-9
    )
    # with the found term, the 90 % intervals cover about 90 % of the truths
    cov, _ = coverage(records, replace(EstimateConfig(), **fit))
    assert 0.85 <= cov <= 0.95


def test_the_bootstrap_interval_holds_the_known_discrepancy_and_narrows_with_data() -> None:
    """On records drawn with a known σ_δ (in passes of ten wheels), the bootstrap's 99 % interval
    of σ_δ holds the truth (two points, two sizes: a 4 % chance of a false failure for an exact
    interval, one draw fixed by the seed), and four times the records give about half its width
    (√n)."""
    truth = replace(
        EstimateConfig(), discrepancy_mm=0.08, discrepancy_relative=0.06, discrepancy_speed=1.5
    )
    off = replace(EstimateConfig(), **OFF)
    widths = []
    for n in (160, 640):
        records = [
            dataclasses.replace(r, group=i // 10)
            for i, r in enumerate(_synthetic_records(truth, n=n, seed=11))
        ]
        iv = bootstrap_discrepancy(records, off, n=30, seed=3, level=0.99)
        for key, h, v in (("sigma_1mm_60", 1.0, 60.0), ("sigma_2mm_100", 2.0, 100.0)):
            want = float(truth.discrepancy_sigma_mm(np.array([h]), v)[0])
            assert iv[key][0] <= want <= iv[key][1], (n, key, iv[key], want)
        widths.append(iv["sigma_2mm_100"][1] - iv["sigma_2mm_100"][0])
    assert 0.3 <= widths[1] / widths[0] <= 0.75


@cache
def _committed() -> tuple[list[Record], dict]:
    records = load_records(str(DATA / "discrepancy-records.npz"))
    return records, json.loads((DATA / "discrepancy-calibration.json").read_text())


def _shipped_library_version() -> str:
    from simulator.library import DEFAULT_LIBRARY

    manifest = json.loads((DEFAULT_LIBRARY / "manifest.json").read_text())
    return f"{manifest['name']}@{manifest['model_hash'][:12]}"


def test_the_records_were_made_with_the_shipped_library() -> None:
    """Records of another library are no evidence about this one: a rebuilt library needs
    benchmarks/calibrate_discrepancy.py run again."""
    _, result = _committed()
    test_meta = load_meta(str(DATA / "test-records.npz"))
    assert result["library"] == test_meta["library"] == _shipped_library_version()
    assert test_meta["settings"] == result["settings"]


def test_coverage_on_the_held_out_test_records() -> None:
    """The 90 % intervals with the calibrated term cover 85–95 % of the held-out test set's true
    heights (records of every defect the estimate reported on benchmarks/evidence_sets.py's
    bench-test-set; ≥ 150 of them, so that the binomial spread at 90 % is ≤ 2.5 points)."""
    records = load_records(str(DATA / "test-records.npz"))
    assert len(records) >= 150
    cfg = EstimateConfig()
    cov, _ = coverage(records, cfg)
    cov0, _ = coverage(records, replace(cfg, **OFF))
    print(f"held-out coverage: {cov:.1%} with the term, {cov0:.1%} without ({len(records)})")
    assert 0.85 <= cov <= 0.95


def test_the_committed_calibration_gives_the_estimators_defaults() -> None:
    """Fitting the committed calibration records again gives the committed parameters, and they
    are EstimateConfig's defaults (benchmarks/calibrate_discrepancy.py, two significant digits)."""
    records, result = _committed()
    assert len(records) == result["records"] >= 300
    cfg = EstimateConfig()
    # the records were made with the estimator's present settings
    assert result["settings"] == {k: getattr(cfg, k) for k in result["settings"]}
    assert set(result["settings"]) >= {"speed_interpolation", "height_extension_mm"}
    raw = replace(cfg, **OFF)
    fit = fit_discrepancy(records, raw)
    assert {k: rounded(v) for k, v in fit.items()} == result["parameters"]
    assert {k: getattr(cfg, k) for k in PARAMETERS} == result["parameters"]
    # σ_δ itself (σ₀ and κ trade off against each other; their own intervals are wide) lies
    # inside its committed 95 % bootstrap interval
    intervals = result["bootstrap"]["intervals_95"]
    assert result["bootstrap"]["resamplings"] >= 100
    found = replace(raw, **fit)
    for key, h, v in (("sigma_1mm_60", 1.0, 60.0), ("sigma_2mm_100", 2.0, 100.0)):
        lo, hi = intervals[key]
        assert lo <= float(found.discrepancy_sigma_mm(np.array([h]), v)[0]) <= hi, key
    # in-sample: the fit did what it is for (the evidence is the held-out test above)
    cov0, _ = coverage(records, raw)
    cov1, _ = coverage(records, cfg)
    assert cov1 > cov0


def test_rounding_keeps_two_digits_and_zeroes_the_optimisers_floor() -> None:
    """Two significant digits (1.2345e-2 → 0.012, 0.5609 → 0.56); a parameter the fit drove to
    its logarithmic floor (2.6e-13) is 0, not 2.6e-13."""
    assert rounded(0.012345) == 0.012 and rounded(0.5609) == 0.56 and rounded(3.26) == 3.3
    assert rounded(2.65e-13) == 0.0 and rounded(float("nan")) == 0.0


def test_load_weights() -> None:
    loads = np.array([27.0, 70.0, 115.0])
    for method in ("linear", "log", "quadratic"):
        for x in (27.0, 40.0, 70.0, 90.0, 115.0):
            w = load_weights(loads, x, method)
            assert sum(v for _, v in w) == pytest.approx(1.0)
        assert load_weights(loads, 10.0, method) == [(0, 1.0)]  # clamped
    # linear in log load: the geometric mean of two grid loads is half way
    (_, a), (_, b) = load_weights(loads, math.sqrt(27 * 70), "log")
    assert a == pytest.approx(0.5) and b == pytest.approx(0.5)
    # Lagrange weights reproduce a quadratic exactly
    q = 0.3 - 0.01 * loads + 2e-4 * loads**2
    for x in (33.0, 55.0, 101.0):
        w = load_weights(loads, x, "quadratic")
        assert sum(v * q[i] for i, v in w) == pytest.approx(0.3 - 0.01 * x + 2e-4 * x * x)
    with pytest.raises(ValueError, match="load_interpolation"):
        load_weights(loads, 50.0, "cubic")


@cache
def _model(extension: float) -> LibraryModel:
    from simulator.library import load_library

    return LibraryModel(
        load_library(DATA / "library-test"), EstimateConfig(height_extension_mm=extension)
    )


def test_the_height_prior_is_open_above_the_librarys_top() -> None:
    """With an extension the heights go on past the library's top with the same prior density,
    their signatures extrapolated along the line through the two highest library heights."""
    model = _model(0.5)
    hyp = _hypotheses(model)
    top = float(model.scale_heights[-1])
    h2 = float(model.scale_heights[-2])
    kinds = np.array(hyp.kind)
    scale = kinds == "scale"
    assert hyp.height[scale].max() == pytest.approx(top + 0.5)
    # same prior density below and above the top
    assert np.ptp(hyp.log_prior[scale]) == pytest.approx(0.0)
    length = float(model.scale_lengths[0])
    i = int(np.flatnonzero(scale & np.isclose(hyp.height, top + 0.5) & (hyp.length == length))[0])
    ca = model.curves.index(("scale", length, h2))
    cb = model.curves.index(("scale", length, top))
    t = (top + 0.5 - h2) / (top - h2)
    expect = np.zeros(len(model.curves))
    expect[ca], expect[cb] = 1 - t, t
    np.testing.assert_allclose(hyp.mix[i], expect)
    # without an extension, nothing above the top
    assert _hypotheses(_model(0.0)).height.max() <= top + 1e-9
    est = Estimator(model)
    assert est.hyp.height.max() == pytest.approx(top + 0.5)


def test_the_estimators_interval_carries_the_term() -> None:
    """On a real strike (freight-scale-1.2mm, the scaled wheel): the interval with the
    calibrated term holds the one without it, its squared half-width grown by about
    (1.645 σ_δ(h, v))², and the median stays where it was."""
    from detector import analyse
    from detector.recording import read_pass
    from simulator.library import load_library

    a = analyse(read_pass(ROOT / "tests" / "data" / "analysis" / "freight-scale-1.2mm.mcap"))
    wheel = a.wheel(2, 3, "left")
    library = load_library(DATA / "library-test")
    cfg = EstimateConfig()
    with_term = Estimator(library, cfg).estimate(wheel, a)
    without = Estimator(library, replace(cfg, **OFF)).estimate(wheel, a)
    assert with_term.low_mm <= without.low_mm and with_term.high_mm >= without.high_mm
    assert with_term.height_mm == pytest.approx(without.height_mm, abs=0.02)
    sigma = float(cfg.discrepancy_sigma_mm(np.array([without.height_mm]), wheel.speed_m_s * 3.6)[0])
    half0 = (without.high_mm - without.low_mm) / 2
    half1 = (with_term.high_mm - with_term.low_mm) / 2
    # a Gaussian posterior would grow by exactly (Z90·σ)² (quadrature); this one is skewed
    # (1.06–1.40 mm about 1.29 mm) and grows by 1.231 of it: pinned regression on this file
    # and tests/data/assess/library-test, within the linear sum half0 + Z90·σ
    assert half1**2 - half0**2 == pytest.approx(1.231 * (Z90 * sigma) ** 2, rel=0.01)
    assert half1 < half0 + Z90 * sigma
