"""A recorded pass: the samples as stored, their timing, the station layout and the metadata.

A :class:`Pass` keeps the samples exactly as recorded (float32, sensor × sample, each sensor in
its own unit with its own gain and offset) and gives calibrated loads in newtons on demand
(:meth:`Pass.loads`). :func:`validate_pass` checks everything a pass must satisfy whatever its
source (MCAP file, JSON form or code) and raises :class:`~detector.errors.RecordingError`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import UTC, datetime

import numpy as np
from numpy.typing import NDArray

from detector import mcap_profile as mp
from detector.errors import ErrorCode, RecordingError
from detector.health import check_load_sign
from detector.records import (
    ChannelCalibration,
    DetectorMessage,
    GroundTruth,
    PassMetadata,
    Sensor,
    StationLayout,
)

UNIT_TO_NEWTON: dict[str, float] = {
    "N": 1.0,
    "kN": 1e3,
    "MN": 1e6,
    "lbf": 4.4482216152605,
}
"""Load units a channel may be in, and their size in newtons."""

DEFAULT_MAX_DURATION_S = 900.0
"""Longest pass accepted unless the caller says otherwise [s] (a 2.5 km freight at 10 km/h)."""

POSITION_TOLERANCE = 0.25
"""Allowed deviation of a sensor position from the layout, as a fraction of the spacing."""


def ns_from_datetime(value: datetime) -> int:
    """Nanoseconds since the Unix epoch of an aware datetime (microsecond resolution)."""
    delta = value.astimezone(UTC) - datetime(1970, 1, 1, tzinfo=UTC)
    return (delta.days * 86_400 + delta.seconds) * 1_000_000_000 + delta.microseconds * 1_000


def datetime_from_ns(ns: int) -> datetime:
    """The UTC datetime of nanoseconds since the Unix epoch (truncated to microseconds)."""
    seconds, rest = divmod(ns, 1_000_000_000)
    return datetime.fromtimestamp(seconds, tz=UTC).replace(microsecond=rest // 1_000)


@dataclass(frozen=True, eq=False)
class Pass:
    """One train over the instrumented zone, as recorded.

    Attributes
    ----------
    samples
        Stored samples, float32, shape (n_sensors, n_samples), row i for ``sensors[i]``.
    sensors
        The pad-load sensors (sleeper, rail, unit, track position).
    sample_rate_hz
        Sample rate shared by all sensors [Hz].
    start_time_ns
        Time of the first sample, nanoseconds since the Unix epoch (UTC).
    metadata
        Station id, direction, start time, train and consist.
    layout
        Sleeper spacing, instrumented sleepers and the calibration of every sensor.
    truth
        Ground truth of a synthetic pass, else None.
    detector
        Results written back by analysis tools (``/detector/...`` messages).
    """

    samples: NDArray[np.float32]
    sensors: tuple[Sensor, ...]
    sample_rate_hz: float
    start_time_ns: int
    metadata: PassMetadata
    layout: StationLayout
    truth: GroundTruth | None = None
    detector: tuple[DetectorMessage, ...] = ()

    @classmethod
    def from_loads(
        cls,
        loads_n: NDArray[np.floating],
        sensors: Sequence[Sensor],
        sample_rate_hz: float,
        metadata: PassMetadata,
        sleeper_spacing_m: float,
        *,
        start_time_ns: int | None = None,
        truth: GroundTruth | None = None,
        gains: Sequence[float] | NDArray[np.floating] | None = None,
        offsets: Sequence[float] | NDArray[np.floating] | None = None,
    ) -> Pass:
        """A pass from calibrated loads in newtons.

        The samples are stored in each sensor's unit as the station would have recorded them
        under the calibration ``load [unit] = gain × stored + offset`` of each sensor:
        ``stored = (load / unit − offset) / gain``, and ``/station`` carries the gains and
        offsets, so that :meth:`loads` gives ``loads_n`` back (to float32 precision).
        ``gains`` (non-zero) and ``offsets`` (in the channel unit) hold one value per sensor;
        they default to 1 and 0 (calibrated samples stored). ``start_time_ns`` defaults to
        ``metadata.start_time``; the instrumented sleepers are those of the sensors.

        Raises
        ------
        ValueError
            A gain or offset list whose length is not the number of sensors, a zero or
            non-finite gain, a non-finite offset.
        """
        sensors = tuple(sensors)
        n = len(sensors)
        gain = _per_sensor("gains", gains, 1.0, n)
        offset = _per_sensor("offsets", offsets, 0.0, n)
        if np.any(gain == 0):
            raise ValueError(f"gains: sensor {int(np.argmin(np.abs(gain)))} has gain 0")
        scale = np.array([UNIT_TO_NEWTON.get(s.unit, math.nan) for s in sensors])
        calibrated = np.asarray(loads_n, dtype=np.float64) / scale[:, None]
        samples = ((calibrated - offset[:, None]) / gain[:, None]).astype(np.float32)
        layout = StationLayout(
            sleeper_spacing_m=sleeper_spacing_m,
            sleepers=tuple(sorted({s.sleeper for s in sensors})),
            calibration=tuple(
                ChannelCalibration(
                    sleeper=s.sleeper, rail=s.rail, gain=float(gain[i]), offset=float(offset[i])
                )
                for i, s in enumerate(sensors)
            ),
        )
        start = ns_from_datetime(metadata.start_time) if start_time_ns is None else start_time_ns
        return cls(samples, sensors, float(sample_rate_hz), start, metadata, layout, truth)

    @property
    def n_sensors(self) -> int:
        """Number of sensors (rows of ``samples``)."""
        return len(self.sensors)

    @property
    def n_samples(self) -> int:
        """Number of samples per sensor."""
        return int(self.samples.shape[1]) if self.samples.ndim == 2 else 0

    @property
    def duration_s(self) -> float:
        """Recorded duration, n_samples / sample rate [s]."""
        return self.n_samples / self.sample_rate_hz

    @property
    def time_s(self) -> NDArray[np.float64]:
        """Time of each sample since the first one [s]."""
        return np.arange(self.n_samples) / self.sample_rate_hz

    @property
    def timestamps_ns(self) -> NDArray[np.int64]:
        """Time of each sample, nanoseconds since the Unix epoch (UTC)."""
        offsets = np.rint(np.arange(self.n_samples) * (1e9 / self.sample_rate_hz))
        return self.start_time_ns + offsets.astype(np.int64)

    @property
    def units(self) -> tuple[str, ...]:
        """Unit of each sensor's calibrated load."""
        return tuple(s.unit for s in self.sensors)

    @property
    def gains(self) -> NDArray[np.float64]:
        """Gain of each sensor (stored sample → channel unit)."""
        return np.array([self._calibration(s).gain for s in self.sensors])

    @property
    def offsets(self) -> NDArray[np.float64]:
        """Offset of each sensor, in its unit."""
        return np.array([self._calibration(s).offset for s in self.sensors])

    def loads(self) -> NDArray[np.float64]:
        """Calibrated loads [N], shape (n_sensors, n_samples): (gain × stored + offset) × unit."""
        scale = np.array([UNIT_TO_NEWTON[u] for u in self.units])
        return (self.gains[:, None] * self.samples + self.offsets[:, None]) * scale[:, None]

    def inverted_channels(self) -> NDArray[np.bool_]:
        """The sensors whose loads are inverted (negative under the wheels), one flag per
        sensor; RecordingError ``inverted_load`` when they are half or more of the sensors
        that show the train (:func:`detector.health.check_load_sign`)."""
        scale = np.array([UNIT_TO_NEWTON[u] for u in self.units])
        topics = [s.topic for s in self.sensors]
        return check_load_sign(
            self.samples, self.gains, self.offsets, scale, self.sample_rate_hz, topics
        )

    def sensor_index(self, sleeper: int, rail: str) -> int:
        """Row of ``samples`` that holds the sensor at ``sleeper`` on ``rail``."""
        for i, sensor in enumerate(self.sensors):
            if sensor.sleeper == sleeper and sensor.rail == rail:
                return i
        raise KeyError(f"no sensor at sleeper {sleeper} {rail}")

    def _calibration(self, sensor: Sensor) -> ChannelCalibration:
        entry = self.layout.calibration_of(sensor.sleeper, sensor.rail)
        if entry is None:
            raise RecordingError(
                ErrorCode.LAYOUT_MISMATCH, f"/station has no calibration for {sensor.topic}"
            )
        return entry


