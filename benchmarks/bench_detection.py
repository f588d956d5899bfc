"""Detection rate of the pass analysis on virtual-station passes (issue 8's second figure).

    python benchmarks/bench_detection.py [--passes N] [--workers W] [--heights 0.1,0.2,...]
                                         [--cache DIR]   # keep and reuse the passes

For each speed band and scale height, ``--passes`` passes of one loaded freight wagon are
synthesised (simulator.station, the station's default sensors: 0.2 kN noise, 1 % gain error,
offsets and drift), each with four scaled wheels (axles 1 and 3 on the left, 2 and 4 on the
right; the other four healthy), a speed drawn in the band and, per wheel, an angle drawn
uniformly and a scale length in [40, 100] mm. A case is one scaled wheel: detected when
``detector.analyse`` finds at least one impact of that wheel. The zone (4.9 m) is longer than a
wheel's circumference (3.0 m), so every scaled wheel strikes at least once between two sensors.
Healthy wheels count the false alarms. For each band a healthy loaded wagon on the German
high-irregularity track (``rough-track-healthy``'s station) is analysed with the same settings:
its wheel impacts must be none.

It prints, per band, the detection rate at each height and the smallest height from which every
larger one in the grid is detected in >= 95 % of cases (goal <= 0.3 mm). With the default
``--passes 5`` each cell has 20 cases; fewer passes make a REDUCED run, and the output says so
(a cell of n cases cannot show 95 % with n < 20).
"""

from __future__ import annotations

import argparse
import math
import multiprocessing as mp
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from detector import analyse
from detector.passes import Pass
from detector.recording import read_pass, write_pass
from service.cli.synth import to_pass
from simulator.scenario import Scenario, parse_scenario
from simulator.station import synthesise

BANDS_KMH = ((30.0, 60.0), (60.0, 90.0), (90.0, 120.0))
HEIGHTS_MM = (0.1, 0.2, 0.3, 0.5, 0.8)
SCALED = ((1, "left"), (3, "left"), (2, "right"), (4, "right"))
FULL_PASSES = 5  # 4 cases a pass -> 20 per cell


def scale_pass(speed_kmh: float, height_mm: float, seed: int) -> Scenario:
    rng = np.random.default_rng(seed)
    defects = [
        {
            "axle": axle,
            "side": side,
            "type": "scale",
            "height_mm": height_mm,
            "length_mm": float(rng.uniform(40.0, 100.0)),
            "angle_deg": float(rng.uniform(0.0, 360.0)),
        }
        for axle, side in SCALED
    ]
    return parse_scenario(
        {
            "name": f"detect-{height_mm}mm-{speed_kmh:.0f}kmh",
            "seed": seed,
            "speed": {"speed_kmh": speed_kmh},
            "train": {"vehicles": [{"type": "freight", "load": "loaded", "defects": defects}]},
            "numerics": {"workers": 1},
        }
    )


def rough_pass(speed_kmh: float, seed: int) -> Scenario:
    return parse_scenario(
        {
            "name": f"rough-{speed_kmh:.0f}kmh",
            "seed": seed,
            "speed": {"speed_kmh": speed_kmh},
            "station": {"track": {"roughness": {"level": "high"}}},
            "train": {"vehicles": [{"type": "freight", "load": "loaded"}]},
            "numerics": {"workers": 1},
        }
    )


CACHE: Path | None = None
"""Where synthesised passes are kept (``--cache``): the analysis can be re-run on the same
passes without the simulator (a pass is a pure function of its scenario and the code)."""


def _synthesised(kind: str, speed: float, height: float, seed: int) -> Pass:
    scenario = rough_pass(speed, seed) if kind == "rough" else scale_pass(speed, height, seed)
    path = None
    if CACHE is not None:
        path = CACHE / f"{scenario.name}-{seed}.mcap"
        if path.exists():
            return read_pass(path)
    p = to_pass(synthesise(scenario, workers=1))
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        write_pass(p, path)  # atomic: a cached pass is whole or absent
    return p


