"""Axles: find every axle of the train in the pad loads, time it, and name its wheels.

Finding (:func:`find_axles`):

1. A first speed from the cross-correlation of the two working sensors farthest apart on each
   rail (the lag that best aligns the whole train).
2. *Delay and sum*: every working sensor's slow load, shifted by its distance to the zone centre
   over the speed, averaged over both rails. An axle over the centre is a peak of this virtual
   centre sensor, with the noise and any one sensor's faults averaged out. Peaks of prominence
   above ``min_prominence_n``, height above four times that (the bump between the negative
   lobes of two far-apart bogies is no axle) and at least ``min_axle_spacing_m`` apart are
   axles. The height is measured from each sensor's *unloaded* level: the caller's baseline (a
   low percentile of the load) is corrected, once the first travel is known, to the median of
   the sensor's quiet samples (no axle within ``quiet_reach_m``; :func:`quiet_levels`). A low
   percentile sits in the rail's dips, not at zero: on the second model's two loaded passenger
   coaches at 37 km/h with scales (second-model-0: bogies 14.6 m apart, the rail lifting beside
   a 120 kN bogie and rebounding after each strike, to −36 kN at a pad) it lay 2.0–2.8 kN
   below the unloaded level, so the level between two bogies' negative lobes stood 2.4 kN high,
   at the height an axle needs, and was taken for three more axles.
3. Each axle's passage over each working sensor: the local maximum of that sensor's load
   (smoothed over ``SMOOTH_M`` of travel, so that impacts do not move it) near the time the
   speed predicts, refined by a parabola through the three samples around it.
4. :func:`detector.speed.fit_trajectory` fits one rigid string of axles to all passages; the
   delay and sum is done once more with the fitted travel (a train that brakes hard smears the
   first one) and from the quiet levels, and the axles found again.

Naming (:func:`identify`): axles in the order they pass are given to the consist's vehicles in
order (``axles`` of each vehicle, or the type's usual count); a vehicle that leads with its A end
has its axle 1 first. When the consist is missing or its axle count disagrees with the axles
found, the axles are grouped into bogies by their spacing and bogies paired into vehicles, and
the identity is flagged. Where the axles found still cannot be reconciled with the consist (a
different number of vehicles, or a vehicle whose recorded axle count is not what was found:
a phantom or a missed axle), every axle's identity carries that as ``unreconciled`` and the
analysis reports every wheel of the pass ``unknown`` with it: no verdict on a wheel that may
not exist or may be another's. Wheel side (vehicle frame) from rail (track frame): looking along the
travel, a vehicle leading with its A end has its left side on the left; travelling towards
decreasing position swaps the track's rails (:func:`side_of`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import gaussian_filter1d
from scipy.signal import find_peaks

from detector.errors import PassAnalysisError
from detector.records import Vehicle
from detector.speed import Trajectory, fit_trajectory

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

SMOOTH_M = 0.15
"""σ of the Gaussian smoothing of the loads before timing, as a distance along the track [m]."""

TYPICAL_AXLES = {"freight": 4, "passenger": 4, "locomotive": 6}
"""Axles of a vehicle whose consist entry does not say (1520 mm network stock)."""


@dataclass(frozen=True)
class AxleTiming:
    """The axles found and the train's travel (internal to the analysis)."""

    trajectory: Trajectory
    passage_axle: IntArray
    passage_channel: IntArray
    passage_t: FloatArray
    kept: NDArray[np.bool_]
    first_speed_m_s: float


def _interp_rows(f: FloatArray, t: FloatArray, times: FloatArray) -> FloatArray:
    return np.interp(times, t, f, left=0.0, right=0.0)


