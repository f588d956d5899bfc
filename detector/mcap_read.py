"""Read and validate an MCAP file of the ``scalewatch-pass`` profile, front to back, once.

The reader walks the file record by record from a binary stream (seekable or not), so it holds
one record at a time besides the samples it keeps: a file is never in memory twice. On the way
it checks every CRC the file carries (the data-section CRC, each chunk's CRC, which the profile
requires, and the summary CRC), decodes the block messages into float32 samples, and counts the
preview messages without decoding them. The mcap package parses the records; this module adds
the bounds checks that keep a corrupt or hostile file from making it allocate or loop without
end, and turns every failure into a :class:`~detector.errors.RecordingError`.
"""

from __future__ import annotations

import base64
import binascii
import io
import json
import math
import struct
import zlib
from dataclasses import dataclass, field
from typing import IO, Any, TypeVar

import lz4.frame
import numpy as np
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Header, Metadata, Schema
from numpy.typing import NDArray
from pydantic import BaseModel, ValidationError

from detector import mcap_profile as mp
from detector.errors import ErrorCode, RecordingError
from detector.passes import DEFAULT_MAX_DURATION_S, UNIT_TO_NEWTON, Pass, validate_pass
from detector.records import (
    DetectorMessage,
    GroundTruth,
    PassMetadata,
    Sensor,
    StationLayout,
)

MAGIC = b"\x89MCAP0\r\n"
MAX_RECORD_BYTES = 1 << 31
"""Largest record the reader accepts [bytes]."""
MAX_CHUNK_BYTES = mp.MAX_CHUNK_BYTES
"""Largest uncompressed chunk the reader accepts [bytes] (the profile's limit)."""
_CHUNK_SLACK = 1 << 20
"""How much longer than MAX_CHUNK_BYTES a chunk record may be (its compressed data)."""
_PIECE = 1 << 24
_INFLATE_PIECE = 1 << 20
_CHUNK_OPCODES = frozenset({Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE})
_HEADER_MAX = 1 << 20
_MESSAGE_HEAD = struct.Struct("<HIQQ")
_RECORD_HEAD = struct.Struct("<BQ")

M = TypeVar("M", bound=BaseModel)
R = TypeVar("R")


def _first_bytes(head: bytes) -> str:
    """How a file that is not MCAP begins, in words: its first bytes in hex, and as text where
    they are printable (a JSON or CSV file sent by mistake says so)."""
    if not head:
        return "is empty"
    text = head.decode("ascii", errors="replace")
    readable = f' ("{text}")' if text.isprintable() and "\ufffd" not in text else ""
    return f"starts with {head.hex(' ').upper()}{readable}"


def _err(code: ErrorCode, message: str) -> RecordingError:
    return RecordingError(code, message)


def validation_message(exc: ValidationError, limit: int = 3) -> str:
    """The first errors of a pydantic ValidationError as ``field.path: reason; …``."""
    parts = []
    for error in exc.errors()[:limit]:
        where = ".".join(str(item) for item in error["loc"]) or "(record)"
        parts.append(f"{where}: {error['msg']}")
    more = len(exc.errors()) - limit
    return "; ".join(parts) + (f"; and {more} more" if more > 0 else "")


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


@dataclass
class _PadChannel:
    """A pad-load channel while its blocks arrive."""

    sensor: Sensor
    rate: float
    blocks: list[NDArray[np.float32]] = field(default_factory=list)
    count: int = 0
    first_ns: int | None = None
    last_ns: int = 0


@dataclass
class _Channel:
    topic: str
    kind: str  # "record", "pad", "preview", "detector" or "other"
    record: Channel
    messages: int = 0
    pad: _PadChannel | None = None


