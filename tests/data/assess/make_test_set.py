"""Regenerate the assessment tests' data (tests/test_assessment.py).

    python tests/data/assess/make_test_set.py library      # the test library (minutes)
    python tests/data/assess/make_test_set.py passes       # the CI test set (minutes each)

``library``: ``scalewatch library build --grid library-test.yaml --out library-test`` (the
reduced grid, fast path, dt 2e-5 s). ``passes``: each ``ci-set-*.yaml`` synthesised by the
virtual station and stored like the analysis fixtures (10 N resolution,
tests/data/analysis/make_fixtures.py), with its whole truth JSON.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

HERE = Path(__file__).parent
ROOT = HERE.parents[2]


def main() -> int:
    what = sys.argv[1:] or ["library", "passes"]
    if "library" in what:
        from simulator.library import build_library, load_grid

        build_library(load_grid(HERE / "library-test.yaml"), HERE / "library-test")
    if "passes" in what:
        sys.path.insert(0, str(ROOT))
        from detector.recording import write_pass
        from service.cli.synth import to_pass
        from simulator.scenario import load_scenario
        from simulator.station import synthesise
        from tests.data.analysis.make_fixtures import quantise

        for path in sorted(HERE.glob("ci-set-*.yaml")):
            result = synthesise(load_scenario(path))
            write_pass(quantise(to_pass(result)), HERE / f"{path.stem}.mcap")
            (HERE / f"{path.stem}.json").write_text(json.dumps(result.truth(), indent=1))
            print(f"{path.stem}: {(HERE / f'{path.stem}.mcap').stat().st_size / 1e6:.2f} MB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
