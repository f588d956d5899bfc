"""The ``scalewatch-pass`` MCAP profile: names, topics, channel metadata and JSON schemas.

Everything a writer and a reader must agree on lives here; docs/recording-format.md is the
specification for people. Every message is JSON (message encoding ``json``) with a JSON Schema
(schema encoding ``jsonschema``), following Foxglove's rules, so the whole file opens in
Foxglove; the samples travel as base64 little-endian float32 in block messages.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Sequence
from typing import Any

from pydantic import BaseModel

from detector.records import GroundTruth, PassMetadata, Rail, Sensor, StationLayout

PROFILE = "scalewatch-pass"
"""Value of the MCAP header's ``profile`` field."""
VERSION = 2
"""Newest profile version this code reads and writes. Version 2 adds the vehicle register's
data to the consist (``nominal_load_kn``, ``wheel_radius_m``, ``wheelsets``); a pass without
them is written as version 1 (:attr:`~detector.records.PassMetadata.profile_version`)."""
SUPPORTED_VERSIONS = frozenset({1, VERSION})
VERSION_RECORD = "scalewatch-pass"
"""Name of the MCAP metadata record that holds ``version`` (before any chunk or message)."""

TOPIC_PASS = "/pass"
TOPIC_STATION = "/station"
TOPIC_TRUTH = "/truth"
TOPIC_PREVIEW = "/preview/pad_load"
PAD_LOAD_PREFIX = "/pad_load/"
DETECTOR_PREFIX = "/detector/"
PAD_LOAD_TOPIC = re.compile(r"^/pad_load/([1-9][0-9]{0,5})/(left|right)$")

MESSAGE_ENCODING = "json"
SCHEMA_ENCODING = "jsonschema"

SCHEMA_PASS = "scalewatch.PassMetadata"
SCHEMA_STATION = "scalewatch.StationLayout"
SCHEMA_TRUTH = "scalewatch.GroundTruth"
SCHEMA_BLOCK = "scalewatch.PadLoadBlock"
SCHEMA_PREVIEW = "scalewatch.PadLoadPreview"
SCHEMA_DETECTOR = "scalewatch.DetectorResult"

META_UNIT = "unit"
META_SAMPLE_RATE = "sample_rate_hz"
META_POSITION = "position_m"
DEFAULT_UNIT = "kN"

PREVIEW_RATE_HZ = 1000.0
"""Nominal rate of the preview channel [Hz]."""
DEFAULT_BLOCK_SAMPLES = 1000
"""Samples per block message that our writer uses."""

# --- plausibility limits: what a wayside station records (docs/recording-format.md, "Limits")

MAX_CHANNELS = 256
"""Most pad-load channels in one pass (128 instrumented sleepers on both rails); more is the
error ``too_many_channels``."""
MIN_SAMPLE_RATE_HZ = 100.0
"""Lowest sample rate accepted [Hz]; below it is ``invalid_record``."""
MAX_SAMPLE_RATE_HZ = 100_000.0
"""Highest sample rate accepted [Hz]; above it is ``invalid_record``."""
MAX_DURATION_S = 3600.0
"""Longest pass the profile allows whatever the configured limit [s]; longer is ``too_long``."""

SAMPLE_BYTES = 128
"""Uncompressed bytes one sample of one channel may take in a file, everything included [bytes]:
its base64 (5.3 bytes), the framing of its block message (45 bytes for a block of one sample)
and its share of the preview (about 51 bytes per value at rates up to 1.5 kHz)."""
RECORD_BYTES = 16 << 20
"""Uncompressed bytes a file may hold besides its samples [bytes]: schemas, channels, /pass,
/station, /truth, /detector/... and topics of other names."""
MAX_CHUNK_BYTES = 64 << 20
"""Largest chunk, uncompressed, the reader accepts [bytes] (64 times the 1 MiB chunks the mcap
writers make by default); a larger one is ``uncompressed_too_large``, refused before it is
decompressed."""


