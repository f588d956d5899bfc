"""Station health: the state of every pad-load channel in one pass.

Two stages. :func:`screen_channels` runs on the raw samples before anything else: the noise
floor, saturation (clipped samples), and a first guess at dead channels (no response to the
train at all). :func:`classify_channels` runs after the quasi-static fit (:mod:`detector.weigh`),
which gives every channel's response relative to the others and its offset and drift; it sets
the final flags. A flagged channel is left out where it would spoil a result and the analysis
goes on with the rest (docs/detector.md, "Station health").

Flags (:data:`ChannelFlag`): ``dead`` (no significant response to the train), ``saturated``
(clipped samples; those samples are masked), ``noisy`` (noise floor well above the station's
other channels or above an absolute limit), ``drifting`` (offset drifts faster than the limit),
``low_response`` (responds, but much less than its neighbours: a voided or hanging sleeper, a
lost pad, or a wrong gain), ``inverted`` (the wheels' loads are negative: the load's sign is
inverted — a gain of the wrong sign, a tension-positive sensor or swapped wires; not used).
Half the channels or more inverted is not a channel fault but a recording whose sign is wrong:
:func:`check_load_sign` refuses it (``inverted_load``) when the pass is read and before any
analysis, so that an inverted
recording never becomes phantom axles.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from detector.errors import ErrorCode, RecordingError

FloatArray = NDArray[np.float64]

ChannelFlag = Literal["dead", "saturated", "noisy", "drifting", "low_response", "inverted"]
"""What can be wrong with a pad-load channel in one pass."""

SIGN_QUANTILE = 0.001
"""The wheels' excursion of a channel is read at this quantile from each end of its samples."""
SIGN_RATIO = 2.0
"""A channel is inverted when its excursion below the median exceeds this many times the one
above it (compression positive: a wheel's peak is far above the median, the uplift between
bogies a few per cent of it below)."""
SIGN_MIN_EXCURSION_N = 2000.0
"""… and the larger excursion exceeds this [N] (and 30 noise floors): a channel that shows no
train (dead, or no train at all) says nothing of its sign."""

NOISE_FROM_SECOND_DIFFERENCE = 1.0 / (0.6744897501960817 * np.sqrt(6.0))
"""σ of white noise from the median absolute second difference: MAD / 0.6745 / √6."""


@dataclass(frozen=True)
class ChannelHealth:
    """One pad-load channel in one pass.

    Attributes
    ----------
    sleeper, rail
        Where the sensor is (station sleeper number; rail looking towards increasing position).
    flags
        What is wrong with it (:data:`ChannelFlag`); empty for a healthy channel.
    used
        Whether its samples went into the analysis (dead channels are not used).
    noise_n
        Noise floor: σ of the white noise on the channel [N], from the second differences.
    offset_n
        Fitted offset of the calibrated load at the pass start [N].
    drift_n_per_s
        Fitted drift of the offset [N/s].
    relative_response
        Response to the train relative to the median channel (1 for a typical channel, 0 for a
        dead one): the channel's fitted influence-line gain.
    saturated_fraction
        Fraction of samples at the channel's clipping level.
    message
        One line that says what was found, for people.
    """

    sleeper: int
    rail: str
    flags: tuple[ChannelFlag, ...]
    used: bool
    noise_n: float
    offset_n: float
    drift_n_per_s: float
    relative_response: float
    saturated_fraction: float
    message: str

    @property
    def ok(self) -> bool:
        """True when nothing is wrong with the channel."""
        return not self.flags


@dataclass(frozen=True)
class Screening:
    """What :func:`screen_channels` finds before the fit (internal)."""

    noise_n: FloatArray  # (n_channels,)
    saturated: NDArray[np.bool_]  # (n_channels, n_samples): masked samples
    saturated_fraction: FloatArray
    responsive: NDArray[np.bool_]  # (n_channels,): fit for the axle timing
    span_n: FloatArray  # robust range of the slow signal [N]
    inverted: NDArray[np.bool_]  # (n_channels,): the load's sign is inverted


def noise_floor(loads: FloatArray) -> FloatArray:
    """σ of the white noise on each channel [N], from the median absolute second difference.

    The second difference of the quasi-static load at a 10 kHz rate is a few newtons even at
    200 km/h; the median ignores impacts. It is the sensor's own noise plus any broadband track
    response, the floor impacts are detected against (:mod:`detector.impacts`).
    """
    d2 = np.diff(loads, n=2, axis=1)
    return np.asarray(np.median(np.abs(d2), axis=1) * NOISE_FROM_SECOND_DIFFERENCE)


