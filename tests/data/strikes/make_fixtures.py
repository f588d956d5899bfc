"""Regenerate the constructed passes of tests/test_track_vs_wheel.py and
tests/test_overlapping_strikes.py (issue 20, causes 1 and 2).

    python tests/data/strikes/make_fixtures.py [NAME ...]

Each NAME.yaml here is a one-wagon scenario whose defect angles are set so that strikes land
where the test needs them (the YAML says where); the pass is what ``scalewatch synth`` writes,
stored at 10 N resolution like tests/data/analysis/ (its ``make_fixtures.write``), with the
station's truth beside it (NAME.json). ``test_strike_fixture_regenerates`` synthesises one again
and compares it with the committed file.
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
from pathlib import Path
from types import ModuleType

HERE = Path(__file__).parent
SCENARIOS = ("three-scales-one-rail", "dipped-weld-scales", "bogie-mates-overlap")


def _analysis_fixtures() -> ModuleType:
    path = HERE.parent / "analysis" / "make_fixtures.py"
    spec = importlib.util.spec_from_file_location("analysis_make_fixtures", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def make(name: str, out: Path = HERE, workers: int | None = None) -> Path:
    """Synthesise HERE/NAME.yaml and write OUT/NAME.mcap (quantised) and OUT/NAME.json."""
    from service.cli.synth import to_pass
    from simulator.scenario import load_scenario
    from simulator.station import synthesise

    result = synthesise(load_scenario(HERE / f"{name}.yaml"), workers=workers)
    return Path(_analysis_fixtures().write(name, to_pass(result), result.truth(), out))


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("names", nargs="*")
    ap.add_argument("--out", type=Path, default=HERE)
    ap.add_argument("--workers", type=int, default=None)
    args = ap.parse_args()
    for name in args.names or SCENARIOS:
        path = make(name, args.out, args.workers)
        print(f"{name}: {path.stat().st_size / 1e6:.2f} MB", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
