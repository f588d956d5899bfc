"""Calibrate the estimate's model-discrepancy term (σ₀, κ, γ) on the CALIBRATION set.

    python benchmarks/calibrate_discrepancy.py \
        --out ~/.cache/scalewatch/bench-detector-calibration \
        --records tests/data/assess/discrepancy-records.npz \
        --json tests/data/assess/discrepancy-calibration.json \
        --test-records tests/data/assess/test-records.npz --test-out bench-detector-set

The calibration set is benchmarks/bench_detector.py's generator with other seeds
(``CALIBRATION_SEED`` = 3025, 3026, …; the test set's are 2025, 2026, …; both and their sizes in
benchmarks/evidence_sets.py): the same kind of trains, speeds, loads, scales, flats, sensor errors
and ±15 % track, none of the test set's wheels. ``--out`` keeps its synthesised passes and reuses
them. ``--bootstrap N`` refits N resamplings of its passes and prints the parameters' 95 %
intervals (:func:`detector.calibration.bootstrap_discrepancy`). ``--test-records FILE`` makes the
same records on the held-out *test* set (``--test-out`` keeps its passes; bench_detector.py's
``--out`` is the same set) and prints their coverage with the fitted term: those records are
never fitted, tests/test_calibration.py asserts the 85–95 % coverage on them.

Every pass is assessed with the estimator's settings but the discrepancy term switched off; each
scaled wheel that the estimate reports as a defect (scale or flat, not ``unknown``) gives a
record: its height posterior on a 0.01 mm grid and its true height
(:func:`detector.calibration.record`). The term's parameters are the maximum-likelihood ones on
those records (:func:`detector.calibration.fit_discrepancy`), rounded to two significant digits
(what the estimator's config carries: a library rebuild that moves signatures by 1e-4 must not
move them). ``--records FILE`` writes the records (.npz) and ``--json FILE`` the result, so that
tests/test_calibration.py can fit them again and check the config's defaults.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import json
import multiprocessing as mp
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_detector import CALIBRATION_SEED, TEST_LIBRARY, TEST_SEED, synthesise_set

from benchmarks.evidence_sets import named
from detector import analyse
from detector.assessment import assess_analysis
from detector.calibration import (
    PARAMETERS,
    Record,
    bootstrap_discrepancy,
    coverage,
    fit_discrepancy,
    load_meta,
    load_records,
    log_likelihood,
    record,
    rounded,
    save_records,
)
from detector.estimate import EstimateConfig, Estimator, WheelEstimate
from detector.recording import read_pass
from detector.scoring import pair

SETTINGS = (
    "discrepancy_speed_ref_kmh",
    "load_interpolation",
    "speed_interpolation",
    "height_combination",
    "height_extension_mm",
)
"""The estimator's settings the records depend on (a test checks them against the config)."""
SPEED_BANDS = ((0.0, 50.0), (50.0, 80.0), (80.0, 100.0), (100.0, 200.0))


class _Recording(Estimator):
    """An estimator that keeps every estimate it makes (by wheel)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.made: dict[tuple[int, int, str], WheelEstimate] = {}

    def _keep(self, wheel: Any, e: WheelEstimate) -> WheelEstimate:
        self.made[(wheel.vehicle, wheel.axle, wheel.side)] = e
        return e

    # every way detector.assessment.assess_analysis gets a wheel's estimate
    def estimate(self, wheel: Any, analysis: Any, *, radius_m: float | None = None) -> Any:
        return self._keep(wheel, super().estimate(wheel, analysis, radius_m=radius_m))

    def estimate_alone(self, wheel: Any, analysis: Any, *, radius_m: float | None = None) -> Any:
        return self._keep(wheel, super().estimate_alone(wheel, analysis, radius_m=radius_m))

    def joint_estimates(self, analysis: Any, pairs: Any = None) -> Any:
        joint = super().joint_estimates(analysis, pairs)
        for index, e in joint.items():
            self._keep(analysis.wheels[index], e)
        return joint


_EST: _Recording | None = None
"""The estimator the pool's forked workers inherit (:func:`collect`)."""


def _records_of(job: tuple[int, Path]) -> list[Record]:
    """The records of one pass (``group`` its index in the set)."""
    group, path = job
    est = _EST
    assert est is not None
    a = analyse(read_pass(path))
    est.made.clear()
    rows = assess_analysis(a, library=est)
    truth = json.loads(path.with_suffix(".json").read_text())
    out = []
    if not est.made:
        raise RuntimeError(f"{path.name}: the assessment made no estimate this script saw")
    for w in pair(rows, truth):
        e = est.made.get((w.row["vehicle"], w.row["axle"], w.row["side"]))
        if w.kind != "scale" or e is None or w.row["level"] == "unknown":
            continue
        if w.row["defect"] not in ("scale", "flat"):
            continue
        out.append(record(e, float(w.row["speed_kmh"]), w.true_height, group=group))
    return out


def collect(passes: list[Path], est: _Recording, workers: int = 1) -> list[Record]:
    """Every pass's records, in the passes' order (``workers`` forked processes)."""
    global _EST
    _EST = est
    records: list[Record] = []
    jobs = list(enumerate(passes))
    if workers > 1:
        with mp.get_context("fork").Pool(workers) as pool:
            results = pool.imap(_records_of, jobs)
            for path, got in zip(passes, results, strict=True):
                records += got
                print(f"  {path.stem}: {len(records)} records so far", flush=True)
    else:
        for job in jobs:
            records += _records_of(job)
            print(f"  {job[1].stem}: {len(records)} records so far", flush=True)
    return records


