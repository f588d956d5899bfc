"""Recorded passes: round trips (MCAP, JSON), the Pass model, streams, vendor files, the docs.

The helpers here (``make_pass``, ``VendorFile``) are shared by the other test_recording* modules.
``VendorFile`` writes a recording with the mcap package alone, following
docs/recording-format.md, so that our reader is tested against files our writer did not make.
"""

from __future__ import annotations

import base64
import io
import json
import re
import tracemalloc
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.writer import CompressionType, Writer

from detector.errors import ErrorCode, RecordingError
from detector.pass_json import json_schema_text
from detector.passes import datetime_from_ns, ns_from_datetime
from detector.recording import (
    ChannelCalibration,
    DetectorMessage,
    GroundTruth,
    Pass,
    PassMetadata,
    Sensor,
    StationLayout,
    Vehicle,
    WheelTruth,
    pass_from_json,
    pass_to_json,
    read_pass,
    write_pass,
)

ROOT = Path(__file__).resolve().parents[1]
T0 = 1_740_830_400_250_000_000
"""2025-03-01T12:00:00.25Z in nanoseconds since the Unix epoch."""
START = datetime(2025, 3, 1, 12, 0, 0, 250_000, tzinfo=UTC)


def make_pass(
    *, n: int = 3_000, rate: float = 10_000.0, sleepers: tuple[int, ...] = (4, 5, 6), seed: int = 0
) -> Pass:
    """A pass with everything in it: mixed units, gains, offsets, truth, detector results."""
    rng = np.random.default_rng(seed)
    units = ["kN", "N", "kN", "lbf", "MN", "kN"]
    sensors = tuple(
        Sensor(
            sleeper=s,
            rail=rail,
            unit=units[(2 * i + j) % len(units)],
            position_m=12.0 + (s - sleepers[0]) * 0.6 + (0.004 if rail == "right" else 0.0),
        )
        for i, s in enumerate(sleepers)
        for j, rail in enumerate(("left", "right"))
    )
    samples = rng.normal(80.0, 10.0, (len(sensors), n)).astype(np.float32)
    special = [0.0, -0.0, 1.4e-45, 3.4028235e38, -3.4028235e38, 3.1415927, 1e-30]
    samples[0, : min(n, len(special))] = np.array(special, dtype=np.float32)[:n]
    calibration = tuple(
        ChannelCalibration(
            sleeper=s.sleeper, rail=s.rail, gain=1.0 + 0.01 * k, offset=-0.5 * k + 0.125
        )
        for k, s in enumerate(sensors)
    )
    metadata = PassMetadata(
        station_id="LT-VLN-017",
        direction="decreasing",
        start_time=START,
        train_id="IC 123",
        consist=(
            Vehicle(vehicle_type="locomotive", orientation="a_end_leading", axles=4),
            Vehicle(
                vehicle_id="505200700012", vehicle_type="passenger", orientation="b_end_leading"
            ),
        ),
    )
    truth = GroundTruth(
        wheels=(
            WheelTruth(
                vehicle=2,
                axle=3,
                side="left",
                defect_type="scale",
                height_mm=1.2,
                length_mm=80.0,
                angular_position_deg=137.5,
            ),
            WheelTruth(
                vehicle=2,
                axle=1,
                side="right",
                defect_type="flat",
                height_mm=0.3,
                length_mm=40.0,
                angular_position_deg=0.1,
            ),
            WheelTruth(vehicle=1, axle=1, side="left", defect_type="healthy"),
        ),
        speed_kmh=60.0,
    )
    detector = (
        DetectorMessage(
            topic="/detector/assessment",
            log_time_ns=T0 + 123 + 10**8,
            data={"wheel": "2/3/left", "height_mm": 1.19, "nested": {"a": [1, 2.5, None, True]}},
        ),
        DetectorMessage(topic="/detector/speed", log_time_ns=T0 + 5, data={"speed_kmh": 59.7}),
    )
    layout = StationLayout(sleeper_spacing_m=0.6, sleepers=tuple(sleepers), calibration=calibration)
    return Pass(
        samples=samples,
        sensors=sensors,
        sample_rate_hz=rate,
        start_time_ns=T0 + 123,
        metadata=metadata,
        layout=layout,
        truth=truth,
        detector=detector,
    )


