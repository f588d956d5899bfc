"""The detector's readers bound what a hostile file makes them decompress, allocate and accept
(docs/recording-format.md, "Limits"): decompression bombs, chunks that lie about their size,
chunks of junk, and passes no station records.
"""

from __future__ import annotations

import io
import json
import tracemalloc
import zlib
from collections.abc import Callable
from pathlib import Path

import lz4.frame
import numpy as np
import pytest
import zstandard
from mcap.writer import CompressionType, Writer

from detector import mcap_profile as mp
from detector.errors import ErrorCode, RecordingError
from detector.pass_json import MAX_JSON_VALUES, pass_from_json, read_pass_json
from detector.passes import Pass, validate_pass
from detector.recording import pass_to_json, read_pass
from detector.records import ChannelCalibration, Sensor, StationLayout
from tests.security.hostile import (
    GIB,
    bomb_mcap,
    json_many_channels,
    json_pass,
    json_with_rate,
    lying_chunk_mcap,
    mcap_with_chunk,
)
from tests.test_recording import VendorFile, make_pass, mcap_bytes

MIB = 1 << 20


def _refusal(read: Callable[[], object]) -> tuple[RecordingError, int]:
    """The RecordingError ``read`` raises and the peak of what Python allocated meanwhile."""
    tracemalloc.start()
    try:
        with pytest.raises(RecordingError) as info:
            read()
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    return info.value, peak


# --- decompression ------------------------------------------------------------------------


def test_a_chunk_claiming_a_gibibyte_is_refused_before_it_is_decompressed() -> None:
    data = bomb_mcap(GIB)
    error, peak = _refusal(lambda: read_pass(io.BytesIO(data)))
    assert (error.code, peak < 4 * MIB) == (ErrorCode.UNCOMPRESSED_TOO_LARGE, True), (
        error,
        peak,
    )


def test_the_bomb_is_refused_from_a_stream_that_cannot_seek() -> None:
    data = bomb_mcap(GIB)
    error, peak = _refusal(lambda: read_pass(io.BufferedReader(io.BytesIO(data))))
    assert (error.code, peak < 4 * MIB) == (ErrorCode.UNCOMPRESSED_TOO_LARGE, True)


def test_the_limit_is_the_profiles_chunk_limit() -> None:
    data = bomb_mcap(mp.MAX_CHUNK_BYTES + 1)
    with pytest.raises(RecordingError, match=f"more than the limit of {mp.MAX_CHUNK_BYTES}"):
        read_pass(io.BytesIO(data))


def test_a_zstd_chunk_that_lies_about_its_size_stops_one_byte_past_it() -> None:
    data = lying_chunk_mcap(claimed=1000, actual=64 * MIB)
    error, peak = _refusal(lambda: read_pass(io.BytesIO(data)))
    assert (error.code, "holds 1001 bytes" in error.message, peak < 4 * MIB) == (
        ErrorCode.CORRUPT,
        True,
        True,
    ), (error, peak)


def test_an_lz4_chunk_that_lies_about_its_size_stops_one_byte_past_it() -> None:
    compressed = lz4.frame.compress(bytes(64 * MIB))
    data = mcap_with_chunk(compressed, 1000, 0x1234, "lz4")
    error, peak = _refusal(lambda: read_pass(io.BytesIO(data)))
    assert (error.code, "holds 1001 bytes" in error.message, peak < 4 * MIB) == (
        ErrorCode.CORRUPT,
        True,
        True,
    ), (error, peak)


def _chunk_offset(data: bytes) -> int:
    """Offset of the first chunk record of a file."""
    at = len(b"\x89MCAP0\r\n")
    while data[at] != 0x06:
        at += 9 + int.from_bytes(data[at + 1 : at + 9], "little")
    return at


def test_a_chunk_record_longer_than_any_chunk_is_never_read() -> None:
    data = bytearray(mcap_with_chunk(b"", 0, 0, ""))
    at = _chunk_offset(bytes(data))
    data[at + 1 : at + 9] = (mp.MAX_CHUNK_BYTES + (2 << 20)).to_bytes(8, "little")
    data += bytes(mp.MAX_CHUNK_BYTES + (3 << 20))  # the bytes are there: not truncated
    stream = io.BytesIO(bytes(data))
    del data
    error, peak = _refusal(lambda: read_pass(stream))
    assert (error.code, "more than a chunk may be" in error.message, peak < 4 * MIB) == (
        ErrorCode.CORRUPT,
        True,
        True,
    ), (error, peak)


