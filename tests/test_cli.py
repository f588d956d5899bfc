"""The ``scalewatch`` command: simulate's options, summary, files and errors."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from service.cli import main
from simulator.results import Result

SUMMARY_KEYS = {
    "peak_contact_force_kn",
    "peak_friction_force_kn",
    "peak_slip_speed_m_s",
    "peak_pad_force_kn",
    "loaded_sleepers_each_side",
    "peak_acceleration_m_s2",
    "impact_time_s",
    "impact_bay",
    "steps",
    "wall_time_s",
    "impacts",
    "named_impact",
}


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "service.cli", *args], capture_output=True, text=True, timeout=600
    )


def test_simulate_writes_result_plots_and_json_summary(tmp_path: Path) -> None:
    out = tmp_path / "run.npz"
    plots = tmp_path / "plots"
    proc = _run(
        "simulate",
        "--duration-s",
        "0.03",
        "--impact-time-s",
        "0.02",
        "--dt-s",
        "1e-5",
        "--out",
        str(out),
        "--plots",
        str(plots),
        "--json",
    )
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    assert set(summary) == SUMMARY_KEYS
    assert set(summary["peak_acceleration_m_s2"]) == {
        "contact_mass",
        "wheelset",
        "bogie",
        "car_body",
    }
    assert summary["steps"] == 3000
    assert summary["peak_contact_force_kn"] > 150
    result = Result.load(out)
    assert result.metadata["case"]["solver"]["dt"] == 1e-5
    figures = sorted(p.name for p in plots.glob("*.png"))
    assert figures == [
        "fig06_wheel_radius.png",
        "fig07_contact_forces.png",
        "fig08_accelerations.png",
        "fig10_wheel_rotation.png",
        "fig11_sleeper_loads.png",
    ]
    assert all((plots / f).stat().st_size > 10_000 for f in figures)
    assert json.loads((plots / "figures.json").read_text())["figures"] == figures


def test_simulate_plots_show_the_papers_impact_at_1637_ms_in_bay_44(tmp_path: Path) -> None:
    """The paper's case (Fig. 11: the impact between sleepers 44 and 45 near t = 1.637 s) on
    the fast path: the figures zoom on that impact, not on the run's largest, and Fig. 11 shows
    the sleepers that carry it."""
    plots = tmp_path / "plots"
    proc = _run(
        "simulate", "--fast", "--dt-s", "2e-5", "--out", str(tmp_path / "paper.npz"),
        "--plots", str(plots), "--json", "--no-progress",
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    named = summary["named_impact"]
    # 1.637 s places the scale's centre under the wheel; the 100 mm scale is struck while it
    # passes, within ±L/2V = ±4.5 ms of that at 40 km/h
    assert named["time_s"] == pytest.approx(1.637, abs=0.05 / (40 / 3.6))
    assert named["bay"] == 44 and named["sleeper"] in (44, 45)
    assert len(summary["impacts"]) >= 3  # the wheel strikes once a revolution: bays 21, 33, 44…
    index = json.loads((plots / "figures.json").read_text())
    assert index["impact"]["time_s"] == named["time_s"]
    lo, hi = index["zoom_windows_s"]["fig11"]
    assert lo < 1.637 < hi
    assert {44, 45} <= set(index["fig11_sleepers"])


def test_params_file_overrides_any_parameter(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    params = tmp_path / "p.yaml"
    params.write_text("vehicle:\n  m_bg1: 120.0\ncontact:\n  damping_law: none\n")
    assert main(["simulate", "--params", str(params), "--print-params"]) == 0
    text = capsys.readouterr().out
    assert "vehicle.m_bg1 = 120.0 [kg]" in text
    assert "contact.damping_law = 'none'" in text
    assert "track.k_pad = 140000000.0 [N/m]  # pad stiffness" in text


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--speed-kmh", "-3"], "must be positive"),
        (["--sleepers", "20"], "add sleepers"),
        (["--duration-s", "0.001", "--impact-fraction", "1.5"], "--impact-fraction"),
    ],
)
def test_bad_options_exit_2_with_a_clear_message(args: list[str], message: str) -> None:
    proc = _run("simulate", *args)
    assert proc.returncode == 2
    assert message in proc.stderr
    assert "Traceback" not in proc.stderr


def test_bad_params_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    unknown = tmp_path / "u.yaml"
    unknown.write_text("vehicle: {m_bg9: 1}\n")
    assert main(["simulate", "--params", str(unknown)]) == 2
    assert "unknown parameter 'vehicle.m_bg9'" in capsys.readouterr().err
    invalid = tmp_path / "i.json"
    invalid.write_text('{"contact": {"restitution": 2}}')
    assert main(["simulate", "--params", str(invalid)]) == 2
    assert "contact.restitution" in capsys.readouterr().err
    assert main(["simulate", "--params", str(tmp_path / "missing.yaml")]) == 2


def test_every_subcommand_is_listed() -> None:
    proc = _run("--help")
    assert proc.returncode == 0
    commands = ("simulate", "serve", "worker", "keys", "synth", "upload", "library", "assess")
    for command in commands:
        assert command in proc.stdout


def test_result_channels_are_consistent(tmp_path: Path) -> None:
    out = tmp_path / "h.npz"
    assert (
        main(
            [
                "simulate",
                "--defect",
                "healthy",
                "--duration-s",
                "0.005",
                "--impact-time-s",
                "0.004",
                "--out",
                str(out),
                "--no-progress",
            ]
        )
        == 0
    )
    result = Result.load(out)
    n = len(result.arrays["time"])
    assert result.arrays["pad_force"].shape == (n, 60)
    assert np.all(np.diff(result.arrays["time"]) > 0)


def test_every_step_records_every_step(tmp_path: Path) -> None:
    out = tmp_path / "e.npz"
    args = ["simulate", "--duration-s", "0.002", "--impact-time-s", "0.001", "--dt-s", "1e-5"]
    assert main([*args, "--every-step", "--out", str(out), "--no-progress"]) == 0
    result = Result.load(out)
    assert len(result.arrays["time"]) == 201
    np.testing.assert_allclose(np.diff(result.arrays["time"]), 1e-5, rtol=1e-9)
