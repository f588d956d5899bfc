"""Hostile uploads, built from the MCAP, zip and JSON specifications (shared by the security
tests and ``benchmarks/bench_security.py``).

Every builder is deterministic and writes valid framing (CRCs included), so that what refuses
the file is the bound under test, not a checksum.
"""

from __future__ import annotations

import base64
import io
import json
import struct
import tarfile
import zipfile
import zlib
from functools import cache
from pathlib import Path

import zstandard

from detector.recording import pass_to_json
from tests.test_recording import make_pass

MAGIC = b"\x89MCAP0\r\n"
OP_HEADER, OP_FOOTER, OP_CHUNK, OP_METADATA, OP_DATA_END = 0x01, 0x02, 0x06, 0x0C, 0x0F
PIECE = 16 << 20
GIB = 1 << 30


def _string(text: str) -> bytes:
    data = text.encode()
    return struct.pack("<I", len(data)) + data


def _record(opcode: int, body: bytes) -> bytes:
    return struct.pack("<BQ", opcode, len(body)) + body


def _zeros_zstd(size: int) -> tuple[bytes, int]:
    """``size`` zero bytes, zstd-compressed in pieces (never held whole), and their CRC-32."""
    out = io.BytesIO()
    crc = 0
    zero = bytes(PIECE)
    with zstandard.ZstdCompressor(level=3).stream_writer(out, closefd=False) as writer:
        left = size
        while left > 0:
            piece = zero[: min(left, PIECE)]
            writer.write(piece)
            crc = zlib.crc32(piece, crc)
            left -= len(piece)
    return out.getvalue(), crc


def mcap_with_chunk(records: bytes, uncompressed_size: int, crc: int, compression: str) -> bytes:
    """A ``scalewatch-pass`` MCAP file: header, version record, one chunk of ``records``
    (already compressed with ``compression``) that claims ``uncompressed_size`` bytes with CRC
    ``crc``, DataEnd with the data-section CRC, footer and closing magic."""
    head = MAGIC
    head += _record(OP_HEADER, _string("scalewatch-pass") + _string("hostile/1"))
    meta = _string("version") + _string("1")
    head += _record(OP_METADATA, _string("scalewatch-pass") + struct.pack("<I", len(meta)) + meta)
    chunk = struct.pack("<QQQI", 0, 0, uncompressed_size, crc) + _string(compression)
    chunk += struct.pack("<Q", len(records)) + records
    data = head + _record(OP_CHUNK, chunk)
    data += _record(OP_DATA_END, struct.pack("<I", zlib.crc32(data)))
    return data + _record(OP_FOOTER, struct.pack("<QQI", 0, 0, 0)) + MAGIC


@cache
def bomb_mcap(size: int = GIB) -> bytes:
    """A small MCAP file whose one zstd chunk holds ``size`` zero bytes (1 GiB: about 33 KB),
    its size and CRC stated truly: the decompression bomb of issue 21."""
    compressed, crc = _zeros_zstd(size)
    return mcap_with_chunk(compressed, size, crc, "zstd")


@cache
def lying_chunk_mcap(claimed: int = 1000, actual: int = 64 << 20) -> bytes:
    """An MCAP file whose zstd chunk claims ``claimed`` bytes and holds ``actual`` zeros."""
    compressed, _ = _zeros_zstd(actual)
    return mcap_with_chunk(compressed, claimed, zlib.crc32(bytes(claimed)), "zstd")


def zip_bomb(path: Path, entries: int = 5, size: int = 400 << 20) -> Path:
    """A zip of ``entries`` files of ``size`` zero bytes each, deflated (5 × 400 MiB: 2 MB)."""
    zero = bytes(PIECE)
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        for i in range(entries):
            with archive.open(f"pass-{i}.mcap", "w", force_zip64=True) as entry:
                left = size
                while left > 0:
                    entry.write(zero[: min(left, PIECE)])
                    left -= PIECE
    return path


class _Zeros(io.RawIOBase):
    """``size`` zero bytes as a stream (never held whole)."""

    def __init__(self, size: int) -> None:
        self.left = size

    def readable(self) -> bool:
        return True

    def readinto(self, buffer: memoryview) -> int:  # type: ignore[override]
        n = min(len(buffer), self.left)
        buffer[:n] = bytes(n)
        self.left -= n
        return n


def tar_bomb(path: Path, entries: int = 5, size: int = 400 << 20) -> Path:
    """A tar.gz of ``entries`` files of ``size`` zero bytes each (5 × 400 MiB: 2 MB)."""
    with tarfile.open(path, "w:gz", compresslevel=1) as archive:
        for i in range(entries):
            info = tarfile.TarInfo(f"pass-{i}.mcap")
            info.size = size
            archive.addfile(info, io.BufferedReader(_Zeros(size), PIECE))
    return path


def json_pass(station: str, seed: int = 0) -> dict[str, object]:
    """The JSON form of a small valid pass at ``station``, as a dict to break."""
    document = json.loads(pass_to_json(make_pass(n=400, seed=seed)))
    document["metadata"]["station_id"] = station
    return document


def json_many_channels(station: str, channels: int = 20_000, samples: int = 10) -> bytes:
    """A JSON pass with ``channels`` channels of ``samples`` samples each (issue 21: it stalled
    the worker for 27 s)."""
    document = json_pass(station)
    template = document["channels"][0]  # type: ignore[index]
    encoded = base64.b64encode(struct.pack("<f", 80.0) * samples).decode()  # 80 kN each
    document["channels"] = [
        {
            **template,
            "sleeper": 1 + i // 2,
            "rail": "left" if i % 2 == 0 else "right",
            "position_m": 0.6 * (i // 2),
            "samples": encoded,
        }
        for i in range(channels)
    ]
    document["layout"] = {
        "sleeper_spacing_m": 0.6,
        "sleepers": list(range(1, channels // 2 + 2)),
        "calibration": [
            {"sleeper": 1 + i // 2, "rail": "left" if i % 2 == 0 else "right"}
            for i in range(channels)
        ],
    }
    return json.dumps(document).encode()


def json_with_rate(station: str, rate: object) -> bytes:
    """A JSON pass whose channels all have ``sample_rate_hz`` = ``rate`` (raw JSON value)."""
    document = json_pass(station)
    for channel in document["channels"]:  # type: ignore[attr-defined]
        channel["sample_rate_hz"] = rate
    return json.dumps(document).encode()
