"""The virtual wayside station: physics of the synthetic pads, sensors, scenarios, the pass.

One shipped scenario, ``single-wagon-scale`` (one freight wagon at 60 km/h, left wheels
113 kN and right 87 kN, a 1.2 mm scale on axle 2 left), is synthesised once per session; the
expectations are computed here from the scenario file and first principles, not by the station.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from detector.recording import read_pass, write_pass
from service.cli import main
from service.cli.synth import to_pass
from simulator.params import (
    AxleParams,
    BogieFrame,
    Case,
    ContactParams,
    ScaleDefect,
    SolverParams,
    TrackParams,
    VehicleParams,
    WheelParams,
)
from simulator.scenario import (
    ScenarioError,
    SensorSpec,
    load_scenario,
    parse_scenario,
    shipped,
)
from simulator.station import StationResult, apply_sensors, rail_of, run_case, synthesise

SCENARIO = "single-wagon-scale"
REQUIRED = (
    "healthy-freight",
    "freight-scale-1.2mm",
    "passenger-scale-0.7mm",
    "mixed-flat",
    "rough-track-healthy",
    "dipped-weld-healthy",
)


@pytest.fixture(scope="session")
def wagon() -> StationResult:
    return synthesise(load_scenario(SCENARIO), workers=2)


def _rail_rows(result: StationResult, rail: str) -> list[int]:
    return [i for i, c in enumerate(result.channels) if c.rail == rail]


def _wheel_loads(result: StationResult) -> dict[str, float]:
    """Sum of the static wheel loads per rail, from the scenario file (A end leading)."""
    spec = result.scenario.expanded_train().vehicles[0]
    assert spec.wheel_load_kn is not None
    ratio, load = spec.left_right_load_ratio, spec.wheel_load_kn * 1e3
    left, right = 2 * load * ratio / (1 + ratio), 2 * load / (1 + ratio)
    return {"left": 4 * left, "right": 4 * right}


def test_shipped_scenarios_load() -> None:
    names = shipped()
    for name in (*REQUIRED, SCENARIO):
        assert names.get(name)
    for name in names:
        scenario = load_scenario(name)
        train = scenario.expanded_train()
        assert train.vehicles
    generated = load_scenario("freight-test-set").expanded_train()
    assert sum(1 for _ in generated.vehicles) == 38
    # a generator is a pure function of its seed
    assert load_scenario("freight-test-set", seed=3).expanded_train() == (
        load_scenario("freight-test-set", seed=3).expanded_train()
    )
    assert load_scenario("freight-test-set", seed=3).expanded_train() != generated


def test_healthy_wheels_integral_is_wheel_load_times_spacing(wagon: StationResult) -> None:
    """∫F_pad dt·V = Σ wheel loads × sleeper spacing on every sensor (static equilibrium of a
    moving load: each sleeper carries the load over its share of the track)."""
    v = wagon.scenario.speed.speed_kmh / 3.6
    l_sl = wagon.scenario.station.sleeper_spacing_m
    loads = _wheel_loads(wagon)
    dt = 1 / wagon.sample_rate_hz
    rows = _rail_rows(wagon, "right")  # every right wheel is healthy
    integral = wagon.true_loads_n[rows].sum(axis=1) * dt * v
    np.testing.assert_allclose(integral, loads["right"] * l_sl, rtol=0.02)


def test_rails_carry_their_own_wheels(wagon: StationResult) -> None:
    v = wagon.scenario.speed.speed_kmh / 3.6
    l_sl = wagon.scenario.station.sleeper_spacing_m
    loads = _wheel_loads(wagon)
    dt = 1 / wagon.sample_rate_hz
    for rail in ("left", "right"):
        integral = wagon.true_loads_n[_rail_rows(wagon, rail)].sum(axis=1) * dt * v
        # the left rail's wheels are 30 % heavier; its scale adds dynamics, not weight
        np.testing.assert_allclose(integral, loads[rail] * l_sl, rtol=0.03)
    # the vehicle frame maps to the track frame by orientation and direction
    assert rail_of("left", "a_end_leading", "increasing") == "left"
    assert rail_of("left", "b_end_leading", "increasing") == "right"
    assert rail_of("left", "a_end_leading", "decreasing") == "right"
    assert rail_of("left", "b_end_leading", "decreasing") == "left"


def _expected_impact(result: StationResult) -> tuple[float, int, float]:
    """Time, bay and bay fraction of the scale's first impact in the zone, from the file."""
    scenario = result.scenario
    station = scenario.station
    spec = scenario.expanded_train().vehicles[0]
    defect = spec.defects[0]
    assert defect.angle_deg is not None
    r = 0.4785  # freight wheel, new (the scenario keeps the default)
    l_sl = station.sleeper_spacing_m
    behind = 1.85 * (defect.axle - 1)  # A end leading: axle 2 is one axle spacing behind
    start = -station.lead_in_bays * l_sl - behind  # where the wheel is at the first sample
    u = start + r * math.radians(defect.angle_deg)
    while u < 0:
        u += 2 * math.pi * r
    t = (u - start) / (scenario.speed.speed_kmh / 3.6)
    bay = math.floor(u / l_sl) + 1
    return t, bay, u / l_sl - (bay - 1)


