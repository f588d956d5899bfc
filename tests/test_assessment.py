"""The estimate and the assessment end to end, on virtual-station passes with known truth.

The library is the tests' reduced grid (tests/data/assess/library-test.yaml, built by
tests/data/assess/make_test_set.py: fast path, dt 2e-5 s). Passes: the analysis fixtures
(tests/data/analysis/, part of the tuning set: their checks are behaviour, not accuracy
evidence), the held-out CI test set (tests/data/assess/ci-test-*.mcap, 48 wheels from the
station's generator, seeds no choice ever looked at: benchmarks/evidence_sets.py), and one small
pass synthesised in this session by ``scalewatch synth`` for the command line.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import os
import subprocess
import sys
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from detector import analyse
from detector.analysis import PassAnalysis
from detector.assessment import FIELDS, assess_analysis, assess_pass, estimator, physics_model
from detector.estimate import Estimator, select_library
from detector.recording import read_pass
from detector.scoring import pair, score

ROOT = Path(__file__).resolve().parents[1]
ANALYSIS = ROOT / "tests" / "data" / "analysis"
DATA = ROOT / "tests" / "data" / "assess"
LIBRARY = DATA / "library-test"
CI_TEST = sorted(p.stem for p in DATA.glob("ci-test-*.mcap"))


@cache
def _estimator() -> Estimator:
    return estimator(LIBRARY)


@cache
def _assessed(path: str) -> tuple[PassAnalysis, list[dict[str, Any]], dict[str, Any]]:
    a = analyse(read_pass(Path(f"{path}.mcap")))
    rows = assess_analysis(a, library=_estimator())
    return a, rows, json.loads(Path(f"{path}.json").read_text())


def _row(rows: list[dict[str, Any]], vehicle: int, axle: int, side: str) -> dict[str, Any]:
    return next(r for r in rows if (r["vehicle"], r["axle"], r["side"]) == (vehicle, axle, side))


def test_fields_are_the_services() -> None:
    from service.store.models import ASSESSMENT_FIELDS

    assert FIELDS == ASSESSMENT_FIELDS
    _, rows, _ = _assessed(str(ANALYSIS / "freight-scale-1.2mm"))
    for r in rows:
        assert tuple(r) == FIELDS
        json.dumps(r)  # plain JSON


def test_library_model_sees_the_stations_track() -> None:
    est = _estimator()
    a, _, _ = _assessed(str(ANALYSIS / "freight-scale-1.2mm"))
    # the library's influence line (fitted to its healthy entries) is the station's track
    assert est.model.influence_peak == pytest.approx(a.influence_line.peak, rel=0.03)
    ratio, note = est.track_scale(a)
    assert note is None and ratio == pytest.approx(1.0, abs=0.03)
    assert est.version.startswith("test@")


def test_freight_scale_1_2mm_the_right_wheel_exceeds_and_healthy_wheels_do_not() -> None:
    _, rows, truth = _assessed(str(ANALYSIS / "freight-scale-1.2mm"))
    scaled = _row(rows, 2, 3, "left")
    assert scaled["defect"] == "scale"
    assert scaled["level"] == "exceeds"
    assert scaled["height_mm"] == pytest.approx(1.2, abs=0.25)
    low, high = scaled["height_interval_mm"]
    assert low <= 1.2 <= high
    assert scaled["p_exceeds"]["1.0"] > 0.5 and scaled["p_exceeds"]["0.5"] > 0.9
    assert scaled["speed_limit_kmh"] == 70 and scaled["rule"] == "table"  # 1 < h ≤ 2 mm, freight
    assert scaled["policy_version"] == "scalewatch-default@2025.1"
    assert scaled["impact_force_kn"] == pytest.approx(272, rel=0.1)  # the simulator's F_N
    assert scaled["dynamic_ratio"] == pytest.approx(scaled["impact_force_kn"] / 115, rel=0.05)
    assert scaled["residual"] < 0.4
    assert scaled["signature"] is not None and scaled["best_match"]["kind"] == "scale"
    for r in rows:
        if r is scaled:
            continue
        assert r["defect"] == "healthy" and r["level"] in ("ok", "watch"), r
        assert r["speed_limit_kmh"] is None and r["height_mm"] < 0.3
    assert len(rows) == len(truth["wheels"])


def test_passenger_scale_0_7mm_exceeds_the_passenger_limit() -> None:
    _, rows, _ = _assessed(str(ANALYSIS / "passenger-scale-0.7mm"))
    r = _row(rows, 2, 1, "right")
    assert r["defect"] == "scale" and r["level"] == "exceeds"
    assert r["height_mm"] == pytest.approx(0.7, abs=0.2)
    assert r["speed_limit_kmh"] is not None and r["speed_limit_kmh"] <= 100
    assert [x for x in rows if x["level"] == "exceeds"] == [r]


def test_flats_are_flats_and_the_scale_exceeds() -> None:
    _, rows, truth = _assessed(str(ANALYSIS / "mixed-flat"))
    for w in pair(rows, truth):
        if w.kind == "flat":
            assert w.row["defect"] == "flat", w.row
            assert w.row["height_mm"] == pytest.approx(w.true_height, abs=0.15)
            assert w.row["level"] == "ok"  # depth below the 1 mm freight limit
        elif w.kind == "scale":
            assert w.row["defect"] == "scale" and w.row["level"] == "exceeds"


def test_track_defect_is_no_wheel_defect() -> None:
    _, rows, _ = _assessed(str(ANALYSIS / "dipped-weld-healthy"))
    assert all(r["defect"] == "healthy" and r["level"] in ("ok", "watch") for r in rows)


def test_unassessable_wheels_stay_unknown_with_the_reason() -> None:
    a, _, _ = _assessed(str(ANALYSIS / "freight-scale-1.2mm"))
    w = a.wheels[0]
    blocked = dataclasses.replace(
        w,
        covered_m=1.0,
        level="unknown",
        reasons=("revolution not covered: 1.00 m of the zone observable",),
    )
    b = dataclasses.replace(a, wheels=(blocked, *a.wheels[1:]))
    r = assess_analysis(b, library=_estimator())[0]
    assert r["level"] == "unknown" and r["speed_limit_kmh"] is None
    assert "revolution not covered" in r["reason"]
    assert r["height_mm"] is None


def test_ci_floor_on_the_held_out_test_set() -> None:
    """The regression floor of issue #9 on the held-out CI test set (issue #29: never the passes
    a choice was made on): MAE ≤ 0.25 mm, verdict accuracy ≥ 95 %, no false alarm and no missed
    exceedance (≥ 40 wheels)."""
    assert CI_TEST == ["ci-test-55", "ci-test-85"]
    wheels = []
    for name in CI_TEST:
        _, rows, truth = _assessed(str(DATA / name))
        wheels += pair(rows, truth)
    s = score(wheels)
    print("\n".join(s.lines()))
    assert s.wheels >= 40 and s.scaled >= 15
    assert s.mae_mm is not None and s.mae_mm <= 0.25
    assert s.verdict_accuracy is not None and s.verdict_accuracy >= 0.95
    assert s.false_alarm_rate == 0.0
    limit = {"passenger": 0.5, "freight": 1.0}
    above = [w for w in wheels if w.true_height > limit[w.truth.get("vehicle_type", "freight")]]
    assert above and not [w for w in above if w.row["level"] == "ok"]  # no missed exceedance


def test_physics_law_rises_with_height_and_speed() -> None:
    law = physics_model(_estimator(), 115.0, "scale")
    assert law.speed_range_kmh == (40.0, 100.0)
    f = law.peak_force_kn
    assert f(0.0, 70) == pytest.approx(115, rel=0.05)
    assert f(0.5, 70) < f(1.0, 70) < f(2.0, 70) < f(3.0, 70) < f(3.5, 70)
    assert f(2.0, 40) < f(2.0, 100)


def test_a_stiffer_station_track_is_said_and_its_class_selected() -> None:
    a, _, _ = _assessed(str(ANALYSIS / "freight-scale-1.2mm"))
    line = a.influence_line
    stiff = dataclasses.replace(
        a,
        influence_line=dataclasses.replace(
            line, alpha_per_m=1.3 * line.alpha_per_m, beta_per_m=1.3 * line.beta_per_m
        ),
    )
    est = _estimator()
    ratio, note = est.track_scale(stiff)
    assert ratio > 1.2 and note is not None and "stiffer" in note
    # two "track classes": the same library and one whose influence peak is the stiff track's
    stiff_class = Estimator(est.model)
    stiff_class.model = _with_peak(est, stiff.influence_line.peak)
    assert select_library(stiff, [est, stiff_class]) is stiff_class
    assert select_library(a, [est, stiff_class]) is est
    w = stiff.wheel(2, 3, "left")
    e = est.estimate(w, stiff)
    assert any("stiffer" in n for n in e.notes)


def _with_peak(est: Estimator, peak: float) -> Any:
    import copy

    m = copy.copy(est.model)
    m.influence_peak = peak
    return m


def test_assess_pass_refuses_a_bad_vehicle_type() -> None:
    p = read_pass(ANALYSIS / "dipped-weld-healthy.mcap")
    with pytest.raises(ValueError, match="vehicle_type"):
        assess_pass(p, vehicle_type="tram", library=_estimator())


def test_service_seam_assesses_with_the_library_named_in_the_environment(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from service.pipeline import assessor

    monkeypatch.setenv("SCALEWATCH_LIBRARY", str(LIBRARY))
    rows = assessor.assess(read_pass(ANALYSIS / "freight-scale-1.2mm.mcap"))
    assert [(r["vehicle"], r["axle"], r["side"]) for r in rows if r["level"] == "exceeds"] == [
        (2, 3, "left")
    ]


# -- the command line, on a pass synthesised in this session


def _scalewatch(*args: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "SCALEWATCH_LIBRARY": str(LIBRARY)}
    return subprocess.run(
        [sys.executable, "-m", "service.cli", *args],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env=env,
        timeout=600,
    )


@pytest.fixture(scope="session")
def synth_pass(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any]]:
    out = tmp_path_factory.mktemp("assess")
    mcap, truth = out / "pass.mcap", out / "truth.json"
    proc = _scalewatch(
        "synth", str(DATA / "one-wagon-scale.yaml"), "--out", str(mcap), "--truth-json",
        str(truth), "--quiet",
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    return mcap, json.loads(truth.read_text())


def test_cli_assess_json_end_to_end(synth_pass: tuple[Path, dict[str, Any]]) -> None:
    mcap, truth = synth_pass
    proc = _scalewatch("assess", str(mcap), "--json", "--signatures")
    assert proc.returncode == 0, proc.stderr
    rows = json.loads(proc.stdout)
    assert len(rows) == len(truth["wheels"]) == 8
    for r in rows:
        assert tuple(r) == FIELDS
    flagged = [r for r in rows if r["level"] == "exceeds"]
    assert [(r["vehicle"], r["axle"], r["side"]) for r in flagged] == [(1, 2, "right")]
    r = flagged[0]
    assert r["height_mm"] == pytest.approx(1.2, abs=0.3)
    assert r["height_interval_mm"][0] < r["height_mm"] < r["height_interval_mm"][1]
    assert set(r["p_exceeds"]) == {"0.5", "1.0"}
    assert r["library_version"].startswith("test@")
    sig, match = r["signature"], r["best_match"]
    assert np.asarray(sig["dynamic_kn"]).shape == np.asarray(match["dynamic_kn"]).shape
    assert all(x["level"] in ("ok", "watch") for x in rows if x is not r)


def test_cli_assess_report_csv_and_plots(
    synth_pass: tuple[Path, dict[str, Any]], tmp_path: Path
) -> None:
    mcap, _ = synth_pass
    out_csv, plots = tmp_path / "wheels.csv", tmp_path / "plots"
    proc = _scalewatch(
        "assess", str(mcap), "--csv", str(out_csv), "--plot", str(plots), "--vehicle-type",
        "passenger",
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "exceeds" in proc.stdout and "levels: exceeds 1" in proc.stdout
    with out_csv.open() as fh:
        table = list(csv.DictReader(fh))
    assert len(table) == 8 and "height_low_mm" in table[0] and "signature" not in table[0]
    assert sorted(p.name for p in plots.glob("*.png")) == ["wheel-v1-a2-right.png"]
    # without --signatures, --json leaves the arrays out
    rows = json.loads(_scalewatch("assess", str(mcap), "--json").stdout)
    assert all(r["signature"] is None and r["best_match"] is None for r in rows)


@pytest.mark.parametrize(
    "content, expect",
    [(None, "no such file"), (b"not an mcap file at all", "error"), (b"", "error")],
)
def test_cli_assess_bad_file_exits_2(tmp_path: Path, content: bytes | None, expect: str) -> None:
    path = tmp_path / "bad.mcap"
    if content is not None:
        path.write_bytes(content)
    proc = _scalewatch("assess", str(path), "--json")
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("scalewatch assess: error:")
    assert expect in lines[0]


def test_cli_assess_bad_library_exits_2(tmp_path: Path) -> None:
    proc = _scalewatch(
        "assess", str(ANALYSIS / "dipped-weld-healthy.mcap"), "--library", str(tmp_path)
    )
    assert proc.returncode == 2
    assert proc.stderr.startswith("scalewatch assess: error: library:")