def first_speed(
    slow: FloatArray, t: FloatArray, q: FloatArray, rails: Sequence[str], usable: NDArray[np.bool_]
) -> float:
    """Train speed [m/s] from the lag that best aligns the two farthest working sensors."""
    dt = float(t[1] - t[0])
    n = slow.shape[1]
    total = np.zeros(2 * n - 1)
    dq_ref = None
    for rail in ("left", "right"):
        idx = [i for i, r in enumerate(rails) if r == rail and usable[i]]
        if len(idx) < 2:
            continue
        i0 = min(idx, key=lambda i: q[i])
        i1 = max(idx, key=lambda i: q[i])
        dq = q[i1] - q[i0]
        if dq <= 0:
            continue
        a = slow[i0] - slow[i0].mean()
        b = slow[i1] - slow[i1].mean()
        size = 1 << int(np.ceil(np.log2(2 * n)))
        c = np.fft.irfft(np.fft.rfft(b, size) * np.conj(np.fft.rfft(a, size)), size)
        c = np.r_[c[-(n - 1) :], c[:n]]  # lags -(n-1) … n-1 (b later than a: positive)
        if dq_ref is None:
            dq_ref = dq
            total += c
        else:  # rescale the lag axis to the first rail's sensor distance
            lags = np.arange(-(n - 1), n)
            total += np.interp(lags * dq / dq_ref, lags, c)
    if dq_ref is None:
        raise PassAnalysisError(
            "fewer than two working sensors on both rails: cannot time the axles"
        )
    lags = np.arange(-(n - 1), n)
    positive = lags > 0
    k = int(np.argmax(np.where(positive, total, -np.inf)))
    lag = float(lags[k])
    if 0 < k < len(total) - 1:
        y0, y1, y2 = total[k - 1], total[k], total[k + 1]
        den = y0 - 2 * y1 + y2
        if den < 0:
            lag += 0.5 * (y0 - y2) / den
    return dq_ref / (lag * dt)


def _stack(
    slow: FloatArray,
    t: FloatArray,
    q: FloatArray,
    usable: NDArray[np.bool_],
    q_centre: float,
    travel_time: FloatArray | None,
    speed: float,
) -> FloatArray:
    """Delay and sum at the zone centre: mean over working sensors of their load when the axle
    that is over the centre at time T reaches them."""
    out = np.zeros_like(t)
    idx = np.nonzero(usable)[0]
    for i in idx:
        if travel_time is None:
            shifted = t + (q[i] - q_centre) / speed
        else:
            shifted = travel_time[i]
        out += _interp_rows(slow[i], t, shifted)
    return out / max(len(idx), 1)


def _peaks(
    stack: FloatArray, dt: float, speed: float, min_spacing_m: float, prom: float
) -> IntArray:
    distance = max(1, int(0.8 * min_spacing_m / max(speed, 0.1) / dt))
    peaks, _ = find_peaks(stack, prominence=prom, height=4.0 * prom, distance=distance)
    return peaks.astype(np.int64)


def travel_of(trajectory: Trajectory, t: FloatArray) -> FloatArray:
    """The leading axle's travel s(t) [m], extrapolated at the end speeds outside the times the
    fit rests on (a cubic's own extrapolation may turn back over a long quiet recording)."""
    t0, t1 = trajectory.t_range
    tc = np.clip(t, t0, t1)
    s = np.asarray(trajectory.spline(tc), dtype=float)
    v0 = float(trajectory.speed(t0))
    v1 = float(trajectory.speed(t1))
    return np.where(t < t0, s + v0 * (t - t0), np.where(t > t1, s + v1 * (t - t1), s))


