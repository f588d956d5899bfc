"""Every data set the detector's choices and figures rest on: its role, its passes, its seeds.

This is the one place that says which set is which (issue #29); the benchmarks take their seeds
from here and ``tests/test_evidence_sets.py`` fails if two sets share a seed or a pass.

Roles:

- ``tuning`` — a choice of the detector was made looking at it (correlation time, model errors,
  residual threshold, the strike-overlap and track-defect logic, the load interpolation). Tests
  on it check behaviour (the right wheel exceeds, a flat is a flat), never accuracy.
- ``calibration`` — the model-discrepancy term (σ₀, κ, γ) is fitted on it
  (benchmarks/calibrate_discrepancy.py), and nothing else.
- ``test`` — no choice was ever made looking at it; only figures are read off it: the CI floor
  and the interval coverage the suite asserts, the detector benchmark's tables.

A *generated* set is a generator and a first seed: pass ``i`` is synthesised with seed
``first_seed + i``. A *committed* set is scenario files whose ``seed:`` field is the pass's seed.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
ROLES = ("tuning", "calibration", "test")
CALIBRATION_SEED = 3025
TEST_SEED = 2025
SECOND_MODEL_SEED = 4025


@dataclass(frozen=True)
class EvidenceSet:
    name: str
    role: str
    what: str
    scenarios: tuple[str, ...] = ()
    """Committed scenario files (repository paths), one pass each."""
    first_seed: int | None = None
    passes: int = 0
    """Generated sets: pass ``i`` has seed ``first_seed + i``, ``passes`` of them as used."""
    generator: str = ""
    """Generated sets: the function that draws the passes."""

    def seeds(self) -> list[int]:
        if self.first_seed is not None:
            return [self.first_seed + i for i in range(self.passes)]
        return [int(yaml.safe_load((ROOT / s).read_text())["seed"]) for s in self.scenarios]


ANALYSIS_SCENARIOS = (
    "simulator/scenarios/freight-scale-1.2mm.yaml",
    "simulator/scenarios/passenger-scale-0.7mm.yaml",
    "simulator/scenarios/mixed-flat.yaml",
    "simulator/scenarios/healthy-freight.yaml",
    "simulator/scenarios/rough-track-healthy.yaml",
    "simulator/scenarios/dipped-weld-healthy.yaml",
    "tests/data/scenarios/faults-decreasing.yaml",
)

SETS: tuple[EvidenceSet, ...] = (
    EvidenceSet(
        "analysis-fixtures",
        "tuning",
        "the virtual station's named passes (tests/data/analysis/*.mcap); the estimator's "
        "correlation time, model errors and residual threshold were set on them",
        scenarios=ANALYSIS_SCENARIOS,
    ),
    EvidenceSet(
        "tuning-set",
        "tuning",
        "two generator trains of three freight wagons (the CI floor's passes until issue #29); "
        "not committed: tests/data/assess/make_test_set.py tuning",
        scenarios=(
            "tests/data/assess/tuning-set-55.yaml",
            "tests/data/assess/tuning-set-85.yaml",
        ),
    ),
    EvidenceSet(
        "strike-fixtures",
        "tuning",
        "constructed one-wagon passes whose strikes land together (issue #20's overlap and "
        "track-defect logic was built on them; tests/data/strikes)",
        scenarios=(
            "tests/data/strikes/three-scales-one-rail.yaml",
            "tests/data/strikes/dipped-weld-scales.yaml",
            "tests/data/strikes/bogie-mates-overlap.yaml",
        ),
    ),
    EvidenceSet(
        "calibration-set",
        "calibration",
        "the benchmark's four-wagon generator trains (30–110 km/h, ±15 % track, a voided "
        "sleeper): the discrepancy term's records",
        first_seed=CALIBRATION_SEED,
        passes=20,
        generator="benchmarks.bench_detector.test_set_scenarios",
    ),
    EvidenceSet(
        "ci-test",
        "test",
        "the held-out CI test set: two generator trains of three freight wagons, 48 wheels "
        "(tests/data/assess/ci-test-*.mcap, scored by test_assessment's CI floor)",
        scenarios=("tests/data/assess/ci-test-55.yaml", "tests/data/assess/ci-test-85.yaml"),
    ),
    EvidenceSet(
        "bench-test-set",
        "test",
        "the benchmark's four-wagon generator trains, the calibration set's generator with its "
        "own seeds: bench_detector's figures and the coverage records the suite asserts on",
        first_seed=TEST_SEED,
        passes=10,
        generator="benchmarks.bench_detector.test_set_scenarios",
    ),
    EvidenceSet(
        "sixty-axle",
        "test",
        "the 60-axle dynamic pass of the assessment-speed goal (bench_detector)",
        first_seed=60,
        passes=1,
        generator="benchmarks.bench_detector.SIXTY_AXLE_DYNAMIC",
    ),
    EvidenceSet(
        "second-model",
        "test",
        "passes of the independent second physics model (benchmarks/reference_model), assessed "
        "with the shipped library",
        first_seed=SECOND_MODEL_SEED,
        passes=18,
        generator="benchmarks.reference_model.testset.draw_passes",
    ),
)


def named(name: str) -> EvidenceSet:
    """The set called ``name``."""
    for s in SETS:
        if s.name == name:
            return s
    raise KeyError(f"no evidence set {name!r}; known: {', '.join(s.name for s in SETS)}")