def _per_sensor(
    name: str, values: Sequence[float] | NDArray[np.floating] | None, default: float, n: int
) -> NDArray[np.float64]:
    """One calibration value per sensor (``default`` for all when None); finite."""
    if values is None:
        return np.full(n, default)
    out = np.asarray(values, dtype=np.float64).reshape(-1)
    if out.size != n:
        raise ValueError(f"{name}: {out.size} values for {n} sensors")
    if not np.all(np.isfinite(out)):
        raise ValueError(f"{name}: sensor {int(np.argmin(np.isfinite(out)))} is not finite")
    return out


def _fail(code: ErrorCode, message: str) -> RecordingError:
    return RecordingError(code, message)


def validate_pass(p: Pass, *, max_duration_s: float = DEFAULT_MAX_DURATION_S) -> None:
    """Check that ``p`` is a pass the profile allows; raise RecordingError otherwise.

    Checks, in order: not empty; array shape and type; sample rate; no duplicate sensor; known
    units; duration within ``max_duration_s`` [s]; finite samples; layout and calibration agree
    with the sensors; the metadata start time agrees with the first sample's time; the loads
    are compression positive (not inverted on half the channels or more:
    :func:`detector.health.check_load_sign`).
    """
    if not p.sensors or p.samples.size == 0:
        raise _fail(ErrorCode.EMPTY_PASS, "the pass has no pad-load channel or no sample")
    if p.samples.dtype != np.float32 or p.samples.ndim != 2:
        raise _fail(ErrorCode.INVALID_RECORD, "samples must be a float32 array (sensor × sample)")
    if p.samples.shape[0] != len(p.sensors):
        raise _fail(
            ErrorCode.INVALID_RECORD,
            f"samples has {p.samples.shape[0]} rows for {len(p.sensors)} sensors",
        )
    if not (math.isfinite(p.sample_rate_hz) and p.sample_rate_hz > 0):
        raise _fail(ErrorCode.INVALID_RECORD, f"sample rate {p.sample_rate_hz} Hz is not positive")
    _check_plausible(p)
    if not 0 <= p.start_time_ns < 2**64:
        raise _fail(ErrorCode.BAD_TIMESTAMPS, f"start time {p.start_time_ns} ns is out of range")
    _check_sensors(p.sensors)
    limit = min(max_duration_s, mp.MAX_DURATION_S)
    if p.duration_s > limit:
        raise _fail(
            ErrorCode.TOO_LONG,
            f"the pass lasts {p.duration_s:.1f} s, longer than the limit of {limit:g} s",
        )
    _check_finite(p)
    _check_layout(p.sensors, p.layout)
    _check_start_time(p)
    p.inverted_channels()