def quiet_levels(
    slow: FloatArray,
    t: FloatArray,
    q: FloatArray,
    trajectory: Trajectory,
    *,
    reach_m: float,
    min_samples: int = 10,
) -> tuple[FloatArray, IntArray]:
    """Each sensor's unloaded level: the median of its samples with no axle within ``reach_m``
    [m] of it (0 where it has fewer than ``min_samples`` of them), and how many there were.

    ``slow`` (channels, n) [N] at times ``t``; ``q`` the sensors' travel coordinates [m]. The
    axles are those of ``trajectory``; a phantom among them only hides a few more samples.
    """
    s_t = travel_of(trajectory, t)
    b = np.sort(np.asarray(trajectory.offsets_m, dtype=float))
    level = np.zeros(slow.shape[0])
    count = np.zeros(slow.shape[0], dtype=np.int64)
    for i in range(slow.shape[0]):
        x = s_t - q[i]  # axle k is over the sensor where x = b_k
        j = np.clip(np.searchsorted(b, x), 1, len(b) - 1) if len(b) > 1 else np.zeros(len(x), int)
        near = np.minimum(np.abs(x - b[j]), np.abs(x - b[np.maximum(j - 1, 0)]))
        quiet = near > reach_m
        count[i] = int(quiet.sum())
        if count[i] >= min_samples:
            level[i] = float(np.median(slow[i, quiet]))
    return level, count


def _passages(
    slow: FloatArray,
    t: FloatArray,
    q: FloatArray,
    usable: NDArray[np.bool_],
    centre_times: FloatArray,
    predict: FloatArray,
    window_s: FloatArray,
) -> tuple[IntArray, IntArray, FloatArray]:
    """Local maxima of each working sensor near each axle's predicted passage time."""
    dt = float(t[1] - t[0])
    ax, ch, tp = [], [], []
    n = slow.shape[1]
    for k in range(len(centre_times)):
        for i in np.nonzero(usable)[0]:
            tc = predict[k, i]
            half = max(2, int(window_s[k] / dt))
            c = int(round((tc - t[0]) / dt))
            lo, hi = max(1, c - half), min(n - 1, c + half + 1)
            if hi - lo < 3:
                continue
            seg = slow[i, lo:hi]
            m = int(np.argmax(seg)) + lo
            if m <= lo or m >= hi - 1:
                continue  # no interior maximum: the axle is not resolved on this sensor
            y0, y1, y2 = slow[i, m - 1], slow[i, m], slow[i, m + 1]
            den = y0 - 2 * y1 + y2
            frac = 0.5 * (y0 - y2) / den if den < 0 else 0.0
            ax.append(k)
            ch.append(int(i))
            tp.append(float(t[m] + frac * dt))
    return (
        np.array(ax, dtype=np.int64),
        np.array(ch, dtype=np.int64),
        np.array(tp, dtype=float),
    )


