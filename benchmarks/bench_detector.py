"""Benchmark of the pass analysis (detector.analyse) and the assessment (issue #9).

    python benchmarks/bench_detector.py            # 60-axle pass + a 2-pass subset of the set
    python benchmarks/bench_detector.py --passes 10   # the whole ≥ 300-wheel test set (slow)
    python benchmarks/bench_detector.py --library DIR # another library (default: the shipped
                                                      # one if installed, else the tests')
    python benchmarks/bench_detector.py --set second-model  # the second model's passes (issue 20)

**Second-model set** (``--set second-model``, issue 20): ≥ 200 wheels of one- to three-vehicle
passes (freight wagons and passenger cars, 10–160 km/h, 20–125 kN, scales, fresh and worn
flats) made by ``benchmarks/reference_model`` — a deliberately different implementation of the
same physics (Hertz spring on the wheel-centre trajectory, modal rail on discrete supports, an
exponential integrator) — through the project's writer and station noise; generated once into
``--out``/second-model (``python -m benchmarks.reference_model.testset``) and assessed with the
same library. Both sets print the same figures, plus issue 20's (signed error, speed and load
bands, each limit, ``unknown`` rates, missed exceedances: benchmarks/reference_model/figures.py).

**Assessment test set** (:func:`test_set_scenarios`): ten virtual-station passes of four freight
wagons (320 wheels), whose cases are not on the library grid: speeds uniform 30–110 km/h, wheel
loads uniform 29.4–115 kN (empty to loaded), radii 0.435–0.479 m, two thirds of the wheels
defective (a third healthy), of those 15 % flats (20–80 mm) and the rest scales with heights
uniform 0.1–3.0 mm and lengths uniform 50–150 mm at random angles; sensor noise 0.8 kN (2 % of
a loaded wheel's static pad force), gain error σ 3 %, one voided sleeper per pass, track
stiffnesses and dampings (pads, ballast, sub-layers) scaled by a factor uniform in ±15 % per pass.
Rail roughness is *off*: with roughness the station's static equilibrium failed for some bogie
runs (each wheel's initial guess read the rail surface under the last wheel; fixed in
simulator/solver.py), and the set keeps it off so that its figures stay comparable; seeds whose
runs would fail are skipped. By default two passes (64 wheels) run and the figures are over
them (it says so); the synthesis time is extrapolated to the whole set.

The 60-axle pass of the analysis goal (15 loaded and empty freight wagons, 60 km/h, the
station's default sensors: 0.2 kN noise, 1 % gain error, offsets and drift) is built from the
simulator's static influence line of the station track (simulator.station.influence_lines) — a
quasi-static pass, quick to make, with no impacts. It prints the wall and CPU time of
``analyse`` (goal ≤ 1 s on one core; on a shared machine the CPU time is the figure to read)
and the errors of axle count, speed and loads against the known train.

The 60-axle pass of the assessment goal (≤ 2 s) is the virtual station's dynamic run of a whole
train with defects (:data:`SIXTY_AXLE_DYNAMIC`: 15 freight wagons at 60 km/h, one wheel in ten
defective), synthesised once (about 30 s on 2 cores) into ``--out`` and reused: the
assessment's cost is mostly the matching of each impact, so the pass must have them. It prints
the time of analysis + estimate + rules (best of 3, after a warm-up), its impacts, and its
verdict accuracy.

**Calibration set**: the same generator with other seeds (``CALIBRATION_SEED``; ``--calibration``
prints its figures). The estimator's model-discrepancy term is calibrated on it by
``benchmarks/calibrate_discrepancy.py``, and so were the choices of docs/detector.md ("Speed and
load", "An open top"); nothing is tuned on the test set.

Issue 8's second figure (the smallest scale detected in ≥ 95 % of cases per speed band, no
impact on a healthy train on rough track) is ``benchmarks/bench_detection.py``.
"""

from __future__ import annotations

import os
import time
from datetime import UTC, datetime

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.evidence_sets import CALIBRATION_SEED, TEST_SEED, named
from detector import analyse
from detector.passes import Pass
from detector.recording import PassMetadata, Sensor, Vehicle
from simulator.params import TrackParams
from simulator.station import influence_lines


