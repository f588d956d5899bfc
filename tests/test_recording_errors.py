"""One test per error class of a recording: its stable code and a message that says where.

Broken files are written with the mcap package alone (``VendorFile``), each breaking one rule of
docs/recording-format.md; the JSON form is broken by editing the document.
"""

from __future__ import annotations

import base64
import io
import json
import math
import struct
from typing import Any

import numpy as np
import pytest
from mcap.writer import CompressionType

from detector.errors import ErrorCode, RecordingError
from detector.recording import pass_from_json, pass_to_json, read_pass, write_pass
from tests.test_recording import T0, VendorFile, error_of, make_pass, mcap_bytes, read_bytes

E = ErrorCode


def check(error: RecordingError, code: ErrorCode, *fragments: str) -> None:
    assert error.code == code, error
    for fragment in fragments:
        assert fragment in error.message, error.message


def footer(data: bytes) -> tuple[int, int, int]:
    """summary_start, summary_offset_start, summary_crc of a file."""
    opcode, length, *values = struct.unpack("<BQQQI", data[-8 - 29 : -8])
    assert (opcode, length) == (0x02, 20)
    return values[0], values[1], values[2]


# --- the container --------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("data", "said"),
    [
        (b"", "it is empty"),
        (b"hello world, this is text", 'starts with 68 65 6C 6C 6F 20 77 6F ("hello wo")'),
        (b'{"profile": "scalewatch-pass"}', '("{"profil")'),
        (b"PK\x03\x04" * 8, "starts with 50 4B 03 04 50 4B 03 04,"),
    ],
    ids=["empty", "text", "json", "zip"],
)
def test_not_mcap(data: bytes, said: str) -> None:
    """The message says what the file is not and how it begins, in hex and, where printable,
    as text (never a Python bytes literal)."""
    check(error_of(data), E.NOT_MCAP, "this is not an MCAP recording")
    check(error_of(data), E.NOT_MCAP, said)


@pytest.mark.parametrize("cut", [0.5, 0.1, 0.99], ids=["half", "tenth", "most"])
def test_truncated(cut: float) -> None:
    data = VendorFile().build()
    check(error_of(data[: int(len(data) * cut)]), E.TRUNCATED, "cut short")


def test_truncated_at_the_edges() -> None:
    data = VendorFile().build()
    check(error_of(data[:5]), E.TRUNCATED, "ends after 5 bytes")
    check(error_of(data[:-1]), E.TRUNCATED, "closing magic")
    check(error_of(data[:-8]), E.TRUNCATED, "closing magic")
    check(error_of(data[:-20]), E.TRUNCATED, "footer")


def test_corrupt_chunk_crc() -> None:
    vendor = VendorFile(compression=CompressionType.NONE)
    data = bytearray(vendor.build())
    encoded = base64.b64encode(vendor.default_samples()[0, :400].tobytes())
    at = data.find(encoded) + 1000
    data[at] = ord("A") if data[at] != ord("A") else ord("B")
    check(error_of(bytes(data)), E.CORRUPT, "CRC mismatch")