def test_scale_strikes_at_the_bay_and_time_its_angle_implies(wagon: StationResult) -> None:
    t_exp, bay, fraction = _expected_impact(wagon)
    assert bay == 5 and fraction == pytest.approx(0.5, abs=0.01)
    truth = next(w for w in wagon.wheels if w["defect_type"] == "scale")
    assert (truth["vehicle"], truth["axle"], truth["side"], truth["rail"]) == (1, 2, "left", "left")
    hit = next(h for h in truth["impacts"] if h["in_zone"])
    assert hit["bay"] == bay and hit["time_s"] == pytest.approx(t_exp, abs=2e-4)
    assert hit["contact_force_kn"] > 1.5 * 113  # an impact, well above the static load
    # in the recorded loads: the two sleepers around the bay peak together near that time
    fs = wagon.sample_rate_hz
    rows = _rail_rows(wagon, "left")
    left = wagon.true_loads_n[rows]
    k = round(t_exp * fs)
    window = slice(k - int(0.004 * fs), k + int(0.004 * fs))
    peaks = left[:, window].max(axis=1)
    order = np.argsort(peaks)[::-1]
    sleepers = sorted(wagon.channels[rows[i]].sleeper for i in order[:2])
    assert sleepers == [bay, bay + 1]
    k_peak = window.start + int(np.argmax(left[order[0], window]))
    assert abs(k_peak / fs - t_exp) < 0.003
    # the impact shows on the left rail only: the right rail's same sleepers stay near static
    right = wagon.true_loads_n[_rail_rows(wagon, "right")]
    assert peaks.max() > 1.4 * right[:, window].max()


def test_sensor_effects_in_the_pass(wagon: StationResult) -> None:
    spec = wagon.scenario.station.sensors
    t = wagon.time_s
    by_channel = {(s["sleeper"], s["rail"]): s for s in wagon.sensor_truth}
    for i, c in enumerate(wagon.channels):
        s = by_channel[(c.sleeper, c.rail)]
        true, measured = wagon.true_loads_n[i], wagon.loads_n[i]
        if s["dead"] == "flat":
            residual = measured - 1e3 * (s["offset_kn"] + s["drift_kn_per_s"] * t)
            assert np.std(residual) == pytest.approx(1e3 * spec.noise_kn, rel=0.05)
            assert abs(np.corrcoef(measured, true)[0, 1]) < 0.1
            continue
        if s["saturation_kn"] is not None:
            assert true.max() > 1e3 * s["saturation_kn"]
            assert measured.max() == pytest.approx(1e3 * s["saturation_kn"])
            continue
        # least squares of measured on [true, 1, t] recovers gain, offset and drift
        a = np.column_stack([true, np.ones_like(t), t])
        coef, *_ = np.linalg.lstsq(a, measured, rcond=None)
        assert coef[0] == pytest.approx(s["gain"], abs=2e-3)
        assert coef[1] / 1e3 == pytest.approx(s["offset_kn"], abs=0.05)
        noise = np.std(measured - a @ coef)
        assert noise == pytest.approx(1e3 * spec.noise_kn, rel=0.05)
    gains = np.array([s["gain"] for s in wagon.sensor_truth])
    assert 0.2 * spec.gain_error < np.std(gains) < 3 * spec.gain_error


def test_absent_channel_is_left_out(wagon: StationResult) -> None:
    k = wagon.scenario.station.sleepers
    pads = {rail: wagon.true_loads_n[_rail_rows(wagon, rail)].T for rail in ("left", "right")}
    assert pads["left"].shape[1] == pads["right"].shape[1] == k  # a flat dead channel stays
    scenario = wagon.scenario.model_copy(
        update={
            "station": wagon.scenario.station.model_copy(
                update={
                    "sensors": SensorSpec.model_validate(
                        {"noise_kn": 0, "dead": [{"sleeper": 4, "rail": "right", "mode": "absent"}]}
                    )
                }
            )
        }
    )
    channels, loads, _, truth = apply_sensors(
        scenario, pads, wagon.time_s, np.random.default_rng(0)
    )
    assert (4, "right") not in {(c.sleeper, c.rail) for c in channels}
    assert len(channels) == 2 * k - 1 == len(loads)
    assert next(s for s in truth if (s["sleeper"], s["rail"]) == (4, "right"))["recorded"] is False


def test_pass_round_trip(wagon: StationResult, tmp_path: Path) -> None:
    path = tmp_path / "pass.mcap"
    write_pass(to_pass(wagon), path)
    p = read_pass(path)
    assert p.n_sensors == 20 and p.sample_rate_hz == 10_000
    assert p.metadata.consist is not None and p.metadata.consist[0].axles == 4
    assert p.metadata.consist[0].vehicle_type == "freight"
    assert p.truth is not None and len(p.truth.wheels) == 8
    scale = [w for w in p.truth.wheels if w.defect_type == "scale"]
    assert [(w.axle, w.side, w.height_mm) for w in scale] == [(2, "left", 1.2)]
    assert p.truth.speed_kmh == 60
    np.testing.assert_allclose(p.loads(), wagon.loads_n, rtol=1e-6, atol=0.5)