def find_axles(
    slow: FloatArray,
    t: FloatArray,
    q: FloatArray,
    rails: Sequence[str],
    usable: NDArray[np.bool_],
    *,
    min_prominence_n: float,
    min_axle_spacing_m: float,
    knot_spacing_s: float,
    quiet_reach_m: float = 4.5,
) -> AxleTiming:
    """Find and time every axle (see the module docstring).

    ``slow``: working sensors' loads, baseline removed, at the slow rate (n_channels, n) [N];
    ``t`` their times [s]; ``q`` the sensors' travel coordinates [m]. The baseline may be rough
    (a low percentile): after the first round each sensor's level is taken from its quiet
    samples, those with no axle within ``quiet_reach_m`` [m] (:func:`quiet_levels`).
    """
    dt = float(t[1] - t[0])
    qs = q[usable]
    if len(qs) == 0:
        raise PassAnalysisError("no working sensor: cannot find the axles")
    q_centre = 0.5 * (float(qs.min()) + float(qs.max()))
    v0 = first_speed(slow, t, q, rails, usable)
    # impacts and the wheels' own vibration last milliseconds: smooth them out of the timing
    slow = gaussian_filter1d(slow, SMOOTH_M / v0 / dt, axis=1, mode="nearest")
    travel_time: FloatArray | None = None
    trajectory: Trajectory | None = None
    result: AxleTiming | None = None
    for _ in range(2):
        stack = _stack(slow, t, q, usable, q_centre, travel_time, v0)
        peaks = _peaks(stack, dt, v0, min_axle_spacing_m, min_prominence_n)
        if len(peaks) == 0:
            raise PassAnalysisError("no axle found in the pass")
        centre_times = t[peaks]
        n_ax = len(peaks)
        if trajectory is None:
            speeds = np.full(n_ax, v0)
            predict = centre_times[:, None] + (q[None, :] - q_centre) / v0
        else:
            speeds = trajectory.speed(centre_times)
            s_c = trajectory.spline(centre_times)
            predict = np.empty((n_ax, len(q)))
            for i in range(len(q)):
                target = s_c + (q[i] - q_centre)
                predict[:, i] = np.interp(target, trajectory.spline(t), t)
        window = 0.45 * min_axle_spacing_m / np.maximum(speeds, 0.1)
        pa, pc, pt = _passages(slow, t, q, usable, centre_times, predict, window)
        counts = np.bincount(pa, minlength=n_ax)
        good = counts >= 3
        if not good.all():  # an axle seen by fewer than three sensors is not an axle
            remap = -np.ones(n_ax, dtype=np.int64)
            remap[good] = np.arange(int(good.sum()))
            sel = good[pa]
            pa, pc, pt = remap[pa[sel]], pc[sel], pt[sel]
            n_ax = int(good.sum())
        trajectory, kept = fit_trajectory(pa, pt, q[pc], n_ax, knot_spacing_s=knot_spacing_s)
        result = AxleTiming(trajectory, pa, pc, pt, kept, v0)
        if travel_time is None:
            # the next delay and sum stands on each sensor's unloaded level, not on the rough
            # baseline: the level between the negative lobes of far-apart bogies is then ~0,
            # below the height an axle needs (a peak's position does not depend on it)
            level, _ = quiet_levels(slow, t, q, trajectory, reach_m=quiet_reach_m)
            slow = slow - level[:, None]
        # the next delay and sum follows the fitted travel
        s_t = trajectory.spline(t)
        travel_time = np.empty((len(q), len(t)))
        for i in range(len(q)):
            travel_time[i] = np.interp(s_t + (q[i] - q_centre), s_t, t)
    assert result is not None
    return result


# --- naming ----------------------------------------------------------------------------------


def side_of(rail: str, orientation: str, direction: str) -> str:
    """Wheel side (vehicle frame, looking towards its A end) of the wheel on ``rail``.

    Looking along the travel, an A-end-leading vehicle's left is the left; when the train travels
    towards decreasing position, the track's left rail is on the traveller's right. An
    ``unknown`` orientation is taken as A end leading (the identity is flagged).
    """
    same = (orientation != "b_end_leading") == (direction == "increasing")
    return rail if same else ("right" if rail == "left" else "left")


@dataclass(frozen=True)
class AxleIdentity:
    """Which vehicle an axle belongs to and its number there."""

    vehicle: int  # 1 = first vehicle to pass
    axle: int  # 1…n from the vehicle's A end
    vehicle_id: str | None
    vehicle_type: str
    orientation: str
    n_axles: int
    wheel_radius_m: float | None = None  # from the vehicle register, when the consist gives it
    nominal_axle_load_n: float | None = None  # likewise (both wheels) [N]
    nominal_vehicle_load_n: float | None = None  # the vehicle's nominal total load [N]
    unreconciled: str | None = None
    """Why the axles found cannot be reconciled with the recorded consist (every wheel of the
    pass is then ``unknown`` with this reason); None when they can, or no consist is recorded."""


def bogies_from_spacing(offsets_m: FloatArray, bogie_gap_m: float) -> list[list[int]]:
    """Axles grouped into bogies: consecutive axles closer than ``bogie_gap_m``."""
    groups: list[list[int]] = [[0]]
    for k in range(1, len(offsets_m)):
        if offsets_m[k] - offsets_m[k - 1] < bogie_gap_m:
            groups[-1].append(k)
        else:
            groups.append([k])
    return groups