def test_a_chunk_of_zeros_is_not_read_as_empty_records() -> None:
    size = 1 * MIB
    data = mcap_with_chunk(zstandard.compress(bytes(size)), size, zlib.crc32(bytes(size)), "zstd")
    with pytest.raises(RecordingError, match="opcode 0x00") as info:
        read_pass(io.BytesIO(data))
    assert info.value.code == ErrorCode.CORRUPT


def _junk_file(total: int, chunk_size: int = 4 * MIB, payload: int = 64 * 1024) -> bytes:
    """A file of messages on a topic the profile ignores, ``total`` bytes of them, before any
    pad-load channel is declared (valid MCAP, CRCs included)."""
    stream = io.BytesIO()
    writer = Writer(stream, chunk_size=chunk_size, compression=CompressionType.ZSTD)
    writer.start(profile=mp.PROFILE, library="hostile/1")
    writer.add_metadata(mp.VERSION_RECORD, {"version": "1"})
    schema = writer.register_schema("junk", "jsonschema", b"{}")
    channel = writer.register_channel("/vendor/junk", "json", schema)
    body = b'{"x": "' + b"a" * (payload - 9) + b'"}'
    for i in range(total // payload + 1):
        writer.add_message(channel, i + 1, body, i + 1)
    writer.finish()
    return stream.getvalue()


def test_chunks_of_junk_stop_at_the_record_allowance() -> None:
    data = _junk_file(mp.RECORD_BYTES + 8 * MIB)
    error, peak = _refusal(lambda: read_pass(io.BytesIO(data)))
    assert (error.code, peak < 16 * MIB) == (ErrorCode.UNCOMPRESSED_TOO_LARGE, True), (
        error,
        peak,
    )


def test_junk_within_the_allowance_is_read_through() -> None:
    data = _junk_file(2 * MIB)
    with pytest.raises(RecordingError) as info:
        read_pass(io.BytesIO(data))
    assert info.value.code == ErrorCode.EMPTY_PASS  # read to the end: there is no sample


def test_the_budget_grows_with_the_channels_a_real_pass_declares() -> None:
    # 8 channels × 60 s at 10 kHz: about 40 MB uncompressed, more than the record allowance
    p = make_pass(n=600_000, sleepers=(1, 2, 3, 4), seed=3)
    data = mcap_bytes(p)
    assert read_pass(io.BytesIO(data)).n_samples == 600_000


def test_the_budget_counts_the_declared_channels() -> None:
    budget = mp.uncompressed_budget([10_000.0, 10_000.0], 900.0)
    assert budget == mp.RECORD_BYTES + 2 * 9_000_000 * mp.SAMPLE_BYTES


def test_the_budget_never_exceeds_the_profiles_duration() -> None:
    assert mp.uncompressed_budget([1_000.0], float("inf")) == mp.uncompressed_budget(
        [1_000.0], mp.MAX_DURATION_S
    )


# --- plausibility -------------------------------------------------------------------------


def _sensors(n: int) -> list[tuple[int | str, str, float]]:
    return [(1 + i // 2, "left" if i % 2 == 0 else "right", 0.6 * (i // 2)) for i in range(n)]


def test_an_mcap_file_with_more_channels_than_a_station_records_is_refused() -> None:
    data = VendorFile(sensors=_sensors(mp.MAX_CHANNELS + 2), n=10, block=10).build()
    with pytest.raises(RecordingError, match="more than 256 pad-load channels") as info:
        read_pass(io.BytesIO(data))
    assert info.value.code == ErrorCode.TOO_MANY_CHANNELS


def test_an_mcap_file_with_the_most_channels_is_read() -> None:
    data = VendorFile(sensors=_sensors(mp.MAX_CHANNELS), n=10, block=10).build()
    assert read_pass(io.BytesIO(data)).n_sensors == mp.MAX_CHANNELS


@pytest.mark.parametrize("rate", ["1e308", "99.9", "100000.5", "1e6"])
def test_an_mcap_channel_rate_outside_a_stations_is_refused(rate: str) -> None:
    topics = [f"/pad_load/{s}/{r}" for s, r, _ in _sensors(4)]
    data = VendorFile(
        sensors=_sensors(4), channel_meta={t: {"sample_rate_hz": rate} for t in topics}
    ).build()
    with pytest.raises(RecordingError, match="outside what a station records") as info:
        read_pass(io.BytesIO(data))
    assert info.value.code == ErrorCode.INVALID_RECORD


@pytest.mark.parametrize("rate", [1e308, 1e6, 99.0, "10000", True, None])
def test_a_json_sample_rate_must_be_a_plausible_number(rate: object) -> None:
    with pytest.raises(RecordingError, match="sample_rate_hz") as info:
        pass_from_json(json_with_rate("S-1", rate))
    assert info.value.code == ErrorCode.INVALID_RECORD


def test_a_json_sample_rate_may_be_an_integer() -> None:
    document = json_with_rate("S-1", 10_000)
    assert pass_from_json(document).sample_rate_hz == 10_000.0


@pytest.mark.parametrize("field", ["sleeper", "position_m"])
def test_json_channel_numbers_are_not_strings(field: str) -> None:
    document = json_pass("S-1")
    channel = document["channels"][0]  # type: ignore[index]
    channel[field] = str(channel[field])
    with pytest.raises(RecordingError, match=field) as info:
        pass_from_json(json.dumps(document))
    assert info.value.code == ErrorCode.INVALID_RECORD


def test_a_json_pass_of_twenty_thousand_channels_is_refused_before_it_is_validated() -> None:
    data = json_many_channels("S-1", channels=20_000, samples=10)
    with pytest.raises(RecordingError, match="20000 pad-load channels") as info:
        pass_from_json(data)
    assert info.value.code == ErrorCode.TOO_MANY_CHANNELS


def test_a_json_body_of_tiny_values_is_refused_before_it_is_parsed() -> None:
    data = b"[" + b"[]," * (MAX_JSON_VALUES + 1) + b"[]]"  # 250 000 lists: 16 MB parsed
    error, peak = _refusal(lambda: pass_from_json(data))
    assert (error.code, "JSON values" in error.message, peak < MIB) == (
        ErrorCode.INVALID_RECORD,
        True,
        True,
    ), (error, peak)


def test_a_pass_in_code_is_held_to_the_same_limits() -> None:
    n = mp.MAX_CHANNELS + 2
    sensors = tuple(Sensor(sleeper=s, rail=r, position_m=x) for s, r, x in _sensors(n))
    p = make_pass(n=10)
    big = Pass(
        samples=np.full((n, 10), 80.0, dtype=np.float32),
        sensors=sensors,
        sample_rate_hz=p.sample_rate_hz,
        start_time_ns=p.start_time_ns,
        metadata=p.metadata,
        layout=StationLayout(
            sleeper_spacing_m=0.6,
            sleepers=tuple(sorted({s.sleeper for s in sensors})),
            calibration=tuple(ChannelCalibration(sleeper=s.sleeper, rail=s.rail) for s in sensors),
        ),
    )
    with pytest.raises(RecordingError) as info:
        validate_pass(big)
    assert info.value.code == ErrorCode.TOO_MANY_CHANNELS


def test_a_pass_longer_than_the_profile_allows_is_too_long_whatever_the_setting() -> None:
    rate = mp.MIN_SAMPLE_RATE_HZ
    p = make_pass(n=int(rate * mp.MAX_DURATION_S) + 100, rate=rate, sleepers=(1,))
    with pytest.raises(RecordingError, match="3600 s") as info:
        validate_pass(p, max_duration_s=float("inf"))
    assert info.value.code == ErrorCode.TOO_LONG


# --- the JSON form read from a file -------------------------------------------------------


def test_the_json_form_is_read_from_its_file(tmp_path: Path) -> None:
    p = make_pass(n=2_000)
    path = tmp_path / "pass.json"
    path.write_text(pass_to_json(p))
    assert read_pass_json(path).samples.tobytes() == p.samples.tobytes()


def test_a_json_file_that_does_not_decode_is_not_json(tmp_path: Path) -> None:
    path = tmp_path / "pass.json"
    path.write_bytes(b"\x80\x81{}")  # not UTF-8, and no BOM of another encoding
    with pytest.raises(RecordingError) as info:
        read_pass_json(path)
    assert info.value.code == ErrorCode.NOT_JSON


def test_a_json_file_with_a_byte_order_mark_is_read(tmp_path: Path) -> None:
    p = make_pass(n=200)
    path = tmp_path / "pass.json"
    path.write_bytes(b"\xef\xbb\xbf" + pass_to_json(p).encode())
    assert read_pass_json(path).samples.tobytes() == p.samples.tobytes()


def test_reading_the_json_form_holds_about_twice_the_file(tmp_path: Path) -> None:
    p = make_pass(n=400_000, sleepers=(1, 2))  # 4 channels: a 8.5 MB document
    path = tmp_path / "pass.json"
    path.write_text(pass_to_json(p))
    size = path.stat().st_size
    tracemalloc.start()
    try:
        read_pass_json(path)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 2.5 * size, (peak, size)  # it was 3.2 times when read whole first
