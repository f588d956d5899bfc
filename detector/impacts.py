"""Impacts: the dynamic part of the pad loads, what strikes where, and how hard.

1. **Dynamic part.** At the full sample rate, each working channel's load minus its fitted
   quasi-static model (offset, drift, g_j Σ P_k S(u_k − q_j)), smoothed by a Gaussian of
   ``smooth_s`` (0.3 ms: the sensor's white noise goes, a scale's strike of a few ms stays).
2. **Following each wheel.** For wheel k on rail r, at every sample, the largest dynamic part
   among the working sensors of rail r within ``reach_bays`` bays of where the wheel is. A wheel's
   strike loads the sleepers next to it, so this follows the wheel's own impacts and ignores its
   neighbours' (the nearest wheel on the same rail is 1.8 m away or more).
3. **Threshold from the noise floor.** Each channel's floor is the robust σ (median absolute
   value / 0.6745) of its dynamic part while a wheel is within reach: sensor noise plus the
   track's own dynamic response (roughness, wheel and sleeper vibration) plus what the
   quasi-static model leaves (larger next to a badly supported sleeper). The following statistic
   is the dynamic part in floors; an impact is a peak above ``threshold_sigma`` floors whose
   dynamic pad force is at least ``min_dynamic_n``, while the wheel is within half a bay of the
   working sensors; peaks of one wheel closer than half a wheel circumference are one impact
   (a peak heard from another wheel hides no clear strike of the wheel's own).
   *Attribution*: the strike's spread over the rail's sensors (peak dynamic part per sensor)
   must match a strike at this wheel (a profile decaying as e^(−d/a) from it) better than at any
   other wheel of the same rail within 4 m, in the zone or beyond it — or, fitted as strikes at
   all of them at once (non-negative least squares), hold a strike of this wheel's own beside
   a bogie-mate's at the same moment; a bogie-mate's strike heard through the rail is dropped.
4. **What is reported.** Time; where the wheel was (station track position, sleeper bay, place in
   the bay); the peak pad force and peak dynamic pad force at the sensors that see it; the
   estimated contact force (below); the dynamic ratio (estimated peak contact force / static wheel
   load); the signature: the dynamic part at the four working sensors nearest the impact, from
   −5 ms to +15 ms (:class:`ImpactSignature`).

Contact force. A short strike reaches the pads through the rail; the share of its dynamic
contact force that the nearest pad sees depends on where in the bay the wheel strikes (over a
sleeper or midway). The detector takes ΔF_contact = ΔF_pad,max / T(φ), φ the place in the bay,
with T(φ) = T_mid + (T_sleeper − T_mid)·cos²(π φ): the largest dynamic pad force over the
nearest sensors divided by a transfer ratio calibrated on virtual-station passes against the
simulator's contact force (``benchmarks/bench_detector.py --calibrate`` prints the fit;
docs/detector.md gives the values and their spread). Contact force = static load + ΔF_contact.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import gaussian_filter1d
from scipy.optimize import nnls
from scipy.signal import find_peaks

FloatArray = NDArray[np.float64]

TRANSFER_SLEEPER = 0.41
"""Dynamic pad force / dynamic contact force for a strike over a sleeper (calibrated)."""
TRANSFER_MID = 0.38
"""Dynamic pad force / dynamic contact force for a strike mid-bay (calibrated)."""


def transfer_ratio(bay_fraction: float) -> float:
    """Share of a strike's dynamic contact force seen by the nearest pad, by place in the bay."""
    c = np.cos(np.pi * bay_fraction) ** 2
    return float(TRANSFER_MID + (TRANSFER_SLEEPER - TRANSFER_MID) * c)