def sixty_axle_pass(seed: int = 0) -> tuple[Pass, np.ndarray, float]:
    rng = np.random.default_rng(seed)
    spacing, k_sleepers, fs, v = 0.5435, 10, 10_000.0, 60 / 3.6
    track = TrackParams(n_sleepers=60, l_sl=spacing)
    first = 25
    xs, infl = influence_lines(track, list(range(first, first + k_sleepers)), step=0.01)
    x_first = (first - 1) * spacing
    wagon, centres, wheelbase = 13.92, 8.65, 1.85
    behind, loads = [], []
    for w in range(15):
        load = 115e3 if w % 3 else 29.4e3
        for c in (-0.5, 0.5):
            for a in (-0.5, 0.5):
                behind.append(w * wagon + 0.5 * wagon + c * centres + a * wheelbase)
                loads.append(load * (1 + 0.02 * rng.standard_normal()))
    behind_a = np.array(behind) - behind[0]
    lead_in = 10 * spacing
    duration = (lead_in + (k_sleepers - 1) * spacing + behind_a[-1] + lead_in) / v
    t = np.arange(int(duration * fs)) / fs
    front = -lead_in + v * t
    out = np.zeros((2 * k_sleepers, len(t)))
    for b, p in zip(behind_a, loads, strict=True):
        x = x_first + front - b
        for j in range(k_sleepers):
            col = p * np.interp(x, xs, infl[:, j], left=0.0, right=0.0)
            out[2 * j] += col
            out[2 * j + 1] += col
    for i in range(out.shape[0]):
        gain = 1 + 0.01 * rng.standard_normal()
        out[i] = gain * out[i] + 300 * rng.standard_normal() + 100 * rng.standard_normal() * t
        out[i] += 200 * rng.standard_normal(len(t))
    sensors = [
        Sensor(sleeper=s, rail=r, unit="kN", position_m=(s - 1) * spacing)
        for s in range(1, k_sleepers + 1)
        for r in ("left", "right")
    ]
    meta = PassMetadata(
        station_id="BENCH",
        direction="increasing",
        start_time=datetime(2025, 3, 1, tzinfo=UTC),
        consist=tuple(
            Vehicle(vehicle_type="freight", orientation="a_end_leading", axles=4) for _ in range(15)
        ),
    )
    return Pass.from_loads(out, sensors, fs, meta, spacing), np.array(loads), v


ROOT = Path(__file__).resolve().parents[1]
TEST_LIBRARY = ROOT / "tests" / "data" / "assess" / "library-test"
TRACK_FIELDS = ("k_pad", "c_pad", "k_s01", "k_s12", "k_s23", "k_s34", "c_s34")


# TEST_SEED (the test set's passes use seeds 2025, 2026, …) and CALIBRATION_SEED (the calibration
# set: the same generator with seeds 3025, 3026, …, on which the estimator's model-discrepancy
# term is calibrated by benchmarks/calibrate_discrepancy.py) come from benchmarks/evidence_sets.py,
# where every set's role is recorded. Nothing is ever tuned on the test set.


SET_GENERATOR: dict[str, Any] = {
    "locomotives": 0,
    "wagons": 4,
    "wagon_type": "freight",
    "wheel_load_kn": [29.4, 115],
    "wheel_radius_m": [0.435, 0.479],
    "defect_fraction": 0.667,
    "flat_fraction": 0.15,
    "scale_height_mm": [0.1, 3.0],
    "scale_length_mm": [50, 150],
    "flat_length_mm": [20, 80],
}
"""The test set's train generator (each pass adds its seed)."""


