"""Property tests: random and mutated input never makes a reader raise anything but
RecordingError, and never makes it hang (a 60 s alarm turns a hang into a failure).
"""

from __future__ import annotations

import contextlib
import io
import json
import signal
import struct
import zlib
from collections.abc import Iterator
from functools import cache

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mcap.writer import CompressionType

from detector.errors import ErrorCode, RecordingError
from detector.recording import pass_from_json, pass_to_json, read_pass
from tests.test_recording import Pipe, VendorFile, make_pass, mcap_bytes

MAGIC = b"\x89MCAP0\r\n"
FUZZ = settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow], database=None
)


@contextlib.contextmanager
def no_hang(seconds: float = 60.0) -> Iterator[None]:
    """Fail, rather than wait for ever, if the body takes longer than ``seconds``."""
    if not hasattr(signal, "setitimer"):  # pragma: no cover - not on Linux
        yield
        return

    def alarm(signum: int, frame: object) -> None:
        raise AssertionError(f"the reader did not return within {seconds} s: it hangs")

    previous = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def outcome(data: bytes, *, seekable: bool = True) -> ErrorCode | None:
    """None if ``data`` reads as a pass, else the code of the RecordingError it raises."""
    stream = io.BytesIO(data) if seekable else io.BufferedReader(Pipe(data, step=997))
    with no_hang():
        try:
            read_pass(stream)
        except RecordingError as error:
            return error.code
    return None


@cache
def small_files() -> tuple[bytes, ...]:
    """Small valid files: ours (zstd) and a vendor's (uncompressed and lz4)."""
    vendor = VendorFile(sensors=[(1, "left", 0.0), (1, "right", 0.0)], n=300, block=100)
    return (
        mcap_bytes(make_pass(n=120, sleepers=(1, 2)), block_samples=50),
        vendor.build(),
        VendorFile(**{**vendor.__dict__, "compression": CompressionType.LZ4}).build(),
    )


def test_the_small_files_are_valid() -> None:
    for data in small_files():
        assert outcome(data) is None


@FUZZ
@given(st.binary(max_size=4096))
def test_random_bytes(data: bytes) -> None:
    assert outcome(data) in set(ErrorCode)


@FUZZ
@given(st.binary(max_size=4096), st.booleans())
def test_random_bytes_after_the_magic(data: bytes, seekable: bool) -> None:
    assert outcome(MAGIC + data, seekable=seekable) in set(ErrorCode)


@FUZZ
@given(st.data(), st.integers(0, 2), st.booleans())
def test_mutated_files(data: st.DataObject, which: int, seekable: bool) -> None:
    original = small_files()[which]
    mutated = bytearray(original)
    changes = data.draw(
        st.lists(st.tuples(st.integers(0, len(mutated) - 1), st.integers(0, 255)), max_size=6)
    )
    for position, value in changes:
        mutated[position] = value
    code = outcome(bytes(mutated), seekable=seekable)
    assert code is None or code in set(ErrorCode)
    if bytes(mutated) == original:
        assert code is None


@FUZZ
@given(st.data(), st.integers(0, 2))
def test_cut_spliced_and_shifted_files(data: st.DataObject, which: int) -> None:
    original = small_files()[which]
    start = data.draw(st.integers(0, len(original)))
    end = data.draw(st.integers(start, len(original)))
    insert = data.draw(st.binary(max_size=64))
    assert outcome(original[:start] + insert + original[end:]) in set(ErrorCode) | {None}
    if 0 < start < len(original):
        assert outcome(original[:start]) == ErrorCode.TRUNCATED


def _records(data: bytes) -> list[tuple[int, int, int]]:
    """(offset, opcode, length) of the top-level records of a valid file."""
    found, offset = [], len(MAGIC)
    while offset < len(data) - len(MAGIC):
        opcode, length = struct.unpack_from("<BQ", data, offset)
        found.append((offset, opcode, length))
        offset += 9 + length
    return found


