"""Regenerate the virtual-station passes the analysis tests use (tests/test_analysis.py).

    python tests/data/analysis/make_fixtures.py [SCENARIO ...]      # synthesise
    python tests/data/analysis/make_fixtures.py --from DIR [...]     # quantise DIR/NAME.mcap
    python tests/data/analysis/make_fixtures.py --out DIR [...]      # write elsewhere

tests/test_analysis.py::test_fixture_regenerates re-synthesises the smallest one
(``dipped-weld-healthy``) and compares it with the committed file, so a station change that
moves the passes fails there until the fixtures are regenerated with this script.

Each pass is what ``scalewatch synth NAME --out NAME.mcap --truth-json NAME.json`` writes, stored
with a 10 N resolution (stored sample = round(load / 10 N), calibration gain 0.01 kN): a real
option of the recording format that keeps the files small; the quantisation (σ 2.9 N) is far
below the sensors' 200 N noise. The truth JSON is kept whole (wheels, impacts, sensors).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import numpy as np

from detector.recording import ChannelCalibration, Pass, read_pass, write_pass

HERE = Path(__file__).parent
SCENARIOS = (
    "healthy-freight",
    "freight-scale-1.2mm",
    "passenger-scale-0.7mm",
    "mixed-flat",
    "rough-track-healthy",
    "dipped-weld-healthy",
    str(HERE.parent / "scenarios" / "faults-decreasing.yaml"),
)
RESOLUTION_KN = 0.01


def quantise(p: Pass) -> Pass:
    """The same pass stored as whole multiples of 10 N (gain 0.01, offset 0, unit kN)."""
    kn = p.loads() / 1e3
    samples = np.rint(kn / RESOLUTION_KN).astype(np.float32)
    sensors = tuple(s.model_copy(update={"unit": "kN"}) for s in p.sensors)
    layout = p.layout.model_copy(
        update={
            "calibration": tuple(
                ChannelCalibration(sleeper=s.sleeper, rail=s.rail, gain=RESOLUTION_KN)
                for s in sensors
            )
        }
    )
    return dataclasses.replace(p, samples=samples, sensors=sensors, layout=layout)


def stem_of(name: str) -> str:
    return Path(name).stem if name.endswith((".yaml", ".yml", ".json")) else name


def make(name: str, out: Path = HERE, workers: int | None = None) -> Path:
    """Synthesise scenario ``name`` and write OUT/STEM.mcap (quantised) and OUT/STEM.json."""
    from service.cli.synth import to_pass
    from simulator.scenario import load_scenario
    from simulator.station import synthesise

    result = synthesise(load_scenario(name), workers=workers)
    return write(stem_of(name), to_pass(result), result.truth(), out)


def write(stem: str, p: Pass, truth: dict[str, object], out: Path) -> Path:
    out.mkdir(parents=True, exist_ok=True)
    write_pass(quantise(p), out / f"{stem}.mcap")
    (out / f"{stem}.json").write_text(json.dumps(truth, indent=1))
    return out / f"{stem}.mcap"


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("names", nargs="*")
    ap.add_argument("--from", dest="source", type=Path, default=None)
    ap.add_argument("--out", type=Path, default=HERE)
    ap.add_argument("--workers", type=int, default=None)
    args = ap.parse_args()
    for name in args.names or SCENARIOS:
        stem = stem_of(name)
        if args.source is not None:
            p = read_pass(args.source / f"{stem}.mcap")
            truth = json.loads((args.source / f"{stem}.json").read_text())
            path = write(stem, p, truth, args.out)
        else:
            path = make(name, args.out, args.workers)
        print(f"{stem}: {path.stat().st_size / 1e6:.2f} MB", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