def assert_same_pass(a: Pass, b: Pass) -> None:
    """Same stored samples (bit for bit), timing, sensors, layout, metadata, truth, results."""
    assert b.samples.dtype == np.float32 and b.samples.shape == a.samples.shape
    assert b.samples.tobytes() == a.samples.tobytes()
    assert b.sensors == a.sensors
    assert b.sample_rate_hz == a.sample_rate_hz
    assert b.start_time_ns == a.start_time_ns
    assert b.metadata == a.metadata
    assert b.metadata.model_dump_json() == a.metadata.model_dump_json()
    assert b.layout == a.layout
    assert b.truth == a.truth
    assert b.detector == a.detector


def mcap_bytes(p: Pass, **kwargs: Any) -> bytes:
    buffer = io.BytesIO()
    write_pass(p, buffer, **kwargs)
    return buffer.getvalue()


# --- a recording written from the documentation, with the mcap package alone ----------------

Removed = None


def _sensor_list() -> list[tuple[int | str, str, float]]:
    return [(s, rail, (s - 1) * 0.6) for s in (1, 2, 3) for rail in ("left", "right")]


@dataclass
class VendorFile:
    """A recording as a station vendor writes it from docs/recording-format.md.

    Every field can be changed to break one rule; ``build()`` returns the file's bytes.
    """

    sensors: list[tuple[int | str, str, float]] = field(default_factory=_sensor_list)
    rate: float = 10_000.0
    n: int = 1_200
    block: int = 400
    profile: str = "scalewatch-pass"
    version: str | None = "1"
    version_after_first_chunk: bool = False
    records: dict[str, Any] = field(default_factory=dict)
    """Replaces the /pass, /station or /truth record (None: leave the topic out)."""
    channel_meta: dict[str, dict[str, str | None]] = field(default_factory=dict)
    """Per topic: channel metadata to set (None: remove the key)."""
    samples: np.ndarray | None = None
    counts: dict[str, int] = field(default_factory=dict)
    """Per topic: number of samples written (default n)."""
    block_times: dict[str, dict[int, int]] = field(default_factory=dict)
    """Per topic: block index → log time [ns] that replaces the computed one."""
    block_payloads: dict[str, bytes] = field(default_factory=dict)
    """Per topic: payload of its first block."""
    message_encodings: dict[str, str] = field(default_factory=dict)
    schema_encodings: dict[str, str] = field(default_factory=dict)
    no_schema: set[str] = field(default_factory=set)
    duplicate_topic: str | None = None
    extra_messages: dict[str, int] = field(default_factory=dict)
    """Per record topic: additional copies of its message."""
    preview: bool = True
    other_topics: bool = True
    compression: CompressionType = CompressionType.ZSTD
    enable_crcs: bool = True
    data_crc: bool = True

    def default_samples(self) -> np.ndarray:
        rng = np.random.default_rng(7)
        return rng.normal(80.0, 5.0, (len(self.sensors), self.n)).astype("<f4")

    def default_records(self) -> dict[str, Any]:
        sleepers = sorted({s for s, _, _ in self.sensors}) or [1]
        calibration = [
            {"sleeper": s, "rail": r, "gain": 1.0, "offset": 0.0} for s, r, _ in self.sensors
        ]
        return {
            "/pass": {
                "station_id": "LT-VLN-017",
                "direction": "increasing",
                "start_time": "2025-03-01T12:00:00.250Z",
                "train_id": "IC 123",
            },
            "/station": {
                "sleeper_spacing_m": 0.6,
                "sleepers": sleepers,
                "calibration": calibration or [{"sleeper": 1, "rail": "left"}],
            },
        }

    def build(self) -> bytes:
        buffer = io.BytesIO()
        writer = Writer(
            buffer,
            compression=self.compression,
            enable_crcs=self.enable_crcs,
            enable_data_crcs=self.enable_crcs and self.data_crc,
        )
        writer.start(profile=self.profile, library="vendor-test/1.0")
        if self.version is not None and not self.version_after_first_chunk:
            writer.add_metadata("scalewatch-pass", {"version": self.version})

        def schema(topic: str, name: str) -> int:
            if topic in self.no_schema:
                return 0
            encoding = self.schema_encodings.get(topic, "jsonschema")
            return writer.register_schema(name, encoding, b'{"type": "object"}')

        def channel(topic: str, name: str, metadata: dict[str, str] | None = None) -> int:
            encoding = self.message_encodings.get(topic, "json")
            return writer.register_channel(topic, encoding, schema(topic, name), metadata or {})

        records = {**self.default_records(), **self.records}
        for topic, record in records.items():
            if record is None:
                continue
            channel_id = channel(topic, "scalewatch.Record")
            for _ in range(1 + self.extra_messages.get(topic, 0)):
                writer.add_message(channel_id, T0, json.dumps(record).encode(), T0)
        samples = self.default_samples() if self.samples is None else self.samples
        pads = []
        for s, rail, x in self.sensors:
            topic = f"/pad_load/{s}/{rail}"
            meta: dict[str, str | None] = {
                "unit": "kN",
                "sample_rate_hz": repr(self.rate),
                "position_m": repr(x),
                **self.channel_meta.get(topic, {}),
            }
            clean = {k: v for k, v in meta.items() if v is not None}
            pads.append(
                (
                    topic,
                    float(clean.get("sample_rate_hz", self.rate)),
                    channel(topic, "scalewatch.PadLoadBlock", clean),
                )
            )
        if self.duplicate_topic is not None:
            channel(
                self.duplicate_topic,
                "scalewatch.PadLoadBlock",
                {"sample_rate_hz": "10000.0", "position_m": "0.0"},
            )
        preview = channel("/preview/pad_load", "scalewatch.PadLoadPreview") if self.preview else 0
        if self.other_topics:
            diag = writer.register_channel("/vendor/temperature", "cbor", 0)
            writer.add_message(diag, T0, b"\xa1", T0)
        for k, first in enumerate(range(0, self.n, self.block)):
            for row, (topic, rate, channel_id) in enumerate(pads):
                count = self.counts.get(topic, self.n)
                if first >= count:
                    continue
                t = self.block_times.get(topic, {}).get(k, T0 + round(first * 1e9 / rate))
                values = samples[row, first : min(first + self.block, count)]
                data = b'{"samples": "' + base64.b64encode(values.tobytes()) + b'"}'
                if k == 0 and topic in self.block_payloads:
                    data = self.block_payloads[topic]
                writer.add_message(channel_id, t, data, t, k)
            if preview:
                t = T0 + round((first + 4.5) * 1e9 / self.rate)
                writer.add_message(preview, t, b'{"sleeper_1_left_kn": 80.0}', t)
            if k == 0 and self.version_after_first_chunk and self.version is not None:
                writer.flush()
                writer.add_metadata("scalewatch-pass", {"version": self.version})
        writer.finish()
        return buffer.getvalue()


