"""Recordings as a station vendor writes them (issue 20): the load's sign, a short quiet
recording before and after the train, the vehicle register's data in the consist, and the
calibration of ``Pass.from_loads``.

One wagon from the virtual station with 2 m of quiet rail before and after it (instead of the
station's ten bays) is synthesised once per session (≈ 25 s of CPU); the expectations are the
station's ground truth (wheel loads, the sensors it simulated) and the format's rules.
"""

from __future__ import annotations

import io
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from detector.analysis import PassAnalysis, analyse
from detector.assessment import assess_pass, estimator
from detector.errors import ErrorCode, RecordingError
from detector.passes import Pass, datetime_from_ns
from detector.recording import (
    PassMetadata,
    Sensor,
    Vehicle,
    pass_from_json,
    pass_to_json,
    read_pass,
    write_pass,
)
from service.cli.synth import to_pass
from simulator.scenario import parse_scenario
from simulator.station import StationResult, synthesise
from tests.test_recording import VendorFile, mcap_bytes, read_bytes

ROOT = Path(__file__).resolve().parents[1]
LIBRARY = ROOT / "tests" / "data" / "assess" / "library-test"
SPACING_M = 0.5435  # the virtual station's default sleeper spacing
QUIET_M = 2.0
SPEED_KMH = 60.0
# a 0.75 mm scale on axle 1 left striking mid-bay 5: (4.5 bays + 2 m) rolled on R 0.4785 m
SCALE_ANGLE_DEG = math.degrees(((4.5 * SPACING_M + QUIET_M) / 0.4785) % (2 * math.pi))


@pytest.fixture(scope="session")
def wagon() -> StationResult:
    scenario = parse_scenario(
        {
            "seed": 5,
            "speed": {"speed_kmh": SPEED_KMH},
            "station": {"lead_in_bays": QUIET_M / SPACING_M},
            "train": {
                "train_id": "VENDOR-1",
                "vehicles": [
                    {
                        "type": "freight",
                        "vehicle_id": "31800001",
                        "load": "loaded",
                        "left_right_load_ratio": 1.1,
                        "defects": [
                            {
                                "axle": 1,
                                "side": "left",
                                "type": "scale",
                                "height_mm": 0.75,
                                "length_mm": 80,
                                "angle_deg": SCALE_ANGLE_DEG,
                            }
                        ],
                    }
                ],
            },
        }
    )
    return synthesise(scenario, workers=2)


@pytest.fixture(scope="session")
def recorded(wagon: StationResult) -> Pass:
    """The wagon's pass through the project's writer and reader."""
    return read_bytes(mcap_bytes(to_pass(wagon)))


@pytest.fixture(scope="session")
def analysed(recorded: Pass) -> PassAnalysis:
    return analyse(recorded)


def _with_consist(p: Pass, **register: Any) -> Pass:
    """The pass with register data on its one vehicle."""
    assert p.metadata.consist is not None
    vehicle = Vehicle.model_validate({**p.metadata.consist[0].model_dump(), **register})
    metadata = p.metadata.model_copy(update={"consist": (vehicle,)})
    return Pass(p.samples, p.sensors, p.sample_rate_hz, p.start_time_ns, metadata, p.layout)


def _vendor_file(p: Pass, samples: np.ndarray) -> bytes:
    """``p`` with other samples, written as a vendor does (the mcap package alone)."""
    sensors = [(s.sleeper, s.rail, s.position_m) for s in p.sensors]
    metadata = p.metadata.model_dump(mode="json")
    metadata["start_time"] = "2025-03-01T12:00:00.250Z"  # VendorFile's first sample
    return VendorFile(
        sensors=sensors,  # type: ignore[arg-type]
        rate=p.sample_rate_hz,
        n=p.n_samples,
        block=1000,
        samples=samples.astype("<f4"),
        records={"/pass": metadata, "/station": p.layout.model_dump(mode="json")},
    ).build()