def uncompressed_budget(sample_rates_hz: Sequence[float], max_duration_s: float) -> int:
    """Uncompressed bytes the chunks of a file may hold in all [bytes].

    ``RECORD_BYTES`` plus ``SAMPLE_BYTES`` for every sample the pad-load channels declared so
    far (at ``sample_rates_hz``) may hold in ``max_duration_s`` [s] (at most ``MAX_DURATION_S``).
    More is ``uncompressed_too_large``: the reader stops there.
    """
    duration = min(max_duration_s, MAX_DURATION_S)
    samples = sum(math.ceil(min(rate, MAX_SAMPLE_RATE_HZ) * duration) for rate in sample_rates_hz)
    return RECORD_BYTES + samples * SAMPLE_BYTES


RECORD_MODELS: dict[str, tuple[str, type[BaseModel]]] = {
    TOPIC_PASS: (SCHEMA_PASS, PassMetadata),
    TOPIC_STATION: (SCHEMA_STATION, StationLayout),
    TOPIC_TRUTH: (SCHEMA_TRUTH, GroundTruth),
}
"""Topics that hold exactly one JSON record, with their schema name and model."""


def pad_load_topic(sleeper: int, rail: str) -> str:
    """Topic of the samples of one sensor: ``/pad_load/<sleeper>/<rail>``."""
    return f"{PAD_LOAD_PREFIX}{sleeper}/{rail}"


def parse_pad_load_topic(topic: str) -> tuple[int, Rail] | None:
    """Sleeper number and rail of a pad-load topic, or None if it is not one."""
    match = PAD_LOAD_TOPIC.match(topic)
    if match is None:
        return None
    rail: Rail = "left" if match.group(2) == "left" else "right"
    return int(match.group(1)), rail


def channel_metadata(sensor: Sensor, sample_rate_hz: float) -> dict[str, str]:
    """MCAP channel metadata of a pad-load channel (all values are strings)."""
    return {
        META_UNIT: sensor.unit,
        META_SAMPLE_RATE: repr(float(sample_rate_hz)),
        META_POSITION: repr(float(sensor.position_m)),
    }


def preview_key(sleeper: int, rail: str) -> str:
    """Field of a sensor in a preview message, e.g. ``sleeper_3_left_kn``."""
    return f"sleeper_{sleeper}_{rail}_kn"


def preview_decimation(sample_rate_hz: float) -> int:
    """Samples averaged into one preview value, for a preview at about 1 kHz."""
    return max(1, round(sample_rate_hz / PREVIEW_RATE_HZ))


def _dump(schema: dict[str, Any]) -> bytes:
    return json.dumps(schema, ensure_ascii=False, separators=(",", ":")).encode()


def record_schema(model: type[BaseModel], title: str) -> bytes:
    """JSON Schema of a record topic, generated from its pydantic model."""
    schema = model.model_json_schema()
    schema["title"] = title
    return _dump(schema)


def block_schema() -> bytes:
    """JSON Schema of a pad-load block message."""
    return _dump(
        {
            "title": SCHEMA_BLOCK,
            "description": (
                "consecutive samples of one sensor; the message log time is the time of the "
                "first sample, the channel metadata give unit, sample_rate_hz and position_m"
            ),
            "type": "object",
            "properties": {
                "samples": {
                    "type": "string",
                    "contentEncoding": "base64",
                    "description": "samples as stored: little-endian IEEE 754 float32, base64",
                }
            },
            "required": ["samples"],
            "additionalProperties": False,
        }
    )


def preview_schema(sensors: Sequence[Sensor]) -> bytes:
    """JSON Schema of the preview message: one calibrated load in kN per sensor."""
    properties = {
        preview_key(s.sleeper, s.rail): {
            "type": "number",
            "description": f"mean calibrated load of {s.topic} over the preview interval [kN]",
        }
        for s in sensors
    }
    return _dump(
        {
            "title": SCHEMA_PREVIEW,
            "description": "decimated calibrated pad loads at about 1 kHz, for plotting",
            "type": "object",
            "properties": properties,
            "required": list(properties),
        }
    )


def detector_schema() -> bytes:
    """JSON Schema of a ``/detector/...`` message: any JSON object."""
    return _dump(
        {
            "title": SCHEMA_DETECTOR,
            "description": "a result written back by an analysis tool",
            "type": "object",
        }
    )