def test_corrupt_compressed_chunk() -> None:
    data = bytearray(VendorFile().build())
    summary_start, _, _ = footer(bytes(data))
    from mcap.reader import make_reader

    chunk = make_reader(io.BytesIO(bytes(data))).get_summary().chunk_indexes[0]  # type: ignore[union-attr]
    data[chunk.chunk_start_offset + chunk.chunk_length // 2] ^= 0x55
    assert chunk.chunk_start_offset + chunk.chunk_length < summary_start
    check(error_of(bytes(data)), E.CORRUPT, "chunk at byte")


def test_corrupt_data_section_crc() -> None:
    data = bytearray(VendorFile().build())
    at = data.find(b"vendor-test/1.0")
    data[at] = ord("W")
    check(error_of(bytes(data)), E.CORRUPT, "data section CRC mismatch")


def test_corrupt_summary_crc() -> None:
    data = bytearray(VendorFile().build())
    summary_start, summary_offset_start, crc = footer(bytes(data))
    assert crc != 0 and summary_offset_start > summary_start
    data[summary_start + 20] ^= 0x01
    check(error_of(bytes(data)), E.CORRUPT, "summary CRC mismatch")


def test_corrupt_chunks_without_crc_and_trailing_bytes() -> None:
    check(error_of(VendorFile(enable_crcs=False).build()), E.CORRUPT, "no CRC")
    check(error_of(VendorFile().build() + b"\x00"), E.CORRUPT, "after the closing MCAP magic")


# --- profile and version --------------------------------------------------------------------


@pytest.mark.parametrize("profile", ["", "ros2", "scalewatch-pass-v2"])
def test_unknown_profile(profile: str) -> None:
    check(error_of(VendorFile(profile=profile).build()), E.UNKNOWN_PROFILE, repr(profile))


@pytest.mark.parametrize("version", ["3", "0", "one", "", "²", None])
def test_unknown_version(version: str | None) -> None:
    error = error_of(VendorFile(version=version).build())
    check(error, E.UNKNOWN_VERSION, "no 'scalewatch-pass'" if version is None else repr(version))


def test_the_version_must_come_before_the_first_chunk() -> None:
    error = error_of(VendorFile(version_after_first_chunk=True).build())
    check(error, E.UNKNOWN_VERSION, "before the first chunk")


# --- encodings and records ------------------------------------------------------------------


@pytest.mark.parametrize(
    ("vendor", "fragment"),
    [
        (VendorFile(message_encodings={"/pad_load/2/left": "cdr"}), "message encoding 'cdr'"),
        (VendorFile(schema_encodings={"/pass": "protobuf"}), "schema encoding 'protobuf'"),
        (VendorFile(no_schema={"/preview/pad_load"}), "schema id 0"),
    ],
    ids=["message-encoding", "schema-encoding", "no-schema"],
)
def test_unsupported_encoding(vendor: VendorFile, fragment: str) -> None:
    check(error_of(vendor.build()), E.UNSUPPORTED_ENCODING, fragment)


def _pass_record(**changes: Any) -> dict[str, Any]:
    record = VendorFile().default_records()["/pass"]
    record.update(changes)
    return {k: v for k, v in record.items() if v is not None}


@pytest.mark.parametrize(
    ("vendor", "fragments"),
    [
        (VendorFile(records={"/pass": _pass_record(station_id=None)}), ["/pass", "station_id"]),
        (VendorFile(records={"/pass": _pass_record(direction="north")}), ["direction"]),
        (VendorFile(records={"/pass": _pass_record(colour="red")}), ["colour"]),
        (
            VendorFile(records={"/pass": _pass_record(start_time="2025-03-01T12:00:00")}),
            ["start_time", "timezone"],
        ),
        (
            VendorFile(
                records={
                    "/station": {
                        "sleeper_spacing_m": 0.6,
                        "sleepers": [2, 1],
                        "calibration": [{"sleeper": 1, "rail": "left"}],
                    }
                }
            ),
            ["/station", "sleepers", "increasing"],
        ),
        (
            VendorFile(
                records={
                    "/truth": {
                        "wheels": [
                            {"vehicle": 1, "axle": 1, "side": "left", "defect_type": "scale"}
                        ]
                    }
                }
            ),
            ["/truth", "height_mm > 0"],
        ),
        (VendorFile(extra_messages={"/pass": 1}), ["/pass must hold exactly one message"]),
        (
            VendorFile(block_payloads={"/pad_load/1/right": b'{"samples": "AAAA!!"}'}),
            ["/pad_load/1/right: block 1", "base64"],
        ),
        (
            VendorFile(block_payloads={"/pad_load/1/right": b'{"samples": "AAAAAAAA"}'}),
            ["6 bytes of samples"],
        ),
        (
            VendorFile(block_payloads={"/pad_load/1/right": b'{"samples": "", "n": 1}'}),
            ['{"samples": base64} only'],
        ),
        (VendorFile(block_payloads={"/pad_load/1/right": b"[1, 2]"}), ["not a JSON object"]),
        (VendorFile(block_payloads={"/pad_load/1/right": b"\xff"}), ["not JSON"]),
        (
            VendorFile(
                sensors=[(1, "left", 0.0), (2, "up", 0.6)],
                records={
                    "/station": {
                        "sleeper_spacing_m": 0.6,
                        "sleepers": [1, 2],
                        "calibration": [{"sleeper": 1, "rail": "left"}],
                    }
                },
            ),
            ["'/pad_load/2/up'"],
        ),
        (VendorFile(sensors=[("01", "left", 0.0)]), ["'/pad_load/01/left'", "leading zeros"]),
        (
            VendorFile(channel_meta={"/pad_load/3/left": {"sample_rate_hz": None}}),
            ["/pad_load/3/left", "no sample_rate_hz"],
        ),
        (
            VendorFile(channel_meta={"/pad_load/3/left": {"position_m": "1,2"}}),
            ["position_m = '1,2'"],
        ),
        (
            VendorFile(channel_meta={"/pad_load/3/left": {"sample_rate_hz": "-5"}}),
            ["sample_rate_hz must be > 0"],
        ),
    ],
    ids=[
        "missing-field",
        "bad-enum",
        "unknown-field",
        "naive-time",
        "sleepers-order",
        "truth-defect-size",
        "two-records",
        "block-not-base64",
        "block-not-float32",
        "block-extra-key",
        "block-not-object",
        "block-not-json",
        "bad-topic",
        "leading-zero",
        "no-rate",
        "bad-position",
        "negative-rate",
    ],
)
def test_invalid_record(vendor: VendorFile, fragments: list[str]) -> None:
    check(error_of(vendor.build()), E.INVALID_RECORD, *fragments)


# --- channels -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("vendor", "fragment"),
    [
        (VendorFile(records={"/station": None}), "no /station message"),
        (VendorFile(records={"/pass": None}), "no /pass message"),
        (VendorFile(preview=False), "no /preview/pad_load message"),
        (
            VendorFile(
                records={
                    "/station": {
                        "sleeper_spacing_m": 0.6,
                        "sleepers": [1, 2, 3, 4],
                        "calibration": [
                            {"sleeper": s, "rail": r}
                            for s in (1, 2, 3, 4)
                            for r in ("left", "right")
                        ],
                    }
                }
            ),
            "calibrates sleeper 4 left but there is no channel /pad_load/4/left",
        ),
    ],
    ids=["no-station", "no-pass", "no-preview", "calibrated-sensor-without-channel"],
)
def test_missing_channel(vendor: VendorFile, fragment: str) -> None:
    check(error_of(vendor.build()), E.MISSING_CHANNEL, fragment)