def by_speed(records: list[Record], cfg: EstimateConfig) -> str:
    out = []
    for lo, hi in SPEED_BANDS:
        sel = [r for r in records if lo <= r.speed_kmh < hi]
        if sel:
            out.append(f"{lo:g}–{hi:g} km/h {coverage(sel, cfg)[0]:.1%} (n {len(sel)})")
    return ", ".join(out)


def main() -> None:
    from simulator.library import DEFAULT_LIBRARY, load_library

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--passes",
        type=int,
        default=named("calibration-set").passes,
        help="passes of the calibration set (default: benchmarks/evidence_sets.py's)",
    )
    ap.add_argument("--library", type=Path, default=None)
    ap.add_argument("--out", type=Path, default=Path("bench-detector-calibration"))
    ap.add_argument("--records", type=Path, default=None, help="write the records (.npz)")
    ap.add_argument("--json", type=Path, default=None, help="write the result (.json)")
    ap.add_argument("--bootstrap", type=int, default=200, help="bootstrap refits (0: none)")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="assessing processes")
    ap.add_argument("--test-records", type=Path, default=None, help="records of the test set")
    ap.add_argument("--test-out", type=Path, default=Path("bench-detector-set"))
    ap.add_argument(
        "--from-records",
        type=Path,
        default=None,
        help="fit the records of an earlier run (.npz) instead of assessing the set again",
    )
    args = ap.parse_args()
    library = args.library or (
        DEFAULT_LIBRARY if (DEFAULT_LIBRARY / "manifest.json").exists() else TEST_LIBRARY
    )
    base = EstimateConfig()
    raw = replace(base, discrepancy_mm=0.0, discrepancy_relative=0.0, discrepancy_speed=0.0)
    if args.from_records:
        records = load_records(str(args.from_records))
        meta = load_meta(str(args.from_records))
        print(f"{len(records)} records of {args.from_records}: {meta}")
    else:
        est = _Recording(load_library(library), raw)
        print(f"calibration set (seeds from {CALIBRATION_SEED}), library {est.version}")
        passes, _, skipped = synthesise_set(args.passes, args.out, calibration=True)
        records = collect(passes, est, args.workers)
        print(f"{len(records)} records from {len(passes)} passes ({skipped} seeds skipped)")
        meta = {
            "calibration_seed": CALIBRATION_SEED,
            "passes": len(passes),
            "skipped": skipped,
            "library": est.version,
            "settings": {k: getattr(raw, k) for k in SETTINGS},
        }
    fit = fit_discrepancy(records, raw)
    chosen = {k: rounded(v) for k, v in fit.items()}
    cfg = replace(raw, **chosen)
    cov0, _ = coverage(records, raw)
    cov1, _ = coverage(records, cfg)
    print("maximum likelihood: " + ", ".join(f"{k} = {v:.4g}" for k, v in fit.items()))
    print("rounded (the config's): " + ", ".join(f"{k} = {v:g}" for k, v in chosen.items()))
    print(f"log-likelihood: {log_likelihood(records, raw):.1f} without, "
          f"{log_likelihood(records, cfg):.1f} with the term")  # fmt: skip
    print(f"90 % coverage on the calibration records: {cov0:.1%} without, {cov1:.1%} with")
    print(f"  by speed without: {by_speed(records, raw)}")
    print(f"  by speed with:    {by_speed(records, cfg)}")
    sig = cfg.discrepancy_sigma_mm(np.array([0.5, 1.0, 2.0, 3.0]), 60.0)
    print("σ_δ at 60 km/h for 0.5 / 1 / 2 / 3 mm: " + " / ".join(f"{s:.3f}" for s in sig))
    intervals = bootstrap_discrepancy(records, raw, n=args.bootstrap) if args.bootstrap else {}
    for name, (lo, hi) in intervals.items():
        print(
            f"  95 % bootstrap interval ({args.bootstrap} resamplings of the passes): "
            f"{name} {lo:.4g} … {hi:.4g}"
        )
    test_result: dict[str, Any] = {}
    if args.test_records and args.from_records:
        test_records = load_records(str(args.test_records))  # made by an earlier run
        print(f"{len(test_records)} TEST records of {args.test_records}: never fitted")
    elif args.test_records:
        n_test = named("bench-test-set").passes
        print(f"test set (seeds from {TEST_SEED}, {n_test} passes): never fitted")
        test_passes, _, test_skipped = synthesise_set(n_test, args.test_out)
        test_records = collect(test_passes, est, args.workers)  # the calibration's estimator
        test_meta = {
            "test_seed": TEST_SEED,
            "passes": len(test_passes),
            "skipped": test_skipped,
            "library": est.version,
            "settings": meta["settings"],
        }
        save_records(str(args.test_records), test_records, test_meta)
    if args.test_records:
        t0, _ = coverage(test_records, raw)
        t1, _ = coverage(test_records, cfg)
        print(
            f"90 % coverage on the {len(test_records)} TEST records: "
            f"{t0:.1%} without, {t1:.1%} with"
        )
        print(f"  by speed with: {by_speed(test_records, cfg)}")
        test_result = {
            "test_records": len(test_records),
            "test_coverage_without": t0,
            "test_coverage_with": t1,
        }
    defaults = {k: getattr(base, k) for k in PARAMETERS}
    if defaults != chosen:
        print(f"NOTE: EstimateConfig's defaults {defaults} differ from this calibration")
    if args.records and not args.from_records:
        save_records(str(args.records), records, meta)
    if args.json:
        result = {
            **meta,
            "records": len(records),
            "maximum_likelihood": fit,
            "parameters": chosen,
            "coverage_without": cov0,
            "coverage_with": cov1,
            "bootstrap": {"resamplings": args.bootstrap, "intervals_95": intervals},
            **test_result,
        }
        args.json.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