@dataclass(frozen=True)
class ImpactSignature:
    """The dynamic pad force around one impact, at the sensors nearest it.

    Attributes
    ----------
    sleepers
        Station sleeper numbers of the sensors (rows), in the order the wheel meets them.
    distance_m
        Distance of each sensor from the impact, along the travel (negative: behind) [m].
    sample_rate_hz
        Rate of the samples [Hz].
    start_s
        Time of the first sample relative to the impact time [s] (−0.005).
    dynamic_n
        Dynamic part of the pad force, (len(sleepers), n_samples) [N].
    """

    sleepers: tuple[int, ...]
    distance_m: tuple[float, ...]
    sample_rate_hz: float
    start_s: float
    dynamic_n: NDArray[np.float32]


@dataclass(frozen=True)
class RawImpact:
    """One impact as found (internal; :class:`detector.analysis.Impact` is the public form)."""

    wheel: int  # axle index * 2 + rail index
    rail: str
    time_s: float
    q_m: float  # travel coordinate of the wheel at the impact
    sensors_seeing: int
    observable: bool
    peak_pad_n: float
    dynamic_pad_n: float
    contact_n: float
    signature: ImpactSignature
    attributed: bool  # the spread fits a strike of this wheel (best, or beside a bogie-mate's)
    own_amplitude_n: float = 0.0  # its own amplitude in the joint fit (0: the best single fit)


def observable_mask(
    grid_q: FloatArray,
    q_ch: FloatArray,
    working: NDArray[np.bool_],
    spacing: float,
    reach_bays: float,
    min_sensors: int,
) -> NDArray[np.bool_]:
    """Positions (travel coordinate) where at least ``min_sensors`` working sensors of one rail
    lie within ``reach_bays`` bays: where an impact is seen well enough to be judged."""
    qs = q_ch[working]
    if qs.size == 0:
        return np.zeros(len(grid_q), dtype=bool)
    near = np.abs(grid_q[:, None] - qs[None, :]) <= reach_bays * spacing + 1e-9
    return np.asarray(near.sum(axis=1) >= min_sensors)


def longest_run(mask: NDArray[np.bool_], step: float) -> float:
    """Length of the longest run of True in ``mask`` sampled every ``step`` [m]."""
    best = run = 0
    for v in mask:
        run = run + 1 if v else 0
        best = max(best, run)
    return max(0, best - 1) * step


def dynamic_part(
    loads: FloatArray,
    t: FloatArray,
    s_t: FloatArray,
    offsets: FloatArray,
    q: FloatArray,
    rail_idx: NDArray[np.int64],
    wheel_loads: FloatArray,
    gain: FloatArray,
    off: FloatArray,
    drift: FloatArray,
    influence_xi: FloatArray,
    influence_s: FloatArray,
    channels: NDArray[np.int64],
    smooth_samples: float,
) -> FloatArray:
    """Measured minus quasi-static load at the full rate, smoothed, for ``channels`` [N]."""
    reach = float(influence_xi[-1])
    out = np.zeros((len(q), len(t)))
    for j in channels:
        model = off[j] + drift[j] * t
        for k, b in enumerate(offsets):
            lo = int(np.searchsorted(s_t, b + q[j] - reach, side="right"))
            hi = int(np.searchsorted(s_t, b + q[j] + reach, side="left"))
            if hi <= lo:
                continue
            xi = s_t[lo:hi] - b - q[j]
            model[lo:hi] += (
                gain[j] * wheel_loads[k, rail_idx[j]] * np.interp(xi, influence_xi, influence_s)
            )
        r = loads[j] - model
        out[j] = gaussian_filter1d(r, smooth_samples) if smooth_samples > 0 else r
    return out