def identify(
    offsets_m: FloatArray,
    consist: Sequence[Vehicle] | None,
    *,
    bogie_gap_m: float,
) -> tuple[list[AxleIdentity], list[str]]:
    """Vehicle and axle number of every axle (in pass order); notes on anything uncertain."""
    n = len(offsets_m)
    notes: list[str] = []
    counts: list[int] | None = None
    unreconciled: str | None = None
    if consist:
        counts = [v.axles or TYPICAL_AXLES.get(v.vehicle_type, 0) for v in consist]
        if any(c == 0 for c in counts) or sum(counts) != n:
            notes.append(
                f"the consist lists {sum(counts)} axles in {len(consist)} vehicles but "
                f"{n} axles passed; vehicles were found from the axle spacing"
            )
            counts = None
    vehicles: list[tuple[list[int], Vehicle | None]] = []
    if counts is not None and consist:
        start = 0
        for c, entry in zip(counts, consist, strict=True):
            vehicles.append((list(range(start, start + c)), entry))
            start += c
    else:
        bogies = bogies_from_spacing(offsets_m, bogie_gap_m)
        pairs = [[k for b in bogies[i : i + 2] for k in b] for i in range(0, len(bogies), 2)]
        if consist and len(consist) == len(pairs):
            vehicles = [(p, vv) for p, vv in zip(pairs, consist, strict=True)]
            # a vehicle whose recorded axle count is not what was found holds a phantom or
            # misses an axle: its naming, and its neighbours', is a guess
            wrong = [
                f"vehicle {i} ({len(p)} found, {vv.axles} recorded)"
                for i, (p, vv) in enumerate(vehicles, start=1)
                if vv is not None and vv.axles and vv.axles != len(p)
            ]
            if wrong:
                unreconciled = _unreconciled(n, consist, "; ".join(wrong))
        else:
            if consist:
                notes.append(
                    f"{len(pairs)} vehicles found from the axle spacing, {len(consist)} in the "
                    "consist: vehicles are unnamed"
                )
                unreconciled = _unreconciled(
                    n, consist, f"{len(pairs)} vehicles found from the axle spacing"
                )
            vehicles = [(p, None) for p in pairs]
    if unreconciled is not None:
        notes.append(unreconciled)
    out: list[AxleIdentity] = [AxleIdentity(0, 0, None, "unknown", "unknown", 0)] * n
    for number, (axles, v) in enumerate(vehicles, start=1):
        orientation = v.orientation if v is not None else "unknown"
        if orientation == "unknown":
            notes.append(
                f"vehicle {number}: orientation unknown, axles numbered and sides named as if "
                "its A end led"
            )
        m = len(axles)
        for j, k in enumerate(axles):
            axle_no = j + 1 if orientation != "b_end_leading" else m - j
            wheelset = v.wheelset(axle_no) if v is not None else None
            axle_load = wheelset.nominal_load_kn if wheelset is not None else None
            out[k] = AxleIdentity(
                vehicle=number,
                axle=axle_no,
                vehicle_id=v.vehicle_id if v is not None else None,
                vehicle_type=v.vehicle_type if v is not None else "unknown",
                orientation=orientation,
                n_axles=m,
                wheel_radius_m=v.radius_of(axle_no) if v is not None else None,
                nominal_axle_load_n=None if axle_load is None else 1e3 * axle_load,
                nominal_vehicle_load_n=(
                    None if v is None or v.nominal_load_kn is None else 1e3 * v.nominal_load_kn
                ),
                unreconciled=unreconciled,
            )
    return out, notes


def _unreconciled(n: int, consist: Sequence[Vehicle], detail: str) -> str:
    recorded = sum(v.axles or TYPICAL_AXLES.get(v.vehicle_type, 0) for v in consist)
    return (
        f"axle count not reconciled with the consist: {n} axles found, {recorded} recorded in "
        f"{len(consist)} vehicles ({detail}): a phantom or a missed axle, the wheels cannot "
        "be named"
    )