# --- the load's sign ------------------------------------------------------------------------


def test_an_inverted_recording_is_refused_with_its_code(recorded: Pass) -> None:
    with pytest.raises(RecordingError) as info:
        read_bytes(_vendor_file(recorded, -recorded.samples))
    assert info.value.code is ErrorCode.INVERTED_LOAD


def test_an_inverted_pass_built_in_code_is_never_analysed_into_axles(recorded: Pass) -> None:
    inverted = Pass(
        -recorded.samples,
        recorded.sensors,
        recorded.sample_rate_hz,
        recorded.start_time_ns,
        recorded.metadata,
        recorded.layout,
    )
    with pytest.raises(RecordingError) as info:
        analyse(inverted)
    assert info.value.code is ErrorCode.INVERTED_LOAD


def test_a_few_inverted_channels_are_flagged_and_left_out(recorded: Pass) -> None:
    flipped = {recorded.sensor_index(3, "left"), recorded.sensor_index(7, "right")}
    samples = recorded.samples.copy()
    for row in flipped:
        samples[row] *= -1
    a = analyse(read_bytes(_vendor_file(recorded, samples)))
    inverted = {
        recorded.sensor_index(c.sleeper, c.rail) for c in a.health.channels if "inverted" in c.flags
    }
    assert inverted == flipped


# --- 2 m of quiet rail before and after the train -------------------------------------------


def test_two_metres_of_quiet_rail_weigh_every_wheel_within_two_percent(
    wagon: StationResult, analysed: PassAnalysis
) -> None:
    truth = {(w["vehicle"], w["axle"], w["side"]): w["wheel_load_kn"] for w in wagon.wheels}
    errors = [w.static_load_kn / truth[(w.vehicle, w.axle, w.side)] - 1 for w in analysed.wheels]
    assert len(errors) == 8
    assert max(abs(e) for e in errors) <= 0.02


def test_two_metres_of_quiet_rail_flag_no_healthy_channel(analysed: PassAnalysis) -> None:
    assert analysed.health.flagged == ()


def test_two_metres_of_quiet_rail_are_enough(analysed: PassAnalysis) -> None:
    assert analysed.flags == ()


def test_a_real_drift_is_still_flagged_with_two_metres_of_quiet_rail(recorded: Pass) -> None:
    """1.5 kN/s added to a sensor mid-zone (it sees quiet rail at both ends of the pass)."""
    row = recorded.sensor_index(5, "left")
    samples = recorded.samples.copy()
    samples[row] += (1.5 * recorded.time_s).astype(np.float32)  # kN
    drifting = Pass(
        samples,
        recorded.sensors,
        recorded.sample_rate_hz,
        recorded.start_time_ns,
        recorded.metadata,
        recorded.layout,
    )
    flagged = analyse(drifting).health.flagged
    assert [(c.sleeper, c.rail, c.flags) for c in flagged] == [(5, "left", ("drifting",))]


def test_a_recording_shorter_than_the_minimum_says_so(recorded: Pass) -> None:
    cut = round(0.07 * recorded.sample_rate_hz)  # 1.17 m of travel at 60 km/h: 0.9 m left
    start = recorded.start_time_ns + round(cut * 1e9 / recorded.sample_rate_hz)
    metadata = recorded.metadata.model_copy(update={"start_time": datetime_from_ns(start)})
    short = Pass(
        recorded.samples[:, cut:].copy(),
        recorded.sensors,
        recorded.sample_rate_hz,
        start,
        metadata,
        recorded.layout,
    )
    a = analyse(short)
    assert (a.flags, a.vehicles[0].flags) == (("short_quiet_recording",), ("weighing_uncertain",))


# --- the vehicle register's data ------------------------------------------------------------

REGISTER: dict[str, Any] = {
    "nominal_load_kn": 880.0,
    "wheel_radius_m": 0.455,
    "wheelsets": ({"axle": 2, "wheel_radius_m": 0.44, "nominal_load_kn": 220.0},),
}


