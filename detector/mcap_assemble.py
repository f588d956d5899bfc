"""MCAP reading: what the records say, assembled into a :class:`~detector.passes.Pass`.

:class:`_Assembler` takes the records one by one (the profile version, schemas, channels, the
JSON records, the pad-load blocks and the detector messages), checks each against the
``scalewatch-pass`` profile (detector.mcap_profile) and its limits (channels, uncompressed
bytes, duration, contiguous timestamps), and builds the validated pass at the end. Used by
:mod:`detector.mcap_read`, which re-exports :func:`validation_message` and
:func:`check_register_version`.
"""

from __future__ import annotations

import base64
import binascii
import json
import math
from dataclasses import dataclass, field
from typing import Any, TypeVar

import numpy as np
from mcap.records import Channel, Metadata, Schema
from numpy.typing import NDArray
from pydantic import BaseModel, ValidationError

from detector import mcap_profile as mp
from detector.errors import ErrorCode
from detector.mcap_bounded import _err, _parse
from detector.passes import UNIT_TO_NEWTON, Pass, validate_pass
from detector.records import (
    DetectorMessage,
    GroundTruth,
    PassMetadata,
    Sensor,
    StationLayout,
)

M = TypeVar("M", bound=BaseModel)
R = TypeVar("R")


def validation_message(exc: ValidationError, limit: int = 3) -> str:
    """The first errors of a pydantic ValidationError as ``field.path: reason; …``."""
    parts = []
    for error in exc.errors()[:limit]:
        where = ".".join(str(item) for item in error["loc"]) or "(record)"
        parts.append(f"{where}: {error['msg']}")
    more = len(exc.errors()) - limit
    return "; ".join(parts) + (f"; and {more} more" if more > 0 else "")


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
