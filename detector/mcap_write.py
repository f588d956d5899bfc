"""Write a :class:`~detector.passes.Pass` as an MCAP file of the ``scalewatch-pass`` profile.

Layout of what we write (docs/recording-format.md): header (profile ``scalewatch-pass``), the
``scalewatch-pass`` metadata record with the version, then zstd chunks holding the schemas and
channels, the ``/pass``, ``/station`` (and ``/truth``, ``/detector/...``) messages at the start
time, and the block and preview messages in time order. The mcap writer adds message indexes,
the summary (statistics, chunk and metadata indexes) and every CRC, the data-section CRC
included.
"""

from __future__ import annotations

import base64
import json
import math
from importlib.metadata import PackageNotFoundError, version
from typing import IO

import numpy as np
from mcap.writer import CompressionType, Writer

from detector import mcap_profile as mp
from detector.errors import ErrorCode, RecordingError
from detector.passes import UNIT_TO_NEWTON, Pass, validate_pass

COMPRESSIONS = {
    "zstd": CompressionType.ZSTD,
    "lz4": CompressionType.LZ4,
    "none": CompressionType.NONE,
}
"""Chunk compressions the writer offers (a reader must accept all three)."""


def _version() -> str:
    try:
        return version("scalewatch")
    except PackageNotFoundError:  # pragma: no cover - running from a bare checkout
        return "unknown"


def _offset_ns(index: int | float, sample_rate_hz: float) -> int:
    """Time of sample ``index`` after the first one [ns], rounded to the nanosecond."""
    return round(index * 1e9 / sample_rate_hz)


def write_mcap(
    p: Pass,
    stream: IO[bytes],
    *,
    block_samples: int = mp.DEFAULT_BLOCK_SAMPLES,
    compression: str = "zstd",
    chunk_size: int = 1 << 20,
    library: str | None = None,
) -> None:
    """Write ``p`` to a binary stream (validated first; nothing is written if it is invalid).

    Parameters
    ----------
    p
        The pass.
    stream
        A writable binary stream; it is flushed, not closed.
    block_samples
        Samples per block message.
    compression
        Chunk compression: ``zstd``, ``lz4`` or ``none``.
    chunk_size
        Chunk size the mcap writer aims at [bytes].
    library
        Writer name recorded in the MCAP header (default ``scalewatch <version>``).
    """
    validate_pass(p, max_duration_s=math.inf)
    if block_samples < 1:
        raise ValueError("block_samples must be at least 1")
    writer = Writer(
        stream,
        chunk_size=chunk_size,
        compression=COMPRESSIONS[compression],
        enable_data_crcs=True,
    )
    writer.start(profile=mp.PROFILE, library=library or f"scalewatch {_version()}")
    # the lowest version that holds the content: readers of version 1 read a pass without
    # register data
    writer.add_metadata(mp.VERSION_RECORD, {"version": str(p.metadata.profile_version)})
    start = p.start_time_ns

    def json_channel(topic: str, schema_name: str, schema: bytes) -> int:
        schema_id = writer.register_schema(schema_name, mp.SCHEMA_ENCODING, schema)
        return writer.register_channel(topic, mp.MESSAGE_ENCODING, schema_id)

    records = [(mp.TOPIC_PASS, p.metadata), (mp.TOPIC_STATION, p.layout)]
    if p.truth is not None:
        records.append((mp.TOPIC_TRUTH, p.truth))
    record_ids = []
    for topic, _ in records:
        name, model = mp.RECORD_MODELS[topic]
        record_ids.append(json_channel(topic, name, mp.record_schema(model, name)))
    block_schema = writer.register_schema(mp.SCHEMA_BLOCK, mp.SCHEMA_ENCODING, mp.block_schema())
    block_ids = [
        writer.register_channel(
            s.topic, mp.MESSAGE_ENCODING, block_schema, mp.channel_metadata(s, p.sample_rate_hz)
        )
        for s in p.sensors
    ]
    preview_id = json_channel(mp.TOPIC_PREVIEW, mp.SCHEMA_PREVIEW, mp.preview_schema(p.sensors))
    detector_ids: dict[str, int] = {}
    if p.detector:
        detector_schema = writer.register_schema(
            mp.SCHEMA_DETECTOR, mp.SCHEMA_ENCODING, mp.detector_schema()
        )
        for message in p.detector:
            if message.topic not in detector_ids:
                detector_ids[message.topic] = writer.register_channel(
                    message.topic, mp.MESSAGE_ENCODING, detector_schema
                )

    for channel_id, (_, record) in zip(record_ids, records, strict=True):
        writer.add_message(channel_id, start, record.model_dump_json().encode(), start)
    for sequence, message in enumerate(p.detector):
        data = json.dumps(message.data, allow_nan=False, separators=(",", ":")).encode()
        channel_id = detector_ids[message.topic]
        writer.add_message(channel_id, message.log_time_ns, data, message.log_time_ns, sequence)
    _write_samples(writer, p, block_ids, preview_id, block_samples)
    writer.finish()
    stream.flush()


def _write_samples(
    writer: Writer, p: Pass, block_ids: list[int], preview_id: int, block_samples: int
) -> None:
    """Block messages of every sensor and preview messages, interleaved in time order."""
    n, rate, start = p.n_samples, p.sample_rate_hz, p.start_time_ns
    samples = np.ascontiguousarray(p.samples, dtype="<f4")
    window = mp.preview_decimation(rate)
    window_starts = np.arange(0, n, window)
    counts = np.diff(np.append(window_starts, n))
    means = np.add.reduceat(samples, window_starts, axis=1, dtype=np.float64) / counts
    scale_kn = np.array([UNIT_TO_NEWTON[u] / 1e3 for u in p.units])
    means_kn = (p.gains[:, None] * means + p.offsets[:, None]) * scale_kn[:, None]
    if not np.isfinite(means_kn).all():
        raise RecordingError(ErrorCode.NON_FINITE, "calibrated loads overflow to infinity")
    preview_rows = means_kn.T.tolist()
    preview_times = start + np.rint((window_starts + (counts - 1) / 2) * (1e9 / rate)).astype(
        np.int64
    )
    template = (
        "{" + ",".join(f'"{mp.preview_key(s.sleeper, s.rail)}":%.3f' for s in p.sensors) + "}"
    )
    next_window = 0
    for sequence, first in enumerate(range(0, n, block_samples)):
        last = min(first + block_samples, n)
        log_time = start + _offset_ns(first, rate)
        for row, channel_id in enumerate(block_ids):
            encoded = base64.b64encode(samples[row, first:last].tobytes())
            data = b'{"samples":"' + encoded + b'"}'
            writer.add_message(channel_id, log_time, data, log_time, sequence)
        while next_window < len(window_starts) and window_starts[next_window] < last:
            t = int(preview_times[next_window])
            data = (template % tuple(preview_rows[next_window])).encode()
            writer.add_message(preview_id, t, data, t, next_window)
            next_window += 1