def test_set_scenarios(
    n: int, seed: int = TEST_SEED, prefix: str = "bench-set"
) -> list[tuple[dict[str, Any], float]]:
    """The test set's scenarios (as dicts) and each one's track scale factor; with
    ``seed=CALIBRATION_SEED`` (and another ``prefix``) the calibration set."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        speed = float(rng.uniform(30, 110))
        track_factor = float(rng.uniform(0.85, 1.15))
        void = int(rng.integers(1, 11))
        scenario = {
            "name": f"{prefix}-{i}",
            "seed": seed + i,
            "speed": {"speed_kmh": speed},
            "station": {
                "sensors": {"noise_kn": 0.8, "gain_error": 0.03},
                "track": {
                    "voided_sleepers": [
                        {"sleeper": void, "rail": str(rng.choice(["left", "right"])),
                         "ballast_factor": 0.05}
                    ]
                },
            },
            "generator": SET_GENERATOR | {"seed": seed + i},
        }  # fmt: skip
        out.append((scenario, track_factor))
    return out


SIXTY_AXLE_SEED = named("sixty-axle").first_seed

SIXTY_AXLE_DYNAMIC = {
    "name": "sixty-axles-defects",
    "description": "15 freight wagons at 60 km/h, one wheel in ten defective (scales, flats)",
    "seed": SIXTY_AXLE_SEED,
    "speed": {"speed_kmh": 60},
    "station": {"sensors": {"noise_kn": 0.8, "gain_error": 0.03}},
    "generator": SET_GENERATOR | {"seed": SIXTY_AXLE_SEED, "wagons": 15, "defect_fraction": 0.1},
}
"""The 60-axle pass of the assessment-speed goal: the virtual station's dynamic run of a whole
train with defects (a real train seldom has one wheel in ten defective: a heavy case)."""


def sixty_axle_dynamic(out: Path) -> Path:
    """The dynamic 60-axle pass with defects, synthesised once into ``out``."""
    from detector.recording import write_pass
    from service.cli.synth import to_pass
    from simulator.scenario import parse_scenario
    from simulator.station import synthesise

    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{SIXTY_AXLE_DYNAMIC['name']}.mcap"
    if not path.exists():
        t0 = time.perf_counter()
        result = synthesise(parse_scenario(SIXTY_AXLE_DYNAMIC, str(SIXTY_AXLE_DYNAMIC["name"])))
        write_pass(to_pass(result), path)
        path.with_suffix(".json").write_text(json.dumps(result.truth()))
        print(f"  (synthesised in {time.perf_counter() - t0:.0f} s: {path})")
    return path


def _perturbed_track(factor: float) -> Any:
    """simulator.station_track.TrackParams (what the station builds each rail's track with) with the
    stiffnesses and dampings scaled by ``factor``."""
    from simulator.params import TrackParams

    defaults = TrackParams()

    def make(**kwargs: Any) -> TrackParams:
        for name in TRACK_FIELDS:
            kwargs.setdefault(name, getattr(defaults, name) * factor)
        return TrackParams(**kwargs)

    return make


def synthesise_set(
    n: int, out: Path, *, calibration: bool = False, first: int = 0
) -> tuple[list[Path], float, int]:
    """Synthesise passes ``first`` … ``n - 1`` of the test set (or, with ``calibration``, of the
    calibration set) into ``out`` (reused when there); returns the passes, the synthesis wall
    time, and the number of seeds skipped."""
    import simulator.station as station
    import simulator.station_track as station_track
    from detector.recording import write_pass
    from service.cli.synth import to_pass
    from simulator.scenario import parse_scenario

    out.mkdir(parents=True, exist_ok=True)
    made, wall, skipped = [], 0.0, 0
    original = station_track.TrackParams
    scenarios = (
        test_set_scenarios(n, CALIBRATION_SEED, "calibration-set")
        if calibration
        else test_set_scenarios(n)
    )
    for data, factor in scenarios[first:]:
        path = out / f"{data['name']}.mcap"
        if not path.exists():
            scenario = parse_scenario(data, data["name"])
            station_track.TrackParams = _perturbed_track(factor)  # type: ignore[misc]
            t0 = time.perf_counter()
            try:
                result = station.synthesise(scenario)
            except Exception as exc:  # the station's static-equilibrium failure: skip the seed
                skipped += 1
                print(f"  {data['name']}: skipped ({type(exc).__name__}: {exc})")
                continue
            finally:
                station_track.TrackParams = original  # type: ignore[misc]
            wall += time.perf_counter() - t0
            write_pass(to_pass(result), path)
            truth = result.truth() | {"track_factor": factor}
            path.with_suffix(".json").write_text(json.dumps(truth))
        made.append(path)
    return made, wall, skipped


def second_model_set(n: int | None, out: Path) -> tuple[list[Path], float, int]:
    """The second model's passes (issue 20), made once into ``out/second-model``."""
    import sys

    sys.path.insert(0, str(ROOT))
    from benchmarks.reference_model.testset import PASSES, generate

    t0 = time.perf_counter()
    paths = generate(out / "second-model", n or PASSES, verbose=False)
    return paths, time.perf_counter() - t0, 0


def pair_known(
    rows: list[dict[str, Any]], truth: dict[str, Any]
) -> tuple[list[Any], list[Any], int]:
    """detector.scoring.pair that keeps going (benchmarks/reference_model/figures.py)."""
    import sys

    sys.path.insert(0, str(ROOT))
    from benchmarks.reference_model.figures import pair_known as pair_rows

    return pair_rows(rows, truth)


def issue20_lines(wheels: list[Any]) -> list[str]:
    """Issue 20's figures (benchmarks/reference_model/figures.py)."""
    import sys

    sys.path.insert(0, str(ROOT))
    from benchmarks.reference_model.figures import figure_lines

    return figure_lines(wheels)


def bench_assessment(args: argparse.Namespace) -> None:
    from detector.assessment import assess_analysis, estimator
    from detector.recording import read_pass
    from detector.scoring import score
    from simulator.library import DEFAULT_LIBRARY

    library = args.library or (
        DEFAULT_LIBRARY if (DEFAULT_LIBRARY / "manifest.json").exists() else TEST_LIBRARY
    )
    est = estimator(library)
    print(f"\nassessment test set: library {est.version} ({library})")
    if args.calibration:
        print("  the CALIBRATION set (seeds from 3025), not the test set")
    second = args.set == "second-model"
    if second:
        print("  the SECOND MODEL's set (benchmarks/reference_model), not the own station's")
        passes, synth_s, skipped = second_model_set(args.passes, args.out)
    else:
        args.passes = args.passes or 2
        passes, synth_s, skipped = synthesise_set(
            args.passes, args.out, calibration=args.calibration
        )
    if synth_s and not second:
        print(
            f"  synthesis {synth_s:.0f} s for {len(passes)} passes; the 10-pass set would take "
            f"about {synth_s / max(1, len(passes)) * 10:.0f} s (extrapolated)"
        )
    wheels, assess_s, assess_cpu, n_wheels = [], 0.0, 0.0, 0
    for path in passes:
        t0, c0 = time.perf_counter(), time.process_time()
        a = analyse(read_pass(path))
        rows = assess_analysis(a, library=est)
        assess_s += time.perf_counter() - t0
        assess_cpu += time.process_time() - c0
        n_wheels += len(rows)
        known, extra, missing = pair_known(rows, json.loads(path.with_suffix(".json").read_text()))
        wheels += known
        if extra or missing:
            print(
                f"  {path.stem}: {len(extra)} reported wheel(s) not in the train, "
                f"{missing} not reported"
            )
    subset = "" if second or args.passes >= 10 else f" (a subset: {args.passes} of the 10 passes)"
    print(f"  figures over {n_wheels} wheels{subset}; {skipped} seed(s) skipped")
    s = score(wheels)
    for line in s.lines():
        print("  " + line)
    print("  issue 20's figures:")
    for line in issue20_lines(wheels):
        print("    " + line)
    if n_wheels:
        print(
            f"  wheels per second (analysis + estimate + rules): {n_wheels / assess_s:.1f} "
            f"(wall), {n_wheels / assess_cpu:.1f} (CPU)"
        )
    print("  goals: MAE ≤ 0.15 mm, coverage 85–95 %, verdict accuracy ≥ 97 %, false alarms ≤ 1 %,")
    print("         watch on healthy ≤ 3 %, a 60-axle pass assessed in ≤ 2 s")
    for miss in s.misses:
        print("  miss: " + miss)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--passes", type=int, default=None, help="passes of the set (own: 2, 10 all; second: all)"
    )
    ap.add_argument(
        "--set",
        choices=("own", "second-model"),
        default="own",
        help="the own station's test set or the second model's (issue 20)",
    )
    ap.add_argument("--library", type=Path, default=None)
    ap.add_argument("--out", type=Path, default=Path("bench-detector-set"))
    ap.add_argument("--no-assessment", action="store_true")
    ap.add_argument(
        "--calibration",
        action="store_true",
        help="the calibration set instead of the test set (what calibrate_discrepancy.py uses)",
    )
    args = ap.parse_args()
    if args.set == "second-model":
        bench_assessment(args)
        return
    p, loads, v = sixty_axle_pass()
    analyse(p)  # warm up (imports, caches)
    times, cpu = [], []
    for _ in range(3):
        t0, c0 = time.perf_counter(), time.process_time()
        a = analyse(p)
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    est = np.array([w.static_load_n for w in a.wheels]).reshape(-1, 2).mean(axis=1)
    speed_err = max(abs(w.speed_m_s / v - 1) for w in a.wheels)
    print(f"60-axle pass: {p.n_sensors} channels × {p.n_samples} samples ({p.duration_s:.1f} s)")
    print(f"  axles found           {a.n_axles} (of 60)")
    print(f"  analyse wall time     {min(times):.2f} s (best of 3; goal ≤ 1 s on one core)")
    print(f"  analyse CPU time      {min(cpu):.2f} s (best of 3)")
    print(f"  worst speed error     {100 * speed_err:.2f} %")
    if a.n_axles == 60:
        print(f"  worst load error      {100 * float(np.max(np.abs(est / loads - 1))):.2f} %")
    print(f"  impacts (none true)   {len([i for i in a.impacts if not i.track_defect])}")
    if args.no_assessment:
        return
    from detector.assessment import assess_analysis, estimator
    from simulator.library import DEFAULT_LIBRARY

    library = args.library or (
        DEFAULT_LIBRARY if (DEFAULT_LIBRARY / "manifest.json").exists() else TEST_LIBRARY
    )
    est = estimator(library)
    t0, c0 = time.perf_counter(), time.process_time()
    assess_analysis(analyse(p), library=est)
    print(
        f"  assessed (analysis + estimate + rules) in {time.perf_counter() - t0:.2f} s, "
        f"CPU {time.process_time() - c0:.2f} s (no impacts in this quasi-static pass; goal ≤ 2 s)"
    )
    from detector.recording import read_pass
    from detector.scoring import pair, score

    dynamic = sixty_axle_dynamic(args.out)
    dyn_pass = read_pass(dynamic)
    assess_analysis(analyse(dyn_pass), library=est)  # warm up (the kernels' first call)
    runs = []
    for _ in range(3):
        t0, c0 = time.perf_counter(), time.process_time()
        a = analyse(dyn_pass)
        rows = assess_analysis(a, library=est)
        runs.append((time.perf_counter() - t0, time.process_time() - c0))
    wall, cpu_s = min(runs)
    impacts = sum(1 for w in a.wheels for i in w.wheel_impacts if i.observable)
    truth = json.loads(dynamic.with_suffix(".json").read_text())
    defective = sum(1 for w in truth["wheels"] if w["defect_type"] != "healthy")
    scored = score(pair(rows, truth))
    print(
        f"60-axle pass with defects ({SIXTY_AXLE_DYNAMIC['description']}: {len(rows)} wheels, "
        f"{defective} defective, {impacts} impacts matched): assessed in {wall:.2f} s, "
        f"CPU {cpu_s:.2f} s (best of 3; goal ≤ 2 s)"
    )
    verdict = "n/a" if scored.verdict_accuracy is None else f"{scored.verdict_accuracy:.1%}"
    print(f"  its verdicts: {scored.lines()[0]}; verdict accuracy {verdict}")
    bench_assessment(args)


if __name__ == "__main__":
    main()