def run_one(item: tuple[str, int, float, float, int]) -> dict[str, Any]:
    kind, band, speed, height, seed = item
    started = time.process_time()
    a = analyse(_synthesised(kind, speed, height, seed))
    hits, alarms = [], 0
    for w in a.wheels:
        scaled = (w.axle, w.side) in SCALED and kind == "scale"
        if scaled:
            hits.append(bool(w.wheel_impacts))
        elif w.wheel_impacts:
            alarms += 1
    return {
        "kind": kind,
        "band": band,
        "height": height,
        "hits": hits,
        "alarms": alarms,
        "cpu_s": time.process_time() - started,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--passes", type=int, default=FULL_PASSES, help="passes per cell")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument(
        "--heights", default=",".join(str(h) for h in HEIGHTS_MM), help="scale heights [mm]"
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--cache",
        type=Path,
        default=None,
        help="keep the synthesised passes here and reuse them (e.g. ~/.cache/scalewatch/detection)",
    )
    args = parser.parse_args()
    global CACHE
    CACHE = args.cache.expanduser() if args.cache else None
    heights = tuple(float(h) for h in args.heights.split(","))
    rng = np.random.default_rng(args.seed)
    items: list[tuple[str, int, float, float, int]] = []
    for b, (lo, hi) in enumerate(BANDS_KMH):
        items.append(("rough", b, float(rng.uniform(lo, hi)), 0.0, int(rng.integers(1 << 30))))
        for h in heights:
            for _ in range(args.passes):
                items.append(
                    ("scale", b, float(rng.uniform(lo, hi)), h, int(rng.integers(1 << 30)))
                )
    reduced = args.passes < FULL_PASSES
    print(
        f"{len(items)} passes ({args.passes} per band and height, 4 scaled wheels each), "
        f"{args.workers} workers"
        + (" -- REDUCED run: fewer than 20 cases a cell" if reduced else "")
    )
    started = time.perf_counter()
    run_one(items[0])  # warms the caches (modal track, compiled kernels) before forking
    if args.workers > 1:
        with mp.get_context("fork").Pool(args.workers) as pool:
            results = pool.map(run_one, items, chunksize=1)
    else:
        results = [run_one(i) for i in items]
    wall = time.perf_counter() - started
    cpu = sum(r["cpu_s"] for r in results)
    for b, (lo, hi) in enumerate(BANDS_KMH):
        rates: dict[float, tuple[int, int]] = {}
        alarms = 0
        for r in results:
            if r["band"] != b:
                continue
            alarms += r["alarms"] if r["kind"] == "scale" else 0
            if r["kind"] == "scale":
                n_hit, n = rates.get(r["height"], (0, 0))
                rates[r["height"]] = (n_hit + sum(r["hits"]), n + len(r["hits"]))
        rough = [r["alarms"] for r in results if r["band"] == b and r["kind"] == "rough"]
        smallest = math.nan
        for h in sorted(rates, reverse=True):
            n_hit, n = rates[h]
            if n_hit < 0.95 * n:
                break
            smallest = h
        cells = "  ".join(f"{h:.2f} mm {rates[h][0]}/{rates[h][1]}" for h in sorted(rates))
        print(f"band {lo:.0f}-{hi:.0f} km/h: {cells}")
        print(
            "  smallest scale detected in >= 95 %: "
            + (f"{smallest:.2f} mm" if not math.isnan(smallest) else "none in the grid")
            + f" (goal <= 0.3 mm); false alarms on healthy wheels {alarms}; "
            f"impacts on the healthy wagon on rough track {sum(rough)} (goal 0)"
        )
    print(f"wall {wall:.0f} s, CPU {cpu:.0f} s (sum over the passes)")


if __name__ == "__main__":
    main()
