"""The one error a recorded pass can fail with: a stable code and a readable message.

Every problem with a recording (an MCAP file or its JSON form) is a :class:`RecordingError`. Its
``code`` is one of :class:`ErrorCode`; the codes are part of the recording contract
(docs/recording-format.md, "Errors"): the API returns them unchanged, so a code is never renamed
or reused for another meaning. The message names the record, channel or field and the reason.
"""

from __future__ import annotations

from enum import StrEnum


class ErrorCode(StrEnum):
    """Stable codes of :class:`RecordingError` (see docs/recording-format.md)."""

    NOT_MCAP = "not_mcap"
    """The bytes do not start with the MCAP magic: this is not an MCAP file."""
    NOT_JSON = "not_json"
    """The JSON form is not a JSON object."""
    TRUNCATED = "truncated"
    """The file ends before its MCAP footer and closing magic (cut short)."""
    CORRUPT = "corrupt"
    """A CRC does not match, a record does not parse, or the MCAP structure is broken."""
    UNKNOWN_PROFILE = "unknown_profile"
    """The MCAP header (or the JSON ``profile``) names another profile than ``scalewatch-pass``."""
    UNKNOWN_VERSION = "unknown_version"
    """The profile version is missing or is not one this reader knows."""
    UNSUPPORTED_ENCODING = "unsupported_encoding"
    """A chunk compression, message encoding or schema encoding the profile does not allow."""
    INVALID_RECORD = "invalid_record"
    """A record or message does not match its schema (the message names the field)."""
    MISSING_CHANNEL = "missing_channel"
    """A required topic is absent or has no message, or a calibrated sensor has no channel."""
    DUPLICATE_CHANNEL = "duplicate_channel"
    """Two channels have the same topic, or two sensors the same sleeper and rail."""
    INCONSISTENT_CHANNELS = "inconsistent_channels"
    """Pad-load channels differ in sample count, sample rate or start time."""
    BAD_TIMESTAMPS = "bad_timestamps"
    """Block timestamps go backwards, overlap, leave a gap, or disagree with the pass start."""
    NON_FINITE = "non_finite"
    """A sample (or a calibration value) is NaN or infinite."""
    UNKNOWN_UNIT = "unknown_unit"
    """A channel's unit is not one of the profile's load units."""
    EMPTY_PASS = "empty_pass"
    """No pad-load channel, or no sample."""
    TOO_LONG = "too_long"
    """The pass lasts longer than the configured limit."""
    LAYOUT_MISMATCH = "layout_mismatch"
    """The station layout and calibration do not agree with the pad-load channels."""
    TOO_MANY_CHANNELS = "too_many_channels"
    """More pad-load channels than a station records (``mcap_profile.MAX_CHANNELS``)."""
    UNCOMPRESSED_TOO_LARGE = "uncompressed_too_large"
    """A chunk, or the chunks of a file together, decompress to more than the reader's cap."""
    INVERTED_LOAD = "inverted_load"
    """The wheels' loads are negative on half the channels or more: the load's sign is
    inverted (the profile's loads are compression positive; a gain of the wrong sign, tension
    positive sensors, or swapped wires)."""


class RecordingError(ValueError):
    """A recorded pass that cannot be read or written, with a stable ``code``.

    Parameters
    ----------
    code
        One of :class:`ErrorCode` (a plain string is accepted if it is one of them).
    message
        What is wrong and where, for a person: names the record, channel or field.
    """

    def __init__(self, code: ErrorCode | str, message: str) -> None:
        self.code = ErrorCode(code)
        self.message = message
        super().__init__(f"{self.code.value}: {message}")

    def __reduce__(self) -> tuple[type[RecordingError], tuple[str, str]]:
        return (type(self), (self.code.value, self.message))


class PassAnalysisError(ValueError):
    """A valid recording that cannot be taken apart (no working sensor, no axle found)."""
