"""Recorded passes: read, write and validate the MCAP recording format and its JSON form.

The format is specified in docs/recording-format.md (profile ``scalewatch-pass``, version 1).

>>> p = read_pass("pass.mcap")                  # doctest: +SKIP
>>> p.loads()                                   # calibrated loads [N]  # doctest: +SKIP
>>> write_pass(p, "copy.mcap")                  # doctest: +SKIP

Every problem with a recording raises :class:`RecordingError`, whose ``code`` is stable
(:class:`ErrorCode`). Problems of the file system (a missing path) raise ``OSError``.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import IO

from detector.errors import ErrorCode, RecordingError
from detector.mcap_profile import DEFAULT_BLOCK_SAMPLES, PROFILE, VERSION
from detector.mcap_read import read_mcap
from detector.mcap_write import write_mcap
from detector.pass_json import json_schema, pass_from_json, pass_to_json
from detector.passes import DEFAULT_MAX_DURATION_S, UNIT_TO_NEWTON, Pass, validate_pass
from detector.records import (
    ChannelCalibration,
    DetectorMessage,
    GroundTruth,
    PassMetadata,
    Sensor,
    StationLayout,
    Vehicle,
    Wheelset,
    WheelTruth,
)

__all__ = [
    "DEFAULT_MAX_DURATION_S",
    "PROFILE",
    "UNIT_TO_NEWTON",
    "VERSION",
    "ChannelCalibration",
    "DetectorMessage",
    "ErrorCode",
    "GroundTruth",
    "Pass",
    "PassMetadata",
    "RecordingError",
    "Sensor",
    "StationLayout",
    "Vehicle",
    "WheelTruth",
    "Wheelset",
    "json_schema",
    "pass_from_json",
    "pass_to_json",
    "read_pass",
    "validate_pass",
    "write_pass",
]

PathOrStream = str | os.PathLike[str] | IO[bytes]


def read_pass(source: PathOrStream, *, max_duration_s: float = DEFAULT_MAX_DURATION_S) -> Pass:
    """Read and validate a recorded pass from an MCAP file.

    Parameters
    ----------
    source
        A path, or a binary stream positioned at the start of the file (seekable or not: the
        file is read once, front to back, one record at a time).
    max_duration_s
        Longest pass accepted [s]; longer is the error ``too_long``.

    Returns
    -------
    Pass
        The samples as stored, their timing, layout, metadata and optional truth.

    Raises
    ------
    RecordingError
        The file is not a valid recording; ``code`` says why (docs/recording-format.md).
    """
    if isinstance(source, str | os.PathLike):
        with open(source, "rb") as stream:
            return read_mcap(stream, max_duration_s=max_duration_s)
    return read_mcap(source, max_duration_s=max_duration_s)


def write_pass(
    p: Pass,
    target: PathOrStream,
    *,
    block_samples: int = DEFAULT_BLOCK_SAMPLES,
    compression: str = "zstd",
) -> None:
    """Write a pass as an MCAP file of the ``scalewatch-pass`` profile.

    The pass is validated first (RecordingError if it is not valid). A path is written through
    a temporary file in the same folder and renamed into place, so that it is never left
    half-written; a stream is written at its position and flushed, not closed.

    Parameters
    ----------
    p
        The pass.
    target
        A path or a writable binary stream.
    block_samples
        Samples per block message (1000 = 0.1 s at 10 kHz).
    compression
        Chunk compression: ``zstd`` (default), ``lz4`` or ``none``.
    """
    if not isinstance(target, str | os.PathLike):
        write_mcap(p, target, block_samples=block_samples, compression=compression)
        return
    path = Path(target)
    handle, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent or ".")
    try:
        with os.fdopen(handle, "wb") as stream:
            write_mcap(p, stream, block_samples=block_samples, compression=compression)
        os.chmod(tmp_name, 0o644)
        os.replace(tmp_name, path)
    except BaseException:
        Path(tmp_name).unlink(missing_ok=True)
        raise