def test_duplicate_channel() -> None:
    error = error_of(VendorFile(duplicate_topic="/pad_load/2/right").build())
    check(error, E.DUPLICATE_CHANNEL, "two channels have the topic /pad_load/2/right")


@pytest.mark.parametrize(
    ("vendor", "fragment"),
    [
        (VendorFile(counts={"/pad_load/2/left": 800}), "sample count: /pad_load/1/left 1200"),
        (VendorFile(counts={"/pad_load/2/left": 1199}), "/pad_load/2/left 1199"),
        (
            VendorFile(channel_meta={"/pad_load/3/right": {"sample_rate_hz": "9600.0"}}),
            "sample rate [Hz]",
        ),
        (
            VendorFile(
                block_times={
                    "/pad_load/1/left": {0: T0 + 100_000, 1: T0 + 40_100_000, 2: T0 + 80_100_000}
                }
            ),
            "start at different times",
        ),
    ],
    ids=["count", "one-sample", "rate", "start"],
)
def test_inconsistent_channels(vendor: VendorFile, fragment: str) -> None:
    check(error_of(vendor.build()), E.INCONSISTENT_CHANNELS, fragment)


# --- timing ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("times", "fragment"),
    [
        ({1: T0 - 1}, "not after the previous block"),
        ({1: T0}, "not after the previous block"),
        ({1: T0 + 20_000_000}, "overlaps the previous block by 200.0 samples"),
        ({1: T0 + 60_000_000}, "leaves a gap of 200.0 samples"),
        ({1: T0 + 40_000_000 + 60_000}, "leaves a gap of 0.6 samples"),
    ],
    ids=["backwards", "repeated", "overlap", "gap", "drift"],
)
def test_bad_timestamps(times: dict[int, int], fragment: str) -> None:
    vendor = VendorFile(block_times={"/pad_load/2/right": times})
    check(error_of(vendor.build()), E.BAD_TIMESTAMPS, "/pad_load/2/right: block 2", fragment)