def load_excursions(
    samples: NDArray[np.float32],
    gains: FloatArray,
    offsets: FloatArray,
    unit_n: FloatArray,
    sample_rate_hz: float,
) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
    """Excursion of each channel's calibrated load above and below its median [N], and whether
    the channel shows a train at all.

    Read on the load averaged over about 1 ms (no more than 200 000 values a channel: a
    wheel's passage lasts tens of milliseconds, and the check holds no full-rate copy of the
    pass): the 99.9 % quantile minus the median, the median minus the 0.1 % quantile. A
    channel shows the train when the larger exceeds ``SIGN_MIN_EXCURSION_N`` and 30 times its
    noise (estimated from the averaged load's second differences).
    """
    n_ch, n = samples.shape
    above, below = np.zeros(n_ch), np.zeros(n_ch)
    showing = np.zeros(n_ch, dtype=bool)
    d = max(1, round(sample_rate_hz / 1000.0), -(-n // 200_000))
    m = n // d
    if m < 3:
        return above, below, showing
    for i in range(n_ch):
        mean = samples[i, : m * d].reshape(m, d).mean(axis=1, dtype=np.float64)
        row = (float(gains[i]) * mean + float(offsets[i])) * float(unit_n[i])
        lo, med, hi = np.quantile(row, [SIGN_QUANTILE, 0.5, 1.0 - SIGN_QUANTILE])
        above[i], below[i] = hi - med, med - lo
        noise = float(np.median(np.abs(np.diff(row, n=2)))) * NOISE_FROM_SECOND_DIFFERENCE
        floor = max(SIGN_MIN_EXCURSION_N, 30.0 * noise * np.sqrt(d))
        showing[i] = max(above[i], below[i]) > floor
    return above, below, showing


def check_load_sign(
    samples: NDArray[np.float32],
    gains: FloatArray,
    offsets: FloatArray,
    unit_n: FloatArray,
    sample_rate_hz: float,
    topics: list[str],
) -> NDArray[np.bool_]:
    """The channels whose wheels' loads are negative: the load's sign is inverted.

    Compression is positive (docs/recording-format.md): a passing wheel raises a channel's load
    far above its median (the peak, about a third of the wheel load) and lowers it only a few
    per cent of that below (the rail's uplift between bogies). A channel that shows the train is
    inverted when its excursion below the median exceeds ``SIGN_RATIO`` times the one above
    (:func:`load_excursions`). Inverted channels that are half or more of those that show the
    train are not sensor faults but a recording of the wrong sign: RecordingError
    ``inverted_load``, naming them. ``topics`` name the channels in that message.
    """
    above, below, showing = load_excursions(samples, gains, offsets, unit_n, sample_rate_hz)
    inverted = showing & (below > SIGN_RATIO * above)
    n_inv, n_show = int(inverted.sum()), int(showing.sum())
    if n_inv and 2 * n_inv >= n_show:
        names = [t for t, bad in zip(topics, inverted, strict=True) if bad]
        listed = ", ".join(names[:8]) + (f" and {len(names) - 8} more" if len(names) > 8 else "")
        raise RecordingError(
            ErrorCode.INVERTED_LOAD,
            f"the wheels' loads are negative on {n_inv} of the {n_show} channels that show the "
            f"train ({listed}): the load's sign is inverted. Loads are compression positive "
            "(docs/recording-format.md); check the sign of the calibration gain, whether the "
            "sensors read tension positive, or swapped wires",
        )
    return np.asarray(inverted)


def saturation_mask(samples: NDArray[np.float32], min_run: int = 4) -> NDArray[np.bool_]:
    """Samples at a channel's clipping level: the channel's extreme stored value, held.

    A clipping sensor holds its limit for consecutive samples; noise makes that practically
    impossible at a true extreme (even with coarsely quantised samples). A channel is clipped at
    its maximum (minimum) when the extreme value is held for ``min_run`` consecutive samples
    somewhere; every sample at that value is then masked, widened by one sample on each side.
    """
    out = np.zeros(samples.shape, dtype=bool)
    kernel = np.ones(min_run, dtype=int)
    for i, row in enumerate(samples):
        for level in (row.max(), row.min()):
            hit = row == level
            if int(hit.sum()) < min_run:
                continue
            if np.convolve(hit.astype(int), kernel, mode="valid").max() >= min_run:
                out[i] |= hit
    out[:, 1:] |= out[:, :-1].copy()
    out[:, :-1] |= out[:, 1:].copy()
    return out


def screen_channels(
    loads: FloatArray,
    samples: NDArray[np.float32],
    dead_span_ratio: float,
    inverted: NDArray[np.bool_] | None = None,
) -> Screening:
    """Noise floor, saturation and the channels fit to time the axles.

    A channel whose robust range (99.5th minus 0.5th percentile) is below ``dead_span_ratio``
    times the median range does not show the axles clearly enough to time them; it is not
    declared dead here (that needs the fit, :func:`classify_channels`). ``inverted`` channels
    (:func:`check_load_sign`; none when not given) do not time the axles either.
    """
    if inverted is None:
        inverted = np.zeros(loads.shape[0], dtype=bool)
    noise = noise_floor(loads)
    sat = saturation_mask(samples)
    frac = sat.mean(axis=1)
    hi = np.percentile(loads, 99.5, axis=1)
    lo = np.percentile(loads, 0.5, axis=1)
    span = hi - lo
    med = float(np.median(span))
    responsive = (span > dead_span_ratio * med) & (span > 20.0 * noise) & (frac < 0.2)
    responsive &= ~inverted
    return Screening(noise, sat, frac, responsive, span, inverted)


def classify_channels(
    sleepers: list[int],
    rails: list[str],
    screening: Screening,
    gain: FloatArray,
    gain_error: FloatArray,
    offset_n: FloatArray,
    drift_n_per_s: FloatArray,
    *,
    noisy_factor: float,
    noisy_limit_n: float,
    drift_limit_n_per_s: float,
    low_response: float,
    drift_error_n_per_s: FloatArray | None = None,
    drift_sigma: float = 4.0,
) -> tuple[ChannelHealth, ...]:
    """Final flags of every channel from the screening and the quasi-static fit.

    ``gain`` is the channel's fitted response relative to the median channel and
    ``gain_error`` its standard error; a channel is ``dead`` when its response is below five
    standard errors or below 2 %, ``low_response`` below ``low_response``. A channel is
    ``drifting`` when its drift exceeds ``drift_limit_n_per_s`` and, where
    ``drift_error_n_per_s`` is given, ``drift_sigma`` standard errors (a drift read from a
    few quiet samples is not enough to flag).
    """
    drift_err = np.zeros(len(sleepers)) if drift_error_n_per_s is None else drift_error_n_per_s
    noise = screening.noise_n
    ref_noise = float(np.median(noise))
    out = []
    for i, (sleeper, rail) in enumerate(zip(sleepers, rails, strict=True)):
        flags: list[ChannelFlag] = []
        notes: list[str] = []
        g = float(gain[i])
        if screening.inverted[i]:
            flags.append("inverted")
            notes.append(
                "the wheels' loads are negative: the load's sign is inverted (gain of the wrong "
                "sign, tension-positive sensor or swapped wires); not used"
            )
        elif not (abs(g) > 5.0 * float(gain_error[i]) and g > 0.02):
            flags.append("dead")
            notes.append(f"no response to the train (relative response {g:.3f})")
        elif g < low_response:
            flags.append("low_response")
            notes.append(
                f"responds at {100 * g:.0f} % of a typical channel (voided sleeper, lost pad "
                "or wrong gain)"
            )
        if screening.saturated_fraction[i] > 0:
            flags.append("saturated")
            notes.append(
                f"clipped: {100 * screening.saturated_fraction[i]:.2f} % of samples (masked)"
            )
        if noise[i] > noisy_factor * ref_noise or noise[i] > noisy_limit_n:
            flags.append("noisy")
            notes.append(f"noise {noise[i] / 1e3:.2f} kN (station median {ref_noise / 1e3:.2f} kN)")
        if abs(drift_n_per_s[i]) > max(drift_limit_n_per_s, drift_sigma * drift_err[i]):
            flags.append("drifting")
            notes.append(f"offset drifts {drift_n_per_s[i] / 1e3:+.2f} kN/s")
        message = "; ".join(notes) if notes else "ok"
        out.append(
            ChannelHealth(
                sleeper=sleeper,
                rail=rail,
                flags=tuple(flags),
                used=not {"dead", "inverted"} & set(flags),
                noise_n=float(noise[i]),
                offset_n=float(offset_n[i]),
                drift_n_per_s=float(drift_n_per_s[i]),
                relative_response=g,
                saturated_fraction=float(screening.saturated_fraction[i]),
                message=message,
            )
        )
    return tuple(out)