def test_register_data_round_trips_through_mcap(recorded: Pass) -> None:
    p = _with_consist(recorded, **REGISTER)
    again = read_pass(io.BytesIO(mcap_bytes(p)))
    assert again.metadata == p.metadata


def test_register_data_round_trips_through_json(recorded: Pass) -> None:
    p = _with_consist(recorded, **REGISTER)
    document = pass_to_json(p)
    assert (json.loads(document)["version"], pass_from_json(document).metadata) == (
        2,
        p.metadata,
    )


def test_a_pass_without_register_data_is_still_version_1(recorded: Pass) -> None:
    assert json.loads(pass_to_json(recorded))["version"] == 1


VERSION_1_VEHICLE_FIELDS = {"vehicle_id", "vehicle_type", "orientation", "axles"}
"""A consist entry of profile version 1 (docs/recording-format.md before register data): a
version-1 reader forbids any other field, null or not."""


def test_a_version_1_pass_holds_only_version_1_fields(recorded: Pass) -> None:
    """Register fields that are not given are left out of the written records, not written as
    null, so that a version-1 reader (which refuses unknown fields) reads the file."""
    document = json.loads(pass_to_json(recorded))
    assert {k for v in document["metadata"]["consist"] for k in v} <= VERSION_1_VEHICLE_FIELDS
    written = recorded.metadata.model_dump(mode="json")
    assert {k for v in written["consist"] for k in v} <= VERSION_1_VEHICLE_FIELDS


def test_register_data_in_a_version_1_file_is_an_invalid_record(recorded: Pass) -> None:
    p = _with_consist(recorded, wheel_radius_m=0.45)
    metadata = p.metadata.model_dump(mode="json")
    metadata["start_time"] = "2025-03-01T12:00:00.250Z"
    data = VendorFile(records={"/pass": metadata}).build()  # VendorFile writes version 1
    with pytest.raises(RecordingError) as info:
        read_bytes(data)
    assert (info.value.code, "consist[0].wheel_radius_m" in info.value.message) == (
        ErrorCode.INVALID_RECORD,
        True,
    )


@pytest.mark.parametrize(
    ("register", "field"),
    [
        ({"wheel_radius_m": 4.5}, "wheel_radius_m"),
        ({"nominal_load_kn": -1.0}, "nominal_load_kn"),
        ({"wheelsets": [{"axle": 2}, {"axle": 2}]}, "axle 2 appears twice"),
        ({"axles": 4, "wheelsets": [{"axle": 5}]}, "axle 5 of a vehicle with 4 axles"),
        ({"wheelsets": [{"axle": k} for k in range(1, 66)]}, "wheelsets"),
    ],
)
def test_register_data_is_bounded_and_named_when_wrong(
    register: dict[str, Any], field: str
) -> None:
    document = {
        "station_id": "LT-VLN-017",
        "direction": "increasing",
        "start_time": "2025-03-01T12:00:00.250Z",
        "consist": [{"vehicle_type": "freight", **register}],
    }
    data = VendorFile(version="2", records={"/pass": document}).build()
    with pytest.raises(RecordingError) as info:
        read_bytes(data)
    assert (info.value.code, field in info.value.message) == (ErrorCode.INVALID_RECORD, True)


def test_a_recorded_radius_sets_the_circumference(recorded: Pass) -> None:
    a = analyse(_with_consist(recorded, **REGISTER))
    expected = {1: 0.455, 2: 0.44, 3: 0.455, 4: 0.455}
    assert {w.axle: round(w.circumference_m, 6) for w in a.wheels} == {
        k: round(2 * math.pi * r, 6) for k, r in expected.items()
    }