def read_bytes(data: bytes, **kwargs: Any) -> Pass:
    return read_pass(io.BytesIO(data), **kwargs)


def error_of(data: bytes, **kwargs: Any) -> RecordingError:
    """The RecordingError that reading ``data`` raises (fails if it reads)."""
    with pytest.raises(RecordingError) as info:
        read_bytes(data, **kwargs)
    return info.value


class Pipe(io.RawIOBase):
    """A non-seekable stream (like a socket or an HTTP body) that gives a few bytes at a time."""

    def __init__(self, data: bytes, step: int = 65_537) -> None:
        self._data = memoryview(data)
        self._pos = 0
        self._step = step

    def readable(self) -> bool:
        return True

    def seekable(self) -> bool:
        return False

    def readinto(self, buffer: Any) -> int:
        n = min(len(buffer), self._step, len(self._data) - self._pos)
        buffer[:n] = self._data[self._pos : self._pos + n]
        self._pos += n
        return n


# --- round trips --------------------------------------------------------------------------


def test_mcap_round_trip_is_bit_for_bit(tmp_path: Path) -> None:
    p = make_pass()
    path = tmp_path / "pass.mcap"
    write_pass(p, path)
    assert path.read_bytes()[:8] == b"\x89MCAP0\r\n"
    assert_same_pass(p, read_pass(path))
    assert_same_pass(p, read_pass(str(path)))