class _Assembler:
    """Collects what the records say and builds the Pass at the end."""

    def __init__(self, max_duration_s: float) -> None:
        self.max_duration_s = max_duration_s
        self.pad_count = 0
        self.uncompressed = 0
        """Uncompressed bytes of the chunks read so far."""
        self.budget = mp.uncompressed_budget((), max_duration_s)
        """What ``uncompressed`` may reach with the channels declared so far."""
        self.version: int | None = None
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, _Channel] = {}
        self.topics: dict[str, int] = {}
        self.records: dict[str, BaseModel] = {}
        self.detector: list[DetectorMessage] = []

    # --- records ------------------------------------------------------------------------
    def metadata(self, body: bytes) -> None:
        record: Metadata = _parse(Metadata.read, body, "a metadata record")
        if record.name != mp.VERSION_RECORD:
            return
        if self.version is not None:
            raise _err(ErrorCode.INVALID_RECORD, f"two {mp.VERSION_RECORD!r} metadata records")
        text = record.metadata.get("version")
        if (
            not (text and text.isascii() and text.isdigit())
            or int(text) not in mp.SUPPORTED_VERSIONS
        ):
            raise _err(
                ErrorCode.UNKNOWN_VERSION,
                f"profile version {text!r}; this reader knows version "
                f"{', '.join(map(str, sorted(mp.SUPPORTED_VERSIONS)))}",
            )
        self.version = int(text)

    def require_version(self, what: str) -> None:
        if self.version is None:
            raise _err(
                ErrorCode.UNKNOWN_VERSION,
                f"no {mp.VERSION_RECORD!r} metadata record with the profile version before the "
                f"first {what}",
            )

    def charge(self, n: int, where: str) -> None:
        """Count ``n`` more uncompressed bytes; ``uncompressed_too_large`` past the budget."""
        if self.uncompressed + n > self.budget:
            raise _err(
                ErrorCode.UNCOMPRESSED_TOO_LARGE,
                f"{where}: the chunks decompress to more than {self.budget} bytes, the limit "
                f"for {self.pad_count} pad-load channels of at most {self.max_duration_s:g} s "
                "(docs/recording-format.md, Limits)",
            )

    def schema(self, record: Schema) -> None:
        known = self.schemas.get(record.id)
        if known is not None and known != record:
            raise _err(ErrorCode.CORRUPT, f"schema id {record.id} is defined twice, differently")
        self.schemas[record.id] = record

    def channel(self, record: Channel) -> None:
        known = self.channels.get(record.id)
        if known is not None:
            if known.record != record:
                raise _err(ErrorCode.CORRUPT, f"channel id {record.id} is defined twice")
            return
        topic = record.topic
        if topic in self.topics:
            raise _err(ErrorCode.DUPLICATE_CHANNEL, f"two channels have the topic {topic}")
        kind = self._kind(topic)
        if kind != "other":
            self._check_encoding(record)
        entry = _Channel(topic, kind, record)
        if kind == "pad":
            self.pad_count += 1
            if self.pad_count > mp.MAX_CHANNELS:
                raise _err(
                    ErrorCode.TOO_MANY_CHANNELS,
                    f"more than {mp.MAX_CHANNELS} pad-load channels (the limit; {topic} is "
                    f"channel {self.pad_count})",
                )
            entry.pad = self._pad_channel(record)
            self.budget += mp.uncompressed_budget((entry.pad.rate,), self.max_duration_s)
            self.budget -= mp.RECORD_BYTES
        self.channels[record.id] = entry
        self.topics[topic] = record.id

    @staticmethod
    def _kind(topic: str) -> str:
        if topic in mp.RECORD_MODELS:
            return "record"
        if topic == mp.TOPIC_PREVIEW:
            return "preview"
        if topic.startswith(mp.DETECTOR_PREFIX):
            return "detector"
        if topic.startswith(mp.PAD_LOAD_PREFIX):
            if mp.parse_pad_load_topic(topic) is None:
                raise _err(
                    ErrorCode.INVALID_RECORD,
                    f"topic {topic!r} is not /pad_load/<sleeper>/<rail> (sleeper a number "
                    "without leading zeros, rail left or right)",
                )
            return "pad"
        return "other"

    def _check_encoding(self, record: Channel) -> None:
        if record.message_encoding != mp.MESSAGE_ENCODING:
            raise _err(
                ErrorCode.UNSUPPORTED_ENCODING,
                f"{record.topic}: message encoding {record.message_encoding!r}, the profile "
                f"requires {mp.MESSAGE_ENCODING!r}",
            )
        schema = self.schemas.get(record.schema_id)
        if record.schema_id == 0 or schema is None:
            raise _err(
                ErrorCode.UNSUPPORTED_ENCODING if record.schema_id == 0 else ErrorCode.CORRUPT,
                f"{record.topic}: schema id {record.schema_id} is not a schema defined before "
                f"the channel (the profile requires a {mp.SCHEMA_ENCODING!r} schema)",
            )
        if schema.encoding != mp.SCHEMA_ENCODING:
            raise _err(
                ErrorCode.UNSUPPORTED_ENCODING,
                f"{record.topic}: schema encoding {schema.encoding!r}, the profile requires "
                f"{mp.SCHEMA_ENCODING!r}",
            )

    def _pad_channel(self, record: Channel) -> _PadChannel:
        parsed = mp.parse_pad_load_topic(record.topic)
        assert parsed is not None
        sleeper, rail = parsed
        meta = record.metadata
        unit = meta.get(mp.META_UNIT, mp.DEFAULT_UNIT)
        if unit not in UNIT_TO_NEWTON:
            raise _err(
                ErrorCode.UNKNOWN_UNIT,
                f"{record.topic}: unit {unit!r} is not one of {', '.join(UNIT_TO_NEWTON)}",
            )
        values = {}
        for key in (mp.META_SAMPLE_RATE, mp.META_POSITION):
            text = meta.get(key)
            if text is None:
                raise _err(
                    ErrorCode.INVALID_RECORD, f"{record.topic}: channel metadata has no {key}"
                )
            try:
                values[key] = float(text)
            except ValueError:
                values[key] = math.nan
            if not math.isfinite(values[key]):
                raise _err(
                    ErrorCode.INVALID_RECORD,
                    f"{record.topic}: channel metadata {key} = {text!r} is not a finite number",
                )
        rate = values[mp.META_SAMPLE_RATE]
        if rate <= 0:
            raise _err(ErrorCode.INVALID_RECORD, f"{record.topic}: sample_rate_hz must be > 0")
        if not mp.MIN_SAMPLE_RATE_HZ <= rate <= mp.MAX_SAMPLE_RATE_HZ:
            raise _err(
                ErrorCode.INVALID_RECORD,
                f"{record.topic}: sample_rate_hz = {text} is outside what a station records "
                f"({mp.MIN_SAMPLE_RATE_HZ:g} to {mp.MAX_SAMPLE_RATE_HZ:g} Hz)",
            )
        sensor = Sensor(sleeper=sleeper, rail=rail, unit=unit, position_m=values[mp.META_POSITION])
        return _PadChannel(sensor, rate)

    # --- messages -----------------------------------------------------------------------
    def message(
        self, channel_id: int, log_time: int, buf: bytes | bytearray, start: int, end: int
    ) -> None:
        entry = self.channels.get(channel_id)
        if entry is None:
            raise _err(
                ErrorCode.CORRUPT,
                f"a message on channel id {channel_id}, which no earlier Channel record defines",
            )
        entry.messages += 1
        if entry.kind == "pad":
            assert entry.pad is not None
            self._block(entry.topic, entry.pad, log_time, buf[start:end])
        elif entry.kind == "record":
            self._record(entry, buf[start:end])
        elif entry.kind == "detector":
            self._detector(entry.topic, log_time, buf[start:end])

    def _record(self, entry: _Channel, payload: bytes | bytearray) -> None:
        if entry.messages > 1:
            raise _err(ErrorCode.INVALID_RECORD, f"{entry.topic} must hold exactly one message")
        _, model = mp.RECORD_MODELS[entry.topic]
        self.records[entry.topic] = _validate_json(model, payload, entry.topic)

    def _detector(self, topic: str, log_time: int, payload: bytes | bytearray) -> None:
        data = _json_object(payload, f"{topic} message")
        try:
            self.detector.append(DetectorMessage(topic=topic, log_time_ns=log_time, data=data))
        except ValidationError as exc:
            raise _err(ErrorCode.INVALID_RECORD, f"{topic}: {validation_message(exc)}") from exc

    def _block(
        self, topic: str, pad: _PadChannel, log_time: int, payload: bytes | bytearray
    ) -> None:
        where = f"{topic}: block {len(pad.blocks) + 1}"
        data = _json_object(payload, where)
        text = data.get("samples")
        if set(data) != {"samples"} or not isinstance(text, str):
            raise _err(ErrorCode.INVALID_RECORD, f'{where} must be {{"samples": base64}} only')
        try:
            raw = base64.b64decode(text, validate=True)
        except (binascii.Error, ValueError) as exc:
            raise _err(ErrorCode.INVALID_RECORD, f"{where}: samples are not base64") from exc
        if not raw or len(raw) % 4:
            raise _err(
                ErrorCode.INVALID_RECORD,
                f"{where}: {len(raw)} bytes of samples, not a positive multiple of 4 (float32)",
            )
        self._check_time(topic, pad, log_time)
        block = np.frombuffer(raw, dtype="<f4")
        pad.blocks.append(block)
        pad.count += block.size
        if pad.count / pad.rate > self.max_duration_s:
            raise _err(
                ErrorCode.TOO_LONG,
                f"{topic} holds more than {self.max_duration_s:g} s of samples (the limit)",
            )

    @staticmethod
    def _check_time(topic: str, pad: _PadChannel, log_time: int) -> None:
        if pad.first_ns is None:
            pad.first_ns = pad.last_ns = log_time
            return
        where = f"{topic}: block {len(pad.blocks) + 1}"
        if log_time <= pad.last_ns:
            raise _err(
                ErrorCode.BAD_TIMESTAMPS,
                f"{where} has log time {log_time} ns, not after the previous block's "
                f"{pad.last_ns} ns (timestamps must increase)",
            )
        expected = pad.first_ns + pad.count * 1e9 / pad.rate
        off = (log_time - expected) * pad.rate / 1e9
        if abs(off) > 0.5:
            kind = "overlaps the previous block by" if off < 0 else "leaves a gap of"
            raise _err(
                ErrorCode.BAD_TIMESTAMPS,
                f"{where} starts at {(log_time - pad.first_ns) / 1e9:.6f} s and {kind} "
                f"{abs(off):.1f} samples (blocks must be contiguous at {pad.rate:g} Hz)",
            )
        pad.last_ns = log_time

    # --- the pass -----------------------------------------------------------------------
    def finish(self) -> Pass:
        self.require_version("end of the data")
        pads = [c for c in self.channels.values() if c.kind == "pad"]
        if not pads or all(c.pad is None or c.pad.count == 0 for c in pads):
            raise _err(ErrorCode.EMPTY_PASS, "the file has no pad-load samples")
        for topic in (mp.TOPIC_PASS, mp.TOPIC_STATION, mp.TOPIC_PREVIEW):
            channel_id = self.topics.get(topic)
            if channel_id is None or self.channels[channel_id].messages == 0:
                raise _err(ErrorCode.MISSING_CHANNEL, f"the file has no {topic} message")
        channels = [c.pad for c in pads if c.pad is not None]
        self._check_consistent(pads)
        n = channels[0].count
        samples = np.empty((len(channels), n), dtype=np.float32)
        for row, pad in enumerate(channels):
            at = 0
            for block in pad.blocks:
                samples[row, at : at + block.size] = block
                at += block.size
            pad.blocks.clear()
        metadata = self.records[mp.TOPIC_PASS]
        layout = self.records[mp.TOPIC_STATION]
        truth = self.records.get(mp.TOPIC_TRUTH)
        assert isinstance(metadata, PassMetadata) and isinstance(layout, StationLayout)
        assert truth is None or isinstance(truth, GroundTruth)
        assert self.version is not None
        check_register_version(metadata, self.version)
        first = channels[0].first_ns
        assert first is not None
        p = Pass(
            samples=samples,
            sensors=tuple(c.sensor for c in channels),
            sample_rate_hz=channels[0].rate,
            start_time_ns=first,
            metadata=metadata,
            layout=layout,
            truth=truth,
            detector=tuple(self.detector),
        )
        validate_pass(p, max_duration_s=self.max_duration_s)
        return p

    @staticmethod
    def _check_consistent(pads: list[_Channel]) -> None:
        def listing(values: dict[str, Any]) -> str:
            return ", ".join(f"{topic} {value}" for topic, value in values.items())

        counts = {c.topic: c.pad.count for c in pads if c.pad is not None}
        if len(set(counts.values())) > 1:
            raise _err(
                ErrorCode.INCONSISTENT_CHANNELS,
                f"channels differ in sample count: {listing(counts)}",
            )
        rates = {c.topic: c.pad.rate for c in pads if c.pad is not None}
        if len(set(rates.values())) > 1:
            raise _err(
                ErrorCode.INCONSISTENT_CHANNELS,
                f"channels differ in sample rate [Hz]: {listing(rates)}",
            )
        rate = next(iter(rates.values()))
        starts = {c.topic: c.pad.first_ns for c in pads if c.pad is not None}
        values = [s for s in starts.values() if s is not None]
        if (max(values) - min(values)) * rate / 1e9 > 0.5:
            raise _err(
                ErrorCode.INCONSISTENT_CHANNELS,
                f"channels start at different times [ns]: {listing(starts)}",
            )


def _json_object(payload: bytes | bytearray, where: str) -> dict[str, Any]:
    try:
        data = json.loads(payload)
    except (ValueError, UnicodeDecodeError, RecursionError) as exc:
        raise _err(ErrorCode.INVALID_RECORD, f"{where} is not JSON: {exc}") from exc
    if not isinstance(data, dict):
        raise _err(ErrorCode.INVALID_RECORD, f"{where} is not a JSON object")
    return data


def _validate_json(model: type[M], payload: bytes | bytearray, where: str) -> M:
    try:
        return model.model_validate_json(payload)
    except ValidationError as exc:
        raise _err(ErrorCode.INVALID_RECORD, f"{where}: {validation_message(exc)}") from exc


def check_register_version(metadata: PassMetadata, version: int) -> None:
    """Register data in the consist needs profile version 2 (RecordingError otherwise)."""
    field = metadata.register_field
    if field is not None and version < 2:
        raise _err(
            ErrorCode.INVALID_RECORD,
            f"/pass: {field} is register data of profile version 2; the file says version "
            f"{version}",
        )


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
