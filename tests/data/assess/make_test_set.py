"""Regenerate the assessment tests' data (tests/test_assessment.py).

    python tests/data/assess/make_test_set.py library      # the test library (minutes)
    python tests/data/assess/make_test_set.py passes       # the held-out CI test set (minutes each)
    python tests/data/assess/make_test_set.py tuning [DIR] # the tuning set, not committed

``library``: ``scalewatch library build --grid library-test.yaml --out library-test`` (the
reduced grid, fast path, dt 2e-5 s). ``passes``: each ``ci-test-*.yaml`` synthesised by the
virtual station and stored like the analysis fixtures (10 N resolution,
tests/data/analysis/make_fixtures.py), with its whole truth JSON. ``tuning``: the same for each
``tuning-set-*.yaml`` into DIR (default ``~/.cache/scalewatch/tuning-set``): the passes the
estimator's correlation time, model errors and residual threshold were set on, kept out of every
test (benchmarks/evidence_sets.py says which set is which).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

HERE = Path(__file__).parent
ROOT = HERE.parents[2]


def synthesise_into(pattern: str, out: Path) -> None:
    """Synthesise every scenario ``HERE/pattern`` and store its pass and truth in ``out``."""
    sys.path.insert(0, str(ROOT))
    from detector.recording import write_pass
    from service.cli.synth import to_pass
    from simulator.scenario import load_scenario
    from simulator.station import synthesise
    from tests.data.analysis.make_fixtures import quantise

    out.mkdir(parents=True, exist_ok=True)
    for path in sorted(HERE.glob(pattern)):
        result = synthesise(load_scenario(path))
        write_pass(quantise(to_pass(result)), out / f"{path.stem}.mcap")
        (out / f"{path.stem}.json").write_text(json.dumps(result.truth(), indent=1))
        print(f"{path.stem}: {(out / f'{path.stem}.mcap').stat().st_size / 1e6:.2f} MB")


def main() -> int:
    what = sys.argv[1:] or ["library", "passes"]
    if "library" in what:
        from simulator.library import build_library, load_grid

        build_library(load_grid(HERE / "library-test.yaml"), HERE / "library-test")
    if "passes" in what:
        synthesise_into("ci-test-*.yaml", HERE)
    if "tuning" in what:
        rest = what[what.index("tuning") + 1 :]
        out = Path(rest[0]) if rest else Path.home() / ".cache" / "scalewatch" / "tuning-set"
        synthesise_into("tuning-set-*.yaml", out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