def _check_plausible(p: Pass) -> None:
    """Channel count and sample rate within what a station records (the profile's limits,
    :mod:`detector.mcap_profile`)."""
    if len(p.sensors) > mp.MAX_CHANNELS:
        raise _fail(
            ErrorCode.TOO_MANY_CHANNELS,
            f"{len(p.sensors)} pad-load channels, more than the limit of {mp.MAX_CHANNELS}",
        )
    if not mp.MIN_SAMPLE_RATE_HZ <= p.sample_rate_hz <= mp.MAX_SAMPLE_RATE_HZ:
        raise _fail(
            ErrorCode.INVALID_RECORD,
            f"sample_rate_hz: {p.sample_rate_hz:g} Hz is outside what a station records "
            f"({mp.MIN_SAMPLE_RATE_HZ:g} to {mp.MAX_SAMPLE_RATE_HZ:g} Hz)",
        )


def _check_sensors(sensors: Sequence[Sensor]) -> None:
    seen: set[tuple[int, str]] = set()
    for sensor in sensors:
        key = (sensor.sleeper, sensor.rail)
        if key in seen:
            raise _fail(ErrorCode.DUPLICATE_CHANNEL, f"two channels for {sensor.topic}")
        seen.add(key)
        if sensor.unit not in UNIT_TO_NEWTON:
            raise _fail(
                ErrorCode.UNKNOWN_UNIT,
                f"{sensor.topic}: unit {sensor.unit!r} is not one of {', '.join(UNIT_TO_NEWTON)}",
            )


