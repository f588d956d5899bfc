"""The second model's test set: one- and many-vehicle passes, seeded and reproducible.

    nice python -m benchmarks.reference_model.testset [--out DIR] [--passes 18]

(``DIR`` default ``bench-detector-set/second-model``, git-ignored.) Each pass (seed ``SEED + i``)
draws: 1–3 vehicles (freight wagons 70 %, passenger cars 30 %), a constant speed uniform in 10–50,
50–80 or 80–160 km/h (pass i in band i mod 3), per vehicle a static wheel load uniform 20–125 kN
and a left/right ratio 1 ± 0.05, per axle a radius uniform 0.435–0.479 m, and per wheel a defect
with probability 0.55: a scale (65 %: height uniform 0.3–3 mm, length 40–150 mm) or a flat (35 %,
half fresh chords of 25–90 mm, half worn flats of 30–120 mm; truth height = depth), at a random
angle; the track's pad and ballast stiffness and damping × a factor uniform 0.9–1.1; sensors as the
project's own test set (noise 0.8 kN, gain error σ 3 %, offsets and drift at the station's
defaults). Passes already in ``--out`` are kept (delete them to remake); a ``summary.json`` lists
every pass with its wheels, defects and CPU time.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from ..evidence_sets import SECOND_MODEL_SEED, named
from .profile import Defect
from .station import PassSpec, WagonSpec

SEED = SECOND_MODEL_SEED
PASSES = named("second-model").passes
SPEED_BANDS_KMH = ((10.0, 50.0), (50.0, 80.0), (80.0, 160.0))
"""Pass i draws its speed uniformly in band i mod 3 (so every band of the figures is filled)."""


def draw_passes(n: int = PASSES, seed: int = SEED) -> list[PassSpec]:
    """The set's passes (pure function of ``n`` and ``seed``; pass i uses seed ``seed + i``)."""
    out = []
    for i in range(n):
        rng = np.random.default_rng(seed + i)
        n_vehicles = int(rng.integers(1, 4))
        low, high = SPEED_BANDS_KMH[i % 3]
        speed = float(rng.uniform(low, high))
        wagons = []
        for _ in range(n_vehicles):
            vtype = "freight" if rng.random() < 0.7 else "passenger"
            load = float(rng.uniform(20, 125))
            ratio = float(1 + rng.uniform(-0.05, 0.05))
            radii = tuple(float(r) for r in rng.uniform(0.435, 0.479, 4))
            defects: dict[tuple[int, str], Defect] = {}
            for axle in range(1, 5):
                for side in ("left", "right"):
                    if rng.random() >= 0.55:
                        continue
                    angle = float(rng.uniform(0, 2 * math.pi))
                    if rng.random() < 0.65:
                        h = float(rng.uniform(0.3, 3.0)) * 1e-3
                        length = float(rng.uniform(40, 150)) * 1e-3
                        defects[(axle, side)] = Defect("scale", length, h, angle=angle)
                    elif rng.random() < 0.5:
                        length = float(rng.uniform(25, 90)) * 1e-3
                        defects[(axle, side)] = Defect("flat", length, shape="fresh", angle=angle)
                    else:
                        length = float(rng.uniform(30, 120)) * 1e-3
                        defects[(axle, side)] = Defect("flat", length, shape="worn", angle=angle)
            wagons.append(WagonSpec(vtype, load, ratio, radii, defects))
        out.append(
            PassSpec(
                name=f"second-model-{i}",
                seed=seed + i,
                speed_kmh=speed,
                wagons=wagons,
                track_factor=float(rng.uniform(0.9, 1.1)),
            )
        )
    return out


def generate(out: Path, n: int = PASSES, seed: int = SEED, verbose: bool = True) -> list[Path]:
    """Write the set's passes into ``out`` (those already there are kept) and its summary."""
    from .recording import write

    out.mkdir(parents=True, exist_ok=True)
    paths, summary = [], []
    for spec in draw_passes(n, seed):
        path = out / f"{spec.name}.mcap"
        t0 = time.process_time()
        if not (path.exists() and path.with_suffix(".json").exists()):
            write(spec, out)
        truth = json.loads(path.with_suffix(".json").read_text())
        entry: dict[str, Any] = {
            "name": spec.name,
            "speed_kmh": round(spec.speed_kmh, 2),
            "vehicles": [w.vehicle_type for w in spec.wagons],
            "wheels": len(truth["wheels"]),
            "defects": sum(w["defect_type"] != "healthy" for w in truth["wheels"]),
            "cpu_s": round(float(truth["stats"]["cpu_s"]), 2),
        }
        summary.append(entry)
        paths.append(path)
        if verbose:
            print(f"  {entry} ({time.process_time() - t0:.1f} s CPU now)", flush=True)
    (out / "summary.json").write_text(json.dumps({"seed": seed, "passes": summary}, indent=1))
    return paths


def main() -> None:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("bench-detector-set/second-model"))
    ap.add_argument("--passes", type=int, default=PASSES)
    ap.add_argument("--seed", type=int, default=SEED)
    args = ap.parse_args()
    paths = generate(args.out, args.passes, args.seed)
    wheels = sum(len(json.loads(p.with_suffix(".json").read_text())["wheels"]) for p in paths)
    print(f"{len(paths)} passes, {wheels} wheels in {args.out}")


if __name__ == "__main__":
    main()
