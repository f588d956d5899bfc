"""Read and validate an MCAP file of the ``scalewatch-pass`` profile, front to back, once.

The reader walks the file record by record from a binary stream (seekable or not), so it holds
one record at a time besides the samples it keeps: a file is never in memory twice. On the way
it checks every CRC the file carries (the data-section CRC, each chunk's CRC, which the profile
requires, and the summary CRC), decodes the block messages into float32 samples, and counts the
preview messages without decoding them. The mcap package parses the records; this module adds
the bounds checks that keep a corrupt or hostile file from making it allocate or loop without
end, and turns every failure into a :class:`~detector.errors.RecordingError`.

The bounded byte source and the chunk decompression are in detector.mcap_bounded, the assembly
of the records into a pass in detector.mcap_assemble; this module walks the file's records.
"""

from __future__ import annotations

import struct
import zlib
from typing import IO

from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Header, Schema

from detector import mcap_profile as mp
from detector.errors import ErrorCode
from detector.mcap_assemble import _Assembler, check_register_version, validation_message
from detector.mcap_bounded import (
    _CHUNK_SLACK,
    _RECORD_HEAD,
    MAX_CHUNK_BYTES,
    MAX_RECORD_BYTES,
    _decompress,
    _err,
    _parse,
    _Source,
)
from detector.passes import DEFAULT_MAX_DURATION_S, Pass

__all__ = [
    "MAGIC",
    "MAX_CHUNK_BYTES",
    "MAX_RECORD_BYTES",
    "check_register_version",
    "read_mcap",
    "validation_message",
]

MAGIC = b"\x89MCAP0\r\n"
_CHUNK_OPCODES = frozenset({Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE})
_HEADER_MAX = 1 << 20
_MESSAGE_HEAD = struct.Struct("<HIQQ")


def _first_bytes(head: bytes) -> str:
    """How a file that is not MCAP begins, in words: its first bytes in hex, and as text where
    they are printable (a JSON or CSV file sent by mistake says so)."""
    if not head:
        return "is empty"
    text = head.decode("ascii", errors="replace")
    readable = f' ("{text}")' if text.isprintable() and "\ufffd" not in text else ""
    return f"starts with {head.hex(' ').upper()}{readable}"


def _chunk_records(data: bytes | bytearray, offset: int, assembler: _Assembler) -> None:
    """Dispatch the records inside one uncompressed chunk, counting its bytes against the
    budget of the channels declared so far (those of this chunk included)."""
    pos, n = 0, len(data)
    where = f"chunk at byte {offset}"
    while pos < n:
        assembler.charge(pos, where)
        if pos + 9 > n:
            raise _err(ErrorCode.CORRUPT, f"{where}: a record header is cut off")
        opcode, length = _RECORD_HEAD.unpack_from(data, pos)
        if opcode not in _CHUNK_OPCODES:
            raise _err(
                ErrorCode.CORRUPT,
                f"{where}: a record with opcode {opcode:#04x} at byte {pos} of the chunk; a "
                "chunk holds only schema, channel and message records",
            )
        pos += 9
        end = pos + length
        if end > n:
            raise _err(ErrorCode.CORRUPT, f"chunk at byte {offset}: a record overruns the chunk")
        if opcode == Opcode.MESSAGE:
            _message(data, pos, end, assembler, f"message in the chunk at byte {offset}")
        elif opcode == Opcode.SCHEMA:
            assembler.schema(_parse(Schema.read, data[pos:end], "a schema record"))
        elif opcode == Opcode.CHANNEL:
            assembler.channel(_parse(Channel.read, data[pos:end], "a channel record"))
        pos = end
    assembler.charge(n, where)
    assembler.uncompressed += n


def _message(data: bytes | bytearray, pos: int, end: int, assembler: _Assembler, what: str) -> None:
    if end - pos < _MESSAGE_HEAD.size:
        raise _err(ErrorCode.CORRUPT, f"{what} is shorter than a message header")
    channel_id, _, log_time, _ = _MESSAGE_HEAD.unpack_from(data, pos)
    assembler.message(channel_id, log_time, data, pos + _MESSAGE_HEAD.size, end)