def test_blocks_may_be_of_any_size_and_timestamps_within_half_a_sample() -> None:
    vendor = VendorFile(block=333, block_times={"/pad_load/2/right": {1: T0 + 33_300_000 + 40_000}})
    assert read_bytes(vendor.build()).n_samples == 1_200


def test_bad_timestamps_pass_start_time() -> None:
    record = VendorFile().default_records()["/pass"] | {"start_time": "2025-03-01T12:00:01.25Z"}
    error = error_of(VendorFile(records={"/pass": record}).build())
    check(error, E.BAD_TIMESTAMPS, "/pass start_time", "+1.000000 s")


# --- samples --------------------------------------------------------------------------------


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite(value: float) -> None:
    vendor = VendorFile()
    samples = vendor.default_samples()
    samples[4, 777] = value
    vendor.samples = samples
    check(error_of(vendor.build()), E.NON_FINITE, "/pad_load/3/left: sample 777 (t = 0.077700 s)")


@pytest.mark.parametrize("unit", ["kg", "kn", "t", ""])
def test_unknown_unit(unit: str) -> None:
    vendor = VendorFile(channel_meta={"/pad_load/1/right": {"unit": unit}})
    check(error_of(vendor.build()), E.UNKNOWN_UNIT, f"unit {unit!r}")


@pytest.mark.parametrize(
    "vendor",
    [
        VendorFile(sensors=[]),
        VendorFile(counts={f"/pad_load/{s}/{r}": 0 for s in (1, 2, 3) for r in ("left", "right")}),
    ],
    ids=["no-channel", "no-sample"],
)
def test_empty_pass(vendor: VendorFile) -> None:
    check(error_of(vendor.build()), E.EMPTY_PASS, "no pad-load samples")


def test_too_long() -> None:
    data = VendorFile().build()  # 0.12 s
    check(error_of(data, max_duration_s=0.05), E.TOO_LONG, "0.05 s")
    assert read_bytes(data, max_duration_s=0.12).duration_s == 0.12


# --- layout ---------------------------------------------------------------------------------


def _station(**changes: Any) -> dict[str, Any]:
    return VendorFile().default_records()["/station"] | changes


@pytest.mark.parametrize(
    ("vendor", "fragment"),
    [
        (
            VendorFile(records={"/station": _station(sleepers=[1, 2])}),
            "/pad_load/3/left: sleeper 3 is not an instrumented sleeper of /station (1, 2)",
        ),
        (
            VendorFile(
                records={
                    "/station": _station(
                        calibration=[
                            {"sleeper": s, "rail": r}
                            for s in (1, 2, 3)
                            for r in ("left", "right")
                            if (s, r) != (2, "right")
                        ]
                    )
                }
            ),
            "/station has no calibration for /pad_load/2/right",
        ),
        (
            VendorFile(
                sensors=[
                    (1, "left", 0.0),
                    (1, "right", 0.0),
                    (2, "left", 0.6),
                    (2, "right", 0.6),
                    (3, "left", 1.8),
                    (3, "right", 1.2),
                ]
            ),
            "/pad_load/3/left: position 1.8 m disagrees with the layout",
        ),
        (
            VendorFile(records={"/station": _station(sleeper_spacing_m=0.75)}),
            "put sleeper 3 at 1.5 m",
        ),
    ],
    ids=["sleeper-not-instrumented", "no-calibration", "position", "spacing"],
)
def test_layout_mismatch(vendor: VendorFile, fragment: str) -> None:
    check(error_of(vendor.build()), E.LAYOUT_MISMATCH, fragment)


# --- the JSON form --------------------------------------------------------------------------


def _document(**changes: Any) -> dict[str, Any]:
    document = json.loads(pass_to_json(make_pass(n=400)))
    document.update(changes)
    return document


def json_error(document: Any, **kwargs: Any) -> RecordingError:
    data = document if isinstance(document, str | bytes) else json.dumps(document)
    with pytest.raises(RecordingError) as info:
        pass_from_json(data, **kwargs)
    return info.value