@pytest.mark.parametrize("length", [2**64 - 1, 2**40, 2**31, 10**6])
def test_every_record_length_corrupted(length: int) -> None:
    for data in small_files():
        for offset, _, _ in _records(data):
            broken = bytearray(data)
            struct.pack_into("<Q", broken, offset + 1, length)
            assert outcome(bytes(broken)) in {ErrorCode.CORRUPT, ErrorCode.TRUNCATED}
            assert outcome(bytes(broken), seekable=False) in {
                ErrorCode.CORRUPT,
                ErrorCode.TRUNCATED,
            }


@cache
def uncompressed_file() -> tuple[bytes, list[tuple[int, int]]]:
    """A vendor file without compression and data-section CRC, and where its chunks' records are."""
    vendor = VendorFile(
        sensors=[(1, "left", 0.0), (1, "right", 0.0)],
        n=300,
        block=100,
        compression=CompressionType.NONE,
        data_crc=False,
    )
    data = vendor.build()
    chunks = []
    for offset, opcode, length in _records(data):
        if opcode == 0x06:  # chunk: 8+8+8 times and size, crc, "" compression, records length
            records = offset + 9 + 24 + 4 + 4 + 8
            chunks.append((records, offset + 9 + length))
    return data, chunks


@FUZZ
@given(st.data())
def test_mutated_chunk_content_with_a_valid_crc(data: st.DataObject) -> None:
    """Mutations that pass the CRC check reach the record parser inside the chunk."""
    original, chunks = uncompressed_file()
    start, end = chunks[data.draw(st.integers(0, len(chunks) - 1))]
    mutated = bytearray(original)
    for _ in range(data.draw(st.integers(1, 6))):
        position = data.draw(st.integers(start, end - 1))
        mutated[position] = data.draw(st.integers(0, 255))
    struct.pack_into("<I", mutated, start - 8 - 4 - 4, zlib.crc32(mutated[start:end]))
    assert outcome(bytes(mutated)) in set(ErrorCode) | {None}


@cache
def small_json() -> str:
    return pass_to_json(make_pass(n=40, sleepers=(1,)))


@FUZZ
@given(st.one_of(st.binary(max_size=2000), st.text(max_size=2000)))
def test_random_json_bodies(body: bytes | str) -> None:
    with no_hang(), pytest.raises(RecordingError):
        pass_from_json(body)


@FUZZ
@given(st.data())
def test_mutated_json_documents(data: st.DataObject) -> None:
    text = list(small_json())
    for _ in range(data.draw(st.integers(1, 4))):
        position = data.draw(st.integers(0, len(text) - 1))
        text[position] = data.draw(st.sampled_from('0123456789abcdefAZ+/=",:{}[] -.en'))
    with no_hang():
        try:
            pass_from_json("".join(text))
        except RecordingError as error:
            assert error.code in set(ErrorCode)


JSON_VALUES = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(max_size=8),
    lambda inner: (
        st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=8), inner, max_size=3)
    ),
    max_leaves=8,
)


@FUZZ
@given(st.data(), JSON_VALUES)
def test_json_documents_with_any_value_anywhere(data: st.DataObject, value: object) -> None:
    document = json.loads(small_json())
    containers = [document, document["metadata"], document["layout"], document["channels"][0]]
    container = data.draw(st.sampled_from(containers))
    key = data.draw(st.sampled_from([*container, "extra"]))
    container[key] = value
    with no_hang():
        try:
            pass_from_json(json.dumps(document))
        except RecordingError as error:
            assert error.code in set(ErrorCode)


@settings(max_examples=60, deadline=None, database=None)
@given(st.sampled_from(["/pass", "/station", "/truth", "block"]), JSON_VALUES)
def test_records_and_blocks_with_any_json(where: str, value: object) -> None:
    vendor = VendorFile(sensors=[(1, "left", 0.0)], n=200, block=100)
    if where == "block":
        vendor.block_payloads = {"/pad_load/1/left": json.dumps(value).encode()}
    else:
        vendor.records = {where: value}
    assert outcome(vendor.build()) in set(ErrorCode) | {None}