def _check_finite(p: Pass) -> None:
    finite = np.isfinite(p.samples)
    if finite.all():
        return
    row, col = (int(i[0]) for i in np.nonzero(~finite))
    value = float(p.samples[row, col])
    count = int(finite.size - np.count_nonzero(finite))
    raise _fail(
        ErrorCode.NON_FINITE,
        f"{p.sensors[row].topic}: sample {col} (t = {col / p.sample_rate_hz:.6f} s) is {value}; "
        f"{count} non-finite samples in all",
    )


def _check_layout(sensors: Sequence[Sensor], layout: StationLayout) -> None:
    topics = {(s.sleeper, s.rail): s.topic for s in sensors}
    for sensor in sensors:
        if sensor.sleeper not in layout.sleepers:
            raise _fail(
                ErrorCode.LAYOUT_MISMATCH,
                f"{sensor.topic}: sleeper {sensor.sleeper} is not an instrumented sleeper of "
                f"/station ({', '.join(map(str, layout.sleepers))})",
            )
        if layout.calibration_of(sensor.sleeper, sensor.rail) is None:
            raise _fail(
                ErrorCode.LAYOUT_MISMATCH, f"/station has no calibration for {sensor.topic}"
            )
    for entry in layout.calibration:
        if (entry.sleeper, entry.rail) not in topics:
            raise _fail(
                ErrorCode.MISSING_CHANNEL,
                f"/station calibrates sleeper {entry.sleeper} {entry.rail} but there is no "
                f"channel /pad_load/{entry.sleeper}/{entry.rail}",
            )
    reference = min(sensors, key=lambda s: s.sleeper)
    spacing = layout.sleeper_spacing_m
    for sensor in sensors:
        expected = reference.position_m + (sensor.sleeper - reference.sleeper) * spacing
        if not abs(sensor.position_m - expected) <= POSITION_TOLERANCE * spacing:
            raise _fail(
                ErrorCode.LAYOUT_MISMATCH,
                f"{sensor.topic}: position {sensor.position_m:g} m disagrees with the layout "
                f"(sleeper {reference.sleeper} at {reference.position_m:g} m and a spacing of "
                f"{spacing:g} m put sleeper {sensor.sleeper} at {expected:g} m)",
            )


def _check_start_time(p: Pass) -> None:
    stated = ns_from_datetime(p.metadata.start_time)
    tolerance = 1e9 / p.sample_rate_hz + 1_000
    if abs(stated - p.start_time_ns) > tolerance:
        raise _fail(
            ErrorCode.BAD_TIMESTAMPS,
            f"/pass start_time {p.metadata.start_time.isoformat()} is "
            f"{(stated - p.start_time_ns) / 1e9:+.6f} s from the first sample's time "
            f"({datetime_from_ns(p.start_time_ns).isoformat()})",
        )
