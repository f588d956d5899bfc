"""MCAP reading, the bounded part: the byte stream and the chunks, each within its limits.

:class:`_Source` reads a binary stream front to back with its offset and a running CRC-32,
never past the stream's end nor more than :data:`MAX_RECORD_BYTES` for one record;
:func:`_parse` parses one record with the mcap package; :func:`_decompress` decompresses a chunk
(zstd, lz4 or none) to at most one byte past the size it claims and at most
:data:`MAX_CHUNK_BYTES`, and checks its size and CRC. Every failure is a
:class:`~detector.errors.RecordingError`. Used by :mod:`detector.mcap_read`.
"""

from __future__ import annotations

import io
import struct
import zlib
from typing import IO, Any

import lz4.frame
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.records import Chunk

from detector import mcap_profile as mp
from detector.errors import ErrorCode, RecordingError

MAX_RECORD_BYTES = 1 << 31
"""Largest record the reader accepts [bytes]."""
MAX_CHUNK_BYTES = mp.MAX_CHUNK_BYTES
"""Largest uncompressed chunk the reader accepts [bytes] (the profile's limit)."""
_CHUNK_SLACK = 1 << 20
"""How much longer than MAX_CHUNK_BYTES a chunk record may be (its compressed data)."""
_PIECE = 1 << 24
_INFLATE_PIECE = 1 << 20
_RECORD_HEAD = struct.Struct("<BQ")


def _err(code: ErrorCode, message: str) -> RecordingError:
    return RecordingError(code, message)


class _Source:
    """A binary stream read front to back, with the offset and a running CRC-32."""

    def __init__(self, stream: IO[bytes]) -> None:
        self._stream = stream
        self.offset = 0
        self.crc = 0
        self.size: int | None = None
        try:
            if stream.seekable():
                here = stream.tell()
                self.size = stream.seek(0, io.SEEK_END) - here
                stream.seek(here)
        except (OSError, ValueError):
            self.size = None

    def _truncated(self, got: int, n: int, what: str) -> RecordingError:
        return _err(
            ErrorCode.TRUNCATED,
            f"the file ends at byte {self.offset + got} inside {what} ({n - got} bytes "
            "missing): it is cut short (or a record length is corrupt)",
        )

    def read(self, n: int, what: str) -> bytes:
        """Exactly ``n`` bytes, or RecordingError(truncated)."""
        if self.size is not None and n > self.size - self.offset:
            raise self._truncated(max(self.size - self.offset, 0), n, what)
        parts: list[bytes] = []
        got = 0
        while got < n:
            piece = self._stream.read(min(n - got, _PIECE))
            if not piece:
                raise self._truncated(got, n, what)
            parts.append(piece)
            got += len(piece)
        data = parts[0] if len(parts) == 1 else b"".join(parts)
        self.crc = zlib.crc32(data, self.crc)
        self.offset += n
        return data

    def skip(self, n: int, what: str) -> None:
        """Read past ``n`` bytes, in pieces, keeping the CRC."""
        while n > 0:
            step = min(n, _PIECE)
            self.read(step, what)
            n -= step

    def read_some(self, n: int) -> bytes:
        """Up to ``n`` bytes (fewer only at the end of the stream)."""
        parts: list[bytes] = []
        got = 0
        while got < n:
            piece = self._stream.read(n - got)
            if not piece:
                break
            parts.append(piece)
            got += len(piece)
        data = b"".join(parts)
        self.crc = zlib.crc32(data, self.crc)
        self.offset += len(data)
        return data

    def record_head(self, what: str) -> tuple[int, int]:
        """Opcode and length of the next record."""
        opcode, length = _RECORD_HEAD.unpack(self.read(9, what))
        if length > MAX_RECORD_BYTES:
            raise _err(
                ErrorCode.CORRUPT,
                f"record at byte {self.offset - 9} claims {length} bytes, more than the limit "
                f"of {MAX_RECORD_BYTES}",
            )
        return opcode, length


def _parse(reader: Any, body: bytes | bytearray, what: str) -> Any:
    """A record parsed by the mcap package, or RecordingError(corrupt)."""
    try:
        return reader(ReadDataStream(io.BytesIO(body)))
    except Exception as exc:  # the mcap package raises many kinds on malformed bytes
        raise _err(ErrorCode.CORRUPT, f"{what} does not parse: {exc}") from exc


def _too_large(where: str, size: int, limit: int) -> RecordingError:
    return _err(
        ErrorCode.UNCOMPRESSED_TOO_LARGE,
        f"{where} claims {size} uncompressed bytes, more than the limit of {limit} bytes",
    )


def _inflate_zstd(compressed: bytes, size: int) -> bytearray:
    """At most ``size + 1`` bytes of a zstd chunk, decompressed piece by piece into one buffer
    (the output stops there, whatever the data would expand to)."""
    out = bytearray(size + 1)
    view = memoryview(out)
    got = 0
    with zstandard.ZstdDecompressor().stream_reader(io.BytesIO(compressed)) as reader:
        while got <= size:
            n = reader.readinto(view[got : min(got + _INFLATE_PIECE, size + 1)])
            if not n:
                break
            got += n
    view.release()
    del out[got:]
    return out


def _decompress(chunk: Chunk, offset: int, limit: int = MAX_CHUNK_BYTES) -> bytes | bytearray:
    """Uncompressed records of a chunk, with the size and CRC checked.

    A chunk that claims more than ``limit`` bytes is refused before anything is decompressed;
    decompression stops one byte past the size the chunk claims, so a chunk that lies about its
    size never makes the reader hold more than ``limit + 1`` bytes.
    """
    size = chunk.uncompressed_size
    where = f"chunk at byte {offset}"
    if size > limit:
        raise _too_large(where, size, limit)
    data: bytes | bytearray
    try:
        if chunk.compression == "":
            data = chunk.data
        elif chunk.compression == "zstd":
            data = _inflate_zstd(chunk.data, size)
        elif chunk.compression == "lz4":
            data = lz4.frame.LZ4FrameDecompressor().decompress(chunk.data, max_length=size + 1)
        else:
            raise _err(
                ErrorCode.UNSUPPORTED_ENCODING,
                f"{where} uses compression {chunk.compression!r}; the profile allows zstd, lz4 "
                "or none",
            )
    except RecordingError:
        raise
    except Exception as exc:  # zstandard.ZstdError, lz4's RuntimeError, …
        raise _err(ErrorCode.CORRUPT, f"{where} does not decompress: {exc}") from exc
    if len(data) != size:
        raise _err(ErrorCode.CORRUPT, f"{where} holds {len(data)} bytes, its record says {size}")
    if chunk.uncompressed_crc == 0:
        raise _err(ErrorCode.CORRUPT, f"{where} has no CRC; the profile requires chunk CRCs")
    crc = zlib.crc32(data)
    if crc != chunk.uncompressed_crc:
        raise _err(
            ErrorCode.CORRUPT,
            f"{where}: CRC mismatch (stored {chunk.uncompressed_crc:#010x}, computed {crc:#010x})",
        )
    return data