def _one_per_revolution(
    kept: list[tuple[int, bool, float]],
    follow: FloatArray,
    dynamic: FloatArray,
    distance: int,
    clear_n: float,
) -> list[tuple[int, bool, float]]:
    """Peaks of one wheel closer than ``distance`` samples (half a revolution) are one, the
    largest — but a peak heard from another wheel (not attributed) does not hide a clear strike
    of the wheel's own (attributed, dynamic pad force ≥ ``clear_n``: a dip's strike next to a
    bogie-mate's scale strike); a weaker own peak is hidden, as before, by any larger one."""
    order = sorted(range(len(kept)), key=lambda n: -float(follow[kept[n][0]]))
    chosen: list[int] = []
    for n in order:
        pk, attributed = kept[n][0], kept[n][1]
        near = [m for m in chosen if abs(kept[m][0] - pk) < distance]
        clear = attributed and float(dynamic[pk]) >= clear_n
        if any(kept[m][1] for m in near) if clear else near:
            continue
        chosen.append(n)
    return [kept[n] for n in sorted(chosen, key=lambda n: kept[n][0])]


def find_impacts(
    loads: FloatArray,
    dyn: FloatArray,
    t: FloatArray,
    fs: float,
    s_t: FloatArray,
    offsets: FloatArray,
    q: FloatArray,
    rails: list[str],
    sleepers: list[int],
    working: NDArray[np.bool_],
    wheel_loads: FloatArray,
    base: FloatArray,
    spacing: float,
    circumference_m: FloatArray,
    observable: dict[str, tuple[FloatArray, NDArray[np.bool_]]],
    *,
    reach_bays: float,
    threshold_sigma: float,
    min_dynamic_n: float,
    min_sensors: int,
    joint_min_n: float = 8000.0,
    joint_share: float = 0.25,
) -> tuple[list[RawImpact], dict[str, float]]:
    """Every impact of every wheel (see the module docstring); and each rail's noise floor [N].

    ``base`` is each channel's offset + drift at the full rate (to report pad forces);
    ``circumference_m`` the assumed circumference of each axle's wheels. A strike that fits a
    bogie-mate's best is still this wheel's where the joint fit gives this wheel an amplitude
    of at least ``joint_min_n`` and ``joint_share`` of the largest.
    """
    n_ax = len(offsets)
    reach = reach_bays * spacing
    impacts: list[RawImpact] = []
    floors: dict[str, float] = {}
    sig_pre, sig_post = int(round(0.005 * fs)), int(round(0.015 * fs))
    for ri, rail in enumerate(("left", "right")):
        chans = np.array([j for j in range(len(q)) if rails[j] == rail and working[j]], dtype=int)
        if chans.size == 0:
            continue
        # each channel's floor: robust σ of its dynamic part while a wheel is within reach
        near_any = np.zeros((chans.size, len(t)), dtype=bool)
        for b in offsets:
            for c, j in enumerate(chans):
                lo = int(np.searchsorted(s_t, b + q[j] - reach, side="right"))
                hi = int(np.searchsorted(s_t, b + q[j] + reach, side="left"))
                near_any[c, lo:hi] = True
        ch_floor = np.array(
            [
                1.4826 * float(np.median(np.abs(dyn[j][near_any[c]]))) if near_any[c].any() else 0.0
                for c, j in enumerate(chans)
            ]
        )
        ch_floor = np.maximum(ch_floor, 1.0)
        floors[rail] = float(np.median(ch_floor))
        z = dyn[chans] / ch_floor[:, None]
        grid_q, obs = observable[rail]
        q_lo, q_hi = float(q[chans].min()) - 0.5 * spacing, float(q[chans].max()) + 0.5 * spacing
        for k in range(n_ax):
            u = s_t - offsets[k]
            lo = int(np.searchsorted(u, q_lo, side="left"))
            hi = int(np.searchsorted(u, q_hi, side="right"))
            if hi - lo < 3:
                continue
            dist = np.abs(u[None, lo:hi] - q[chans][:, None])
            inreach = dist <= reach
            zf = np.where(inreach, z[:, lo:hi], -np.inf).max(axis=0)
            df = np.where(inreach, dyn[chans, lo:hi], -np.inf).max(axis=0)
            ok = np.isfinite(zf) & (df >= min_dynamic_n)
            follow = np.where(ok, zf, 0.0)
            v_mean = max(float((u[hi - 1] - u[lo]) / max(t[hi - 1] - t[lo], 1e-9)), 0.1)
            distance = max(1, int(0.5 * circumference_m[k] / v_mean * fs))
            # peaks a few cm apart at least; then one per half revolution (below)
            short = max(1, int(0.1 / v_mean * fs))
            peaks, _ = find_peaks(follow, height=threshold_sigma, distance=short)
            kept = []
            for pk in peaks:
                i = lo + int(pk)
                # attribution: the strike's spread over the rail's sensors, fitted as strikes at
                # this wheel and at every other wheel of the rail within 4 m (in the zone or
                # not), non-negative amplitudes: the strike is this wheel's where its own
                # amplitude is the largest, or where it is a strike of its own beside a
                # bogie-mate's at the same moment (both explained together, neither absorbed)
                win = slice(max(0, i - 20), min(len(t), i + 21))
                amp = np.maximum(dyn[chans, win].max(axis=1), 0.0)
                u_k = float(s_t[i] - offsets[k])
                near_k = [kk for kk in range(n_ax) if abs(float(s_t[i] - offsets[kk]) - u_k) <= 4.0]
                prof = np.array(
                    [
                        np.exp(-np.abs(q[chans] - float(s_t[i] - offsets[kk])) / spacing)
                        for kk in near_k
                    ]
                ).T
                best_k = near_k[
                    int(np.argmax(amp @ prof / (np.sqrt((prof**2).sum(axis=0)) + 1e-12)))
                ]
                own = 0.0
                if best_k != k and prof.shape[1] > 1:
                    coef, _ = nnls(prof, amp)
                    own = float(coef[near_k.index(k)])
                    joint = own >= joint_min_n and own >= joint_share * float(coef.max())
                    kept.append((pk, joint, own))
                else:
                    kept.append((pk, best_k == k, own))
            kept = _one_per_revolution(kept, follow, df, distance, 2.0 * joint_min_n)
            for pk, attributed, own in kept:
                i = lo + int(pk)
                qk = float(u[i])
                d_all = np.abs(q[chans] - qk)
                near = d_all <= reach
                seeing = int(np.sum(near & (z[:, i] > 0.5 * threshold_sigma)))
                window = slice(max(0, i - 20), min(len(t), i + 21))
                dyn_peak = float(dyn[chans[near], window].max()) if near.any() else 0.0
                pad_peak = (
                    float((loads[chans[near], window] - base[chans[near], window]).max())
                    if near.any()
                    else 0.0
                )
                nearest = chans[np.argsort(d_all)[:4]]
                nearest = nearest[np.argsort(q[nearest])]
                a0, a1 = max(0, i - sig_pre), min(len(t), i + sig_post)
                block = np.zeros((len(nearest), sig_pre + sig_post), dtype=np.float32)
                block[:, a0 - (i - sig_pre) : a1 - (i - sig_pre)] = dyn[nearest, a0:a1]
                signature = ImpactSignature(
                    sleepers=tuple(int(sleepers[j]) for j in nearest),
                    distance_m=tuple(float(q[j] - qk) for j in nearest),
                    sample_rate_hz=fs,
                    start_s=-sig_pre / fs,
                    dynamic_n=block,
                )
                bay_pos = (qk - float(q.min())) / spacing
                frac = bay_pos - np.floor(bay_pos)
                static = float(wheel_loads[k, ri])
                contact = static + dyn_peak / transfer_ratio(frac)
                gi = int(np.clip(np.searchsorted(grid_q, qk), 0, len(grid_q) - 1))
                impacts.append(
                    RawImpact(
                        wheel=2 * k + ri,
                        rail=rail,
                        time_s=float(t[i]),
                        q_m=qk,
                        sensors_seeing=seeing,
                        observable=bool(obs[gi]) and seeing >= min_sensors,
                        peak_pad_n=pad_peak,
                        dynamic_pad_n=dyn_peak,
                        contact_n=contact,
                        signature=signature,
                        attributed=attributed,
                        own_amplitude_n=own,
                    )
                )
    return impacts, floors