def test_mcap_to_json_to_mcap_is_bit_for_bit() -> None:
    p = make_pass(seed=3)
    first = read_bytes(mcap_bytes(p))
    text = pass_to_json(first)
    from_json = pass_from_json(text)
    assert_same_pass(p, from_json)
    again = read_bytes(mcap_bytes(from_json))
    assert_same_pass(p, again)
    assert pass_from_json(text.encode()).samples.tobytes() == p.samples.tobytes()


def test_json_form_carries_samples_as_base64_float32_and_times_as_strings() -> None:
    p = make_pass(n=50)
    document = json.loads(pass_to_json(p))
    assert document["profile"] == "scalewatch-pass" and document["version"] == 1
    assert document["start_time_ns"] == str(T0 + 123)
    assert document["detector"][0]["log_time_ns"] == str(T0 + 123 + 10**8)
    channel = document["channels"][1]
    assert (channel["sleeper"], channel["rail"], channel["unit"]) == (4, "right", "N")
    raw = base64.b64decode(channel["samples"])
    assert np.frombuffer(raw, dtype="<f4").tobytes() == p.samples[1].tobytes()


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
@pytest.mark.parametrize("block_samples", [1, 7, 1000, 10_000])
def test_compression_and_block_size_do_not_change_the_content(
    compression: str, block_samples: int
) -> None:
    p = make_pass(n=257 if block_samples == 1 else 3_000)
    data = mcap_bytes(p, compression=compression, block_samples=block_samples)
    assert_same_pass(p, read_bytes(data))


def test_a_non_seekable_stream_is_read_once() -> None:
    p = make_pass()
    assert_same_pass(p, read_pass(io.BufferedReader(Pipe(mcap_bytes(p)))))
    small = make_pass(n=30)
    assert_same_pass(small, read_pass(Pipe(mcap_bytes(small), step=3)))  # short reads