def test_a_weighed_load_far_from_the_nominal_one_is_flagged(
    wagon: StationResult, recorded: Pass
) -> None:
    total_kn = sum(w["wheel_load_kn"] for w in wagon.wheels)
    a = analyse(_with_consist(recorded, nominal_load_kn=1.5 * total_kn))
    assert a.vehicles[0].flags == ("nominal_load_mismatch",)


def test_a_weighed_load_near_the_nominal_one_is_not_flagged(
    wagon: StationResult, recorded: Pass
) -> None:
    total_kn = sum(w["wheel_load_kn"] for w in wagon.wheels)
    a = analyse(_with_consist(recorded, nominal_load_kn=1.05 * total_kn))
    assert a.vehicles[0].flags == ()


@pytest.mark.parametrize(
    ("vehicle_type", "limit"),
    [("passenger", "passenger limit 0.5 mm"), ("freight", "freight limit 1 mm")],
)
def test_a_recorded_vehicle_type_sets_the_limit(
    recorded: Pass, vehicle_type: str, limit: str
) -> None:
    """The 0.75 mm scale is judged against the recorded type's limit (docs/rules.md)."""
    p = _with_consist(recorded, vehicle_type=vehicle_type)
    rows = assess_pass(p, library=estimator(LIBRARY))
    row = next(r for r in rows if (r["axle"], r["side"]) == (1, "left"))
    assert limit in row["reason"]


# --- Pass.from_loads with a calibration ------------------------------------------------------


def _sensors() -> list[Sensor]:
    return [
        Sensor(sleeper=1, rail="left", unit="kN", position_m=0.0),
        Sensor(sleeper=1, rail="right", unit="N", position_m=0.0),
    ]


def _metadata() -> PassMetadata:
    return PassMetadata.model_validate(
        {"station_id": "S", "direction": "increasing", "start_time": "2025-03-01T12:00:00Z"}
    )


def test_from_loads_stores_the_samples_under_the_given_calibration() -> None:
    loads = np.array([[80e3, 90e3, 100e3], [70e3, 75e3, 60e3]])
    p = Pass.from_loads(
        loads, _sensors(), 10_000, _metadata(), 0.6, gains=[2.0, 0.5], offsets=[1.5, -300.0]
    )
    # load [unit] = gain × stored + offset: stored = (load / unit − offset) / gain
    expected = np.array([[39.25, 44.25, 49.25], [140600.0, 150600.0, 120600.0]], dtype=np.float32)
    assert np.array_equal(p.samples, expected)


def test_from_loads_gives_the_loads_back_through_the_calibration() -> None:
    loads = np.array([[80e3, 90e3, 100e3], [70e3, 75e3, 60e3]])
    p = Pass.from_loads(
        loads, _sensors(), 10_000, _metadata(), 0.6, gains=[2.0, 0.5], offsets=[1.5, -300.0]
    )
    again = read_pass(io.BytesIO(mcap_bytes(p)))
    assert np.allclose(again.loads(), loads, rtol=1e-6)


@pytest.mark.parametrize(
    ("gains", "offsets"), [([1.0], None), ([1.0, 0.0], None), (None, [0.0, math.nan])]
)
def test_from_loads_refuses_a_bad_calibration(
    gains: list[float] | None, offsets: list[float] | None
) -> None:
    with pytest.raises(ValueError):
        Pass.from_loads(
            np.ones((2, 3)), _sensors(), 10_000, _metadata(), 0.6, gains=gains, offsets=offsets
        )


def test_the_writer_refuses_an_inverted_pass(recorded: Pass) -> None:
    p = Pass.from_loads(
        -recorded.loads(),
        recorded.sensors,
        recorded.sample_rate_hz,
        recorded.metadata,
        recorded.layout.sleeper_spacing_m,
        start_time_ns=recorded.start_time_ns,
    )
    with pytest.raises(RecordingError) as info:
        write_pass(p, io.BytesIO())
    assert info.value.code is ErrorCode.INVERTED_LOAD
