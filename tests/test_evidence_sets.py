"""The detector's data sets keep their roles apart (issue #29; benchmarks/evidence_sets.py).

A figure is evidence only on passes no choice was made on: these tests fail when two sets share a
seed or a pass, when a committed pass belongs to no set, when the committed records or passes
were made from other seeds than the registry says, and when the CI floor or the coverage test
reads anything but a test set.
"""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path
from typing import Any

import yaml

from benchmarks.evidence_sets import ROLES, SETS, named
from detector.calibration import load_meta

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data"


def _scenario_body(path: str) -> dict[str, Any]:
    """A scenario without the parts that name it (name, description): what makes the pass."""
    data = yaml.safe_load((ROOT / path).read_text())
    return {k: v for k, v in data.items() if k not in ("name", "description")}


def test_every_set_has_a_role_a_unique_name_and_passes() -> None:
    names = [s.name for s in SETS]
    assert len(names) == len(set(names))
    for s in SETS:
        assert s.role in ROLES, s.name
        assert s.seeds(), s.name
        assert bool(s.scenarios) != (s.first_seed is not None), s.name  # one kind or the other
        for path in s.scenarios:
            assert (ROOT / path).is_file(), path
    assert {s.role for s in SETS} == set(ROLES)


def test_no_two_sets_share_a_seed() -> None:
    seen = Counter(seed for s in SETS for seed in s.seeds())
    shared = {
        seed: [s.name for s in SETS if seed in s.seeds()] for seed, n in seen.items() if n > 1
    }
    assert not shared, f"seeds in more than one pass: {shared}"


def test_no_two_sets_share_a_pass() -> None:
    files = Counter(path for s in SETS for path in s.scenarios)
    assert all(n == 1 for n in files.values()), files
    bodies = [json.dumps(_scenario_body(p), sort_keys=True) for s in SETS for p in s.scenarios]
    assert len(bodies) == len(set(bodies)), "two scenario files make the same pass"
    # the generated sets: the same generator with disjoint seed ranges
    from benchmarks.bench_detector import test_set_scenarios

    calibration, test = named("calibration-set"), named("bench-test-set")
    assert calibration.generator == test.generator
    a = {json.dumps(d["generator"], sort_keys=True) for d, _ in test_set_scenarios(
        calibration.passes, calibration.first_seed or 0)}  # fmt: skip
    b = {json.dumps(d["generator"], sort_keys=True) for d, _ in test_set_scenarios(
        test.passes, test.first_seed or 0)}  # fmt: skip
    assert len(a) == calibration.passes and len(b) == test.passes and not a & b


def test_every_committed_pass_belongs_to_one_set_and_carries_its_seed() -> None:
    """Each committed pass with a truth file (tests/data/**/NAME.mcap + NAME.json) is a listed
    scenario's, and was synthesised with that scenario's seed."""
    listed = {Path(p).stem: p for s in SETS for p in s.scenarios}
    for mcap in sorted(DATA.rglob("*.mcap")):
        truth_file = mcap.with_suffix(".json")
        if not truth_file.exists():
            continue
        assert mcap.stem in listed, f"{mcap.relative_to(ROOT)} belongs to no evidence set"
        scenario = listed[mcap.stem]
        truth = json.loads(truth_file.read_text())
        assert truth["seed"] == yaml.safe_load((ROOT / scenario).read_text())["seed"], mcap


def test_the_ci_floor_and_the_coverage_test_read_only_test_sets() -> None:
    from tests import test_assessment

    ci = named("ci-test")
    assert ci.role == "test"
    assert test_assessment.CI_TEST == sorted(Path(p).stem for p in ci.scenarios)
    tuning = {Path(p).stem for s in SETS if s.role != "test" for p in s.scenarios}
    assert not tuning & set(test_assessment.CI_TEST)
    meta = load_meta(str(DATA / "assess" / "test-records.npz"))
    test = named("bench-test-set")
    assert test.role == "test"
    assert meta["test_seed"] == test.first_seed
    assert meta["passes"] + meta["skipped"] == test.passes  # seeds tried: passes or skipped


def test_the_committed_calibration_is_the_registered_set() -> None:
    s = named("calibration-set")
    assert s.role == "calibration"
    for meta in (
        json.loads((DATA / "assess" / "discrepancy-calibration.json").read_text()),
        load_meta(str(DATA / "assess" / "discrepancy-records.npz")),
    ):
        assert meta["calibration_seed"] == s.first_seed
        assert meta["passes"] + meta["skipped"] == s.passes