def test_reading_never_holds_the_file_twice(tmp_path: Path) -> None:
    rng = np.random.default_rng(5)
    n, rows = 250_000, 8
    sensors = [
        Sensor(sleeper=1 + i // 2, rail=("left", "right")[i % 2], position_m=0.6 * (i // 2))
        for i in range(rows)
    ]
    metadata = PassMetadata(station_id="S", direction="increasing", start_time=START)
    p = Pass.from_loads(rng.normal(8e4, 5e3, (rows, n)), sensors, 10_000.0, metadata, 0.6)
    path = tmp_path / "big.mcap"
    write_pass(p, path)
    file_size = path.stat().st_size
    samples_size = p.samples.nbytes
    tracemalloc.start()
    try:
        read = read_pass(path)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert read.samples.tobytes() == p.samples.tobytes()
    # the samples (kept as decoded blocks, then once as the array) and one chunk at a time
    assert peak < 2 * samples_size + 6 * 2**20
    assert peak < 2 * file_size


# --- the Pass -------------------------------------------------------------------------------


def test_loads_are_calibrated_newtons() -> None:
    sensors = (
        Sensor(sleeper=1, rail="left", unit="kN", position_m=0.0),
        Sensor(sleeper=1, rail="right", unit="N", position_m=0.0),
        Sensor(sleeper=2, rail="left", unit="lbf", position_m=0.6),
        Sensor(sleeper=2, rail="right", unit="MN", position_m=0.6),
    )
    layout = StationLayout(
        sleeper_spacing_m=0.6,
        sleepers=(1, 2),
        calibration=(
            ChannelCalibration(sleeper=1, rail="left", gain=2.0, offset=0.5),
            ChannelCalibration(sleeper=1, rail="right", gain=-1.0, offset=10.0),
            ChannelCalibration(sleeper=2, rail="left"),
            ChannelCalibration(sleeper=2, rail="right", gain=0.001, offset=0.0),
        ),
    )
    samples = np.array([[40.0, 0.0], [5.0, 7.0], [1.0, 100.0], [80.0, 160.0]], dtype=np.float32)
    metadata = PassMetadata(station_id="S", direction="increasing", start_time=START)
    p = Pass(samples, sensors, 10_000.0, T0, metadata, layout)
    expected = np.array(
        [
            [80_500.0, 500.0],  # 2 × 40 + 0.5 kN
            [5.0, 3.0],  # −1 × 5 + 10 N
            [4.4482216152605, 444.82216152605],  # lbf
            [80_000.0, 160_000.0],  # 0.001 × 80 MN
        ]
    )
    np.testing.assert_allclose(p.loads(), expected, rtol=1e-12)
    assert p.units == ("kN", "N", "lbf", "MN")
    assert p.sensor_index(2, "left") == 2
    read = read_bytes(mcap_bytes(p))
    np.testing.assert_array_equal(read.loads(), p.loads())


def test_times_and_timestamps() -> None:
    p = make_pass(n=5, rate=4_000.0)
    np.testing.assert_array_equal(p.time_s, [0.0, 0.00025, 0.0005, 0.00075, 0.001])
    assert p.timestamps_ns.tolist() == [T0 + 123 + k * 250_000 for k in range(5)]
    assert p.duration_s == 5 / 4_000.0
    assert p.n_sensors == 6 and p.n_samples == 5


def test_nanosecond_times_convert_to_utc_datetimes() -> None:
    assert ns_from_datetime(START) == T0
    assert datetime_from_ns(T0 + 999) == START
    assert ns_from_datetime(datetime(1970, 1, 1, 1, tzinfo=UTC)) == 3_600 * 10**9


def test_from_loads_stores_each_sensor_in_its_unit() -> None:
    sensors = [
        Sensor(sleeper=1, rail="left", position_m=0.0),
        Sensor(sleeper=1, rail="right", unit="N", position_m=0.0),
    ]
    metadata = PassMetadata(station_id="S", direction="increasing", start_time=START)
    p = Pass.from_loads(np.array([[80e3, 81e3], [79e3, 1.5]]), sensors, 10_000.0, metadata, 0.6)
    assert p.samples.tolist() == [[80.0, 81.0], [79_000.0, 1.5]]
    assert p.start_time_ns == T0
    assert p.layout.sleepers == (1,)
    np.testing.assert_array_equal(p.gains, [1.0, 1.0])


# --- writing --------------------------------------------------------------------------------


def test_an_invalid_pass_is_not_written(tmp_path: Path) -> None:
    p = make_pass()
    p.samples[3, 17] = np.nan
    path = tmp_path / "pass.mcap"
    path.write_bytes(b"previous content")
    with pytest.raises(RecordingError) as info:
        write_pass(p, path)
    assert info.value.code == ErrorCode.NON_FINITE
    assert "/pad_load/5/right: sample 17" in info.value.message
    assert path.read_bytes() == b"previous content"
    assert sorted(tmp_path.iterdir()) == [path]
    stream = io.BytesIO()
    with pytest.raises(RecordingError):
        write_pass(p, stream)
    assert stream.getvalue() == b""


def test_what_the_writer_puts_in_the_file() -> None:
    from mcap.reader import make_reader

    p = make_pass(n=2_500)
    reader = make_reader(io.BytesIO(mcap_bytes(p, block_samples=1_000)))
    assert reader.get_header().profile == "scalewatch-pass"
    summary = reader.get_summary()
    assert summary is not None and summary.statistics is not None
    topics = {c.id: c.topic for c in summary.channels.values()}
    counts = {topics[i]: n for i, n in summary.statistics.channel_message_counts.items()}
    assert counts["/pad_load/4/left"] == 3  # 1000 + 1000 + 500 samples
    assert counts["/preview/pad_load"] == 250  # 10 kHz → 1 kHz
    assert counts["/pass"] == counts["/station"] == counts["/truth"] == 1
    assert counts["/detector/assessment"] == counts["/detector/speed"] == 1
    meta = {m.name: m.metadata for m in reader.iter_metadata()}
    assert meta == {"scalewatch-pass": {"version": "1"}}
    channel = next(c for c in summary.channels.values() if c.topic == "/pad_load/4/right")
    assert channel.message_encoding == "json"
    assert channel.metadata == {"unit": "N", "sample_rate_hz": "10000.0", "position_m": "12.004"}
    for schema in summary.schemas.values():
        assert schema.encoding == "jsonschema"
        assert json.loads(schema.data)["type"] == "object"
    assert all(index.compression == "zstd" for index in summary.chunk_indexes)


# --- files written by others ------------------------------------------------------------------


def test_a_vendor_file_reads() -> None:
    vendor = VendorFile()
    p = read_bytes(vendor.build())
    assert [s.topic for s in p.sensors] == [f"/pad_load/{s}/{r}" for s, r, _ in vendor.sensors]
    assert p.samples.tobytes() == vendor.default_samples().tobytes()
    assert p.start_time_ns == T0 and p.sample_rate_hz == 10_000.0
    assert p.metadata.train_id == "IC 123" and p.truth is None and p.detector == ()
    assert p.units == ("kN",) * 6
    np.testing.assert_allclose(p.loads(), vendor.default_samples() * 1e3)


@pytest.mark.parametrize("compression", [CompressionType.LZ4, CompressionType.NONE])
def test_a_vendor_file_with_other_compression_reads(compression: CompressionType) -> None:
    vendor = VendorFile(compression=compression)
    assert read_bytes(vendor.build()).samples.tobytes() == vendor.default_samples().tobytes()


def test_channel_unit_defaults_to_kn() -> None:
    vendor = VendorFile(channel_meta={"/pad_load/2/left": {"unit": None}})
    assert read_bytes(vendor.build()).units == ("kN",) * 6


def test_the_example_in_the_format_docs_writes_a_valid_pass(tmp_path: Path) -> None:
    text = (ROOT / "docs" / "recording-format.md").read_text()
    section = text.split("## Example: writing a pass with the mcap Python library", 1)[1]
    code = re.search(r"```python\n(.*?)```", section, re.S)
    assert code is not None
    namespace: dict[str, Any] = {}
    exec(compile(code.group(1), "recording-format.md", "exec"), namespace)
    path = tmp_path / "example.mcap"
    namespace["write_example_pass"](str(path))
    p = read_pass(path)
    assert p.n_sensors == 4 and p.n_samples == 5_000 and p.start_time_ns == T0
    np.testing.assert_allclose(p.loads(), 80_000.0)
    assert p.metadata.start_time == START


# --- the contract -----------------------------------------------------------------------------


def test_the_committed_json_schema_is_current() -> None:
    committed = (ROOT / "docs" / "recording-pass.schema.json").read_text()
    assert committed == json_schema_text(), "regenerate it: see detector/pass_json.py"


def test_error_codes_are_stable_and_documented() -> None:
    codes = [code.value for code in ErrorCode]
    assert codes == [
        "not_mcap",
        "not_json",
        "truncated",
        "corrupt",
        "unknown_profile",
        "unknown_version",
        "unsupported_encoding",
        "invalid_record",
        "missing_channel",
        "duplicate_channel",
        "inconsistent_channels",
        "bad_timestamps",
        "non_finite",
        "unknown_unit",
        "empty_pass",
        "too_long",
        "layout_mismatch",
        "too_many_channels",
        "uncompressed_too_large",
        "inverted_load",
    ]
    docs = (ROOT / "docs" / "recording-format.md").read_text()
    table = docs.split("## Errors", 1)[1].split("\n## ", 1)[0]
    documented = re.findall(r"^\| `([a-z_]+)` \|", table, re.M)
    assert documented == codes


def test_the_error_is_one_type_with_code_and_message() -> None:
    import pickle

    error = RecordingError("corrupt", "chunk at byte 12: CRC mismatch")
    assert isinstance(error, ValueError)
    assert error.code is ErrorCode.CORRUPT and error.code == "corrupt"
    assert str(error) == "corrupt: chunk at byte 12: CRC mismatch"
    copy = pickle.loads(pickle.dumps(error))
    assert (copy.code, copy.message) == (error.code, error.message)
    with pytest.raises(ValueError):
        RecordingError("no_such_code", "x")