def test_synth_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A tiny station (4 sleepers, 120 km/h, one wagon, decreasing direction) end to end."""
    scenario = tmp_path / "tiny.yaml"
    scenario.write_text(
        "speed: {speed_kmh: 120}\n"
        "station: {sleepers: 4, direction: decreasing, lead_in_bays: 6}\n"
        "train:\n  vehicles:\n    - type: freight\n      orientation: b_end_leading\n"
        "      defects: [{axle: 4, side: right, type: flat, length_mm: 40}]\n"
    )
    out, truth = tmp_path / "tiny.mcap", tmp_path / "truth.json"
    code = main(
        [
            "synth",
            str(scenario),
            "--out",
            str(out),
            "--truth-json",
            str(truth),
            "--seed",
            "5",
            "--quiet",
        ]
    )
    assert code == 0
    printed = capsys.readouterr().out
    assert "defect:    vehicle 1 axle 4 right (rail right): flat" in printed
    p = read_pass(out)
    assert p.metadata.direction == "decreasing" and p.layout.sleepers == (1, 2, 3, 4)
    assert truth.exists()


def test_synth_list_and_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["synth", "--list"]) == 0
    assert "freight-scale-1.2mm" in capsys.readouterr().out
    bad = tmp_path / "bad.yaml"
    bad.write_text("train: {vehicles: [{type: freight, wheel_radius_m: 0.9}]}\n")
    assert main(["synth", str(bad), "--out", str(tmp_path / "x.mcap")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "train.vehicles.0.wheel_radius_m" in err
    assert main(["synth", "no-such-scenario", "--out", str(tmp_path / "x.mcap")]) == 2
    with pytest.raises(ScenarioError, match=r"sensors\.dead\[0\]\.sleeper"):
        parse_scenario(
            {
                "train": {"vehicles": [{"type": "freight"}]},
                "station": {"sensors": {"dead": [{"sleeper": 11, "rail": "left"}]}},
            }
        )
    with pytest.raises(ScenarioError, match="exactly one of train and generator"):
        parse_scenario({"station": {}})


# --- superposition ---------------------------------------------------------------------------

L_SL = 0.5435
R_W = 0.4785


def _group_case(
    offsets: list[float], wheels: list[WheelParams], v: float, start: float, n_sleepers: int
) -> Case:
    load = VehicleParams(static_wheel_load=115e3)
    return Case(
        speed=v,
        wheel_start=start,
        vehicle=load,
        wheel=wheels[0],
        track=TrackParams(n_sleepers=n_sleepers),
        contact=ContactParams(n_elements_min=100, element_length_max=1e-3),
        axles=tuple(
            AxleParams(offset=o, wheel=w, vehicle=load)
            for o, w in zip(offsets[1:], wheels[1:], strict=True)
        ),
        bogies=tuple(BogieFrame(wheels=(i, i + 1)) for i in range(0, len(offsets), 2)),
        solver=SolverParams(dt=2e-5, duration=0.05, output_rate=20_000.0, pressure_rate=100.0),
    )


@pytest.mark.parametrize("speed_kmh", [30, 120])
def test_bogie_groups_superpose_within_3_percent(speed_kmh: float) -> None:
    """The two bogies of one freight wagon (inner axles 6.8 m apart), a 1.2 mm scale striking
    on the inner wheel of the leading one: the pad loads of the two bogies run alone and added
    are those of the coupled run within 3 % (of the largest pad load), on every pad."""
    v = speed_kmh / 3.6
    gap = 8.65 - 1.85
    offsets = [0.0, 1.85, 1.85 + gap, 3.7 + gap]
    n_sleepers = int((offsets[-1] + 0.05 * v) / L_SL) + 16
    start = 6 * L_SL + offsets[-1]
    angle = (v * 0.02 / R_W) % (2 * math.pi)  # the scale strikes at t = 0.02 s
    wheels = [WheelParams(r_w=R_W) for _ in offsets]
    wheels[1] = WheelParams(
        r_w=R_W, defects=(ScaleDefect(height=1.2e-3, length=0.08, angle=angle),)
    )
    coupled = run_case(_group_case(offsets, wheels, v, start, n_sleepers))
    first = run_case(_group_case(offsets[:2], wheels[:2], v, start, n_sleepers))
    second = run_case(_group_case([0.0, 1.85], wheels[2:], v, start - offsets[2], n_sleepers))
    pads = coupled.arrays["pad_force"]
    added = first.arrays["pad_force"] + second.arrays["pad_force"]
    assert coupled.peaks["normal_force_wheels"][1] > 1.5 * 115e3  # a real impact
    error = np.abs(pads - added).max(axis=0)
    assert error.max() < 0.03 * pads.max()