def _channel(index: int, **changes: Any) -> list[dict[str, Any]]:
    channels = _document()["channels"]
    channels[index].update(changes)
    return channels


@pytest.mark.parametrize(
    ("document", "code", "fragment"),
    [
        ("not json", E.NOT_JSON, "not JSON"),
        (b"\xff\xfe", E.NOT_JSON, "not JSON"),
        ("[1, 2]", E.NOT_JSON, "not a JSON object"),
        (_document(profile="other"), E.UNKNOWN_PROFILE, "'other'"),
        (_document(version=3), E.UNKNOWN_VERSION, "3"),
        (_document(version="1"), E.UNKNOWN_VERSION, "'1'"),
        (_document(version=True), E.UNKNOWN_VERSION, "True"),
        (_document(version=[1]), E.UNKNOWN_VERSION, "[1]"),
        (_document(metadata={"station_id": "S"}), E.INVALID_RECORD, "metadata.direction"),
        (_document(start_time_ns="soon"), E.INVALID_RECORD, "start_time_ns"),
        (_document(channels=_channel(1, samples="@@@@")), E.INVALID_RECORD, "not base64"),
        (_document(channels=_channel(1, samples="AAAAAAAA")), E.INVALID_RECORD, "not float32"),
        (_document(channels=[]), E.EMPTY_PASS, "no channel"),
        (
            _document(channels=_channel(2, sample_rate_hz=5_000.0)),
            E.INCONSISTENT_CHANNELS,
            "sample rate",
        ),
        (
            _document(channels=_channel(2, samples="AAAAAA==")),
            E.INCONSISTENT_CHANNELS,
            "sample count",
        ),
        (_document(channels=_channel(2, unit="kg")), E.UNKNOWN_UNIT, "'kg'"),
        (_document(channels=_channel(2, sleeper=4)), E.DUPLICATE_CHANNEL, "/pad_load/4/left"),
        (_document(channels=_channel(2, sleeper=9)), E.LAYOUT_MISMATCH, "sleeper 9"),
        (_document(channels=_channel(2, position_m=99.0)), E.LAYOUT_MISMATCH, "position 99"),
        (
            _document(
                channels=_channel(
                    2,
                    samples=base64.b64encode(np.full(400, np.nan, dtype="<f4").tobytes()).decode(),
                )
            ),
            E.NON_FINITE,
            "sample 0",
        ),
        (_document(start_time_ns=str(T0 + 10**9)), E.BAD_TIMESTAMPS, "start_time"),
    ],
    ids=[
        "not-json",
        "not-utf8",
        "not-object",
        "profile",
        "version",
        "version-string",
        "version-bool",
        "version-list",
        "metadata",
        "start-time-ns",
        "base64",
        "float32",
        "empty",
        "rate",
        "count",
        "unit",
        "duplicate",
        "layout",
        "position",
        "nan",
        "start",
    ],
)
def test_json_errors(document: Any, code: ErrorCode, fragment: str) -> None:
    check(json_error(document), code, fragment)


def test_json_too_long_and_missing_channel() -> None:
    check(json_error(_document(), max_duration_s=0.01), E.TOO_LONG, "0.01 s")
    document = _document()
    document["channels"] = document["channels"][:-1]
    check(json_error(document), E.MISSING_CHANNEL, "/pad_load/6/right")


# --- our own writer refuses what the reader refuses ---------------------------------------


def test_the_writer_refuses_an_invalid_pass() -> None:
    p = make_pass()
    broken = type(p)(**{**p.__dict__, "sample_rate_hz": 0.0})
    with pytest.raises(RecordingError) as info:
        write_pass(broken, io.BytesIO())
    assert info.value.code == E.INVALID_RECORD
    samples = p.samples.copy()
    samples[0, 0] = np.inf
    with pytest.raises(RecordingError) as info:
        pass_to_json(type(p)(**{**p.__dict__, "samples": samples}))
    assert info.value.code == E.NON_FINITE
    with pytest.raises(RecordingError) as info:
        read_pass(io.BytesIO(mcap_bytes(p)), max_duration_s=0.1)
    assert info.value.code == E.TOO_LONG