def read_mcap(stream: IO[bytes], *, max_duration_s: float = DEFAULT_MAX_DURATION_S) -> Pass:
    """Read and validate a ``scalewatch-pass`` MCAP file from a binary stream.

    Parameters
    ----------
    stream
        Binary stream positioned at the start of the file; seekable or not.
    max_duration_s
        Longest pass accepted [s]; a longer one is ``too_long`` (checked while reading).

    Raises
    ------
    RecordingError
        With the code of the first problem found (docs/recording-format.md, "Errors").
    """
    src = _Source(stream)
    magic = src.read_some(len(MAGIC))
    if magic != MAGIC:
        if magic and MAGIC.startswith(magic):
            raise _err(ErrorCode.TRUNCATED, f"the file ends after {len(magic)} bytes")
        raise _err(
            ErrorCode.NOT_MCAP,
            f"this is not an MCAP recording: it {_first_bytes(magic)}, where an MCAP file "
            "starts with the bytes 89 4D 43 41 50 30 0D 0A",
        )
    assembler = _Assembler(max_duration_s)
    opcode, length = src.record_head("the header record")
    if opcode != Opcode.HEADER or length > _HEADER_MAX:
        raise _err(ErrorCode.CORRUPT, "the first record is not an MCAP header")
    header: Header = _parse(Header.read, src.read(length, "the header record"), "the header")
    if header.profile != mp.PROFILE:
        raise _err(
            ErrorCode.UNKNOWN_PROFILE,
            f"MCAP profile {header.profile!r}; a recorded pass has profile {mp.PROFILE!r}",
        )
    _data_section(src, assembler)
    _summary_section(src)
    return assembler.finish()


def _data_section(src: _Source, assembler: _Assembler) -> None:
    """Records from after the header to the DataEnd record, whose CRC is checked."""
    while True:
        crc_before = src.crc
        start = src.offset
        opcode, length = src.record_head("a record header")
        if opcode == Opcode.DATA_END:
            body = src.read(length, "the DataEnd record")
            if length < 4:
                raise _err(ErrorCode.CORRUPT, "the DataEnd record is too short")
            (stored,) = struct.unpack_from("<I", body)
            if stored not in (0, crc_before):
                raise _err(
                    ErrorCode.CORRUPT,
                    f"data section CRC mismatch (stored {stored:#010x}, computed "
                    f"{crc_before:#010x})",
                )
            return
        if opcode in (Opcode.HEADER, Opcode.FOOTER):
            raise _err(ErrorCode.CORRUPT, f"unexpected record (opcode {opcode}) at byte {start}")
        if opcode == Opcode.CHUNK:
            assembler.require_version("chunk")
            if length > MAX_CHUNK_BYTES + _CHUNK_SLACK:  # never read into memory
                raise _err(
                    ErrorCode.CORRUPT,
                    f"the chunk record at byte {start} claims {length} bytes, more than a "
                    f"chunk may be ({MAX_CHUNK_BYTES + _CHUNK_SLACK} bytes)",
                )
            body = src.read(length, "a chunk record")
            chunk: Chunk = _parse(Chunk.read, body, f"the chunk at byte {start}")
            del body
            _chunk_records(_decompress(chunk, start), start, assembler)
        elif opcode == Opcode.MESSAGE:
            assembler.require_version("message")
            body = src.read(length, "a message record")
            _message(body, 0, len(body), assembler, f"message at byte {start}")
        elif opcode == Opcode.SCHEMA:
            assembler.schema(_parse(Schema.read, src.read(length, "a schema"), "a schema record"))
        elif opcode == Opcode.CHANNEL:
            body = src.read(length, "a channel record")
            assembler.channel(_parse(Channel.read, body, "a channel record"))
        elif opcode == Opcode.METADATA:
            assembler.metadata(src.read(length, "a metadata record"))
        else:  # message indexes, attachments, records this reader does not know
            src.skip(length, f"a record (opcode {opcode})")


def _summary_section(src: _Source) -> None:
    """Summary records (skipped), the footer with its CRC, the closing magic, the end."""
    summary_start = src.offset
    src.crc = 0
    while True:
        opcode, length = src.record_head("the summary or footer")
        if opcode == Opcode.FOOTER:
            crc_head = src.crc
            body = src.read(length, "the footer")
            if length != 20:
                raise _err(ErrorCode.CORRUPT, f"the footer has {length} bytes, not 20")
            start, _, stored = struct.unpack("<QQI", body)
            expected_start = 0 if src.offset - 29 == summary_start else summary_start
            if start != expected_start:
                raise _err(ErrorCode.CORRUPT, "the footer's summary offset is wrong")
            computed = zlib.crc32(body[:16], crc_head)
            if stored not in (0, computed):
                raise _err(
                    ErrorCode.CORRUPT,
                    f"summary CRC mismatch (stored {stored:#010x}, computed {computed:#010x})",
                )
            break
        if opcode in (Opcode.HEADER, Opcode.DATA_END, Opcode.CHUNK, Opcode.MESSAGE):
            raise _err(ErrorCode.CORRUPT, f"record with opcode {opcode} in the summary section")
        src.skip(length, "a summary record")
    if src.read(len(MAGIC), "the closing magic") != MAGIC:
        raise _err(ErrorCode.CORRUPT, "the file does not end with the MCAP magic")
    if src.read_some(1):
        raise _err(ErrorCode.CORRUPT, "there are bytes after the closing MCAP magic")
