"""Pass analysis: every axle and wheel of a recorded train, its speed, load and impacts, and the
station's own health. :func:`analyse` is the entry point (pure: a :class:`~detector.passes.Pass`
in, a :class:`PassAnalysis` out, no I/O). docs/detector.md describes the method and every field.

SI units inside (N, m, s, m/s); properties named ``*_kn``, ``*_kmh``, ``*_mm`` give edge units.
Vocabulary (DESIGN.md): wheel ``side`` in the vehicle's frame (looking towards its A end, axles
1…n from the A end), ``rail`` in the track's frame (looking towards increasing position).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from detector.axles import AxleIdentity, find_axles, identify, side_of
from detector.health import ChannelHealth, classify_channels, screen_channels
from detector.impacts import (
    ImpactSignature,
    dynamic_part,
    find_impacts,
    longest_run,
    observable_mask,
)
from detector.passes import Pass
from detector.rules import DefectType, Level
from detector.speed import Trajectory, station_position, travel_coordinate
from detector.track import TrackRules, attribute_clusters
from detector.weigh import InfluenceLine, fit_quasi_static

FloatArray = NDArray[np.float64]

NOMINAL_RADIUS_M = {"freight": 0.4785, "passenger": 0.4785, "locomotive": 0.525, "unknown": 0.55}
"""Largest (new) wheel radius by vehicle type [m]: the revolution the zone must cover."""
WORN_RADIUS_M = {"freight": 0.43, "passenger": 0.43, "locomotive": 0.47, "unknown": 0.40}
"""Smallest (worn) wheel radius by vehicle type [m]: with the largest, the range of a wheel's
rolling circumference, at which its own strikes repeat (detector/track.py)."""

GRAVITY = 9.80665


def wheel_radius_range(ids: list[AxleIdentity]) -> FloatArray:
    """Smallest and largest radius each axle's wheels may have [m], shape (n_axles, 2).

    The radius the vehicle register gives (the consist's ``wheel_radius_m``, profile version
    2) for both where it is recorded; else the type's worn and new radius
    (:data:`WORN_RADIUS_M`, :data:`NOMINAL_RADIUS_M`).
    """
    out = np.empty((len(ids), 2))
    for k, i in enumerate(ids):
        if i.wheel_radius_m is not None:
            out[k] = i.wheel_radius_m
        else:
            out[k, 0] = WORN_RADIUS_M.get(i.vehicle_type, WORN_RADIUS_M["unknown"])
            out[k, 1] = NOMINAL_RADIUS_M.get(i.vehicle_type, NOMINAL_RADIUS_M["unknown"])
    return out


@dataclass(frozen=True)
class AnalysisConfig:
    """Settings of :func:`analyse` (defaults are the documented ones, docs/detector.md).

    Loads in N, lengths in m, times in s.
    """

    slow_step_m: float = 0.06
    """Travel between the samples of the slow (quasi-static) signal [m] (each the mean of the
    full-rate samples over it; the influence line's length scale 1/α is about 0.8 m)."""
    min_axle_prominence_n: float = 600.0
    """Smallest prominence of an axle's peak on the virtual centre sensor [N]."""
    min_axle_spacing_m: float = 1.2
    """Axles closer than this are one [m]."""
    bogie_gap_m: float = 3.0
    """Axles closer than this are in one bogie (used only when the consist does not say) [m]."""
    speed_knot_spacing_s: float = 2.0
    """The train's speed may change on this time scale [s]."""
    influence_reach_m: float = 4.5
    """Beyond this distance a wheel loads no sensor [m] (the fitted line is below 0.05 % of its
    peak there)."""
    quiet_m: float = 4.5
    """A sensor with no wheel nearer than this gives its offset and drift [m]."""
    near_quiet_m: float = 4.0
    """A sensor with fewer than 10 such samples (a short quiet recording) takes its offset where
    no wheel is nearer than this [m] (a wheel's pad force there is ≈ 0.1 % of its load)."""
    dead_span_ratio: float = 0.2
    """Channels whose range is below this share of the median do not time the axles."""
    low_response: float = 0.5
    """Relative response below which a channel is ``low_response`` (kept out of the loads)."""
    noisy_factor: float = 3.0
    """A channel is ``noisy`` when its noise floor exceeds this many times the median."""
    noisy_limit_n: float = 2000.0
    """A channel is ``noisy`` above this noise floor whatever the others [N]."""
    drift_limit_n_per_s: float = 500.0
    """A channel is ``drifting`` when its offset drifts faster [N/s]."""
    impact_smooth_s: float = 3e-4
    """σ of the Gaussian smoothing of the dynamic part [s]."""
    impact_reach_bays: float = 1.5
    """Sensors within this many bays of a wheel see its strikes."""
    impact_threshold_sigma: float = 6.0
    """An impact exceeds this many noise floors."""
    candidate_min_dynamic_n: float = 3000.0
    """A candidate strike's dynamic pad force is at least this [N] (track defects are found
    among the candidates of all wheels)."""
    impact_min_dynamic_n: float = 8000.0
    """A wheel's own impact has at least this dynamic pad force [N]."""
    impact_min_sensors: int = 2
    """A position is observable where this many working sensors lie within reach."""
    impact_joint_share: float = 0.25
    """A strike that a bogie-mate's fits best is still the wheel's own where the joint fit of
    the rail's wheels gives it at least ``impact_min_dynamic_n`` and this share of the largest
    amplitude (two wheels striking at once, detector/impacts.py)."""
    track_defect_min_share: float = 0.5
    """Impacts at one place from at least this share of a rail's wheels are a track defect."""
    track_defect_min_wheels: int = 3
    """… and from at least this many wheels."""
    track_defect_tolerance_m: float = 0.15
    """Impacts within this distance are at the same place [m]; also the tolerance of a
    wheel's strikes one circumference apart."""
    track_defect_spread: float = 0.3
    """The strikes of a track defect agree in force: one above the median of the others by more
    than this share of it (and by more than ``track_defect_excess_n``) may hold the wheel's own
    strike (detector/track.py)."""
    track_defect_excess_n: float = 4000.0
    """… the smallest such excess [N] (half the threshold of a wheel's own impact)."""
    track_defect_load_ratio: float = 0.8
    """A wheel at least this share as heavy as the lightest that struck a place hard (twice the
    candidate threshold) and did not strike there makes the place no track defect."""
    axle_load_limit_n: dict[str, float] = field(
        default_factory=lambda: {
            "freight": 23.5e3 * GRAVITY,
            "passenger": 18.0e3 * GRAVITY,
            "locomotive": 23.0e3 * GRAVITY,
            "unknown": 23.5e3 * GRAVITY,
        }
    )
    """Permitted axle load by vehicle type [N]; a vehicle is overloaded when its total load
    exceeds axles × this × (1 + ``overload_tolerance``)."""
    overload_tolerance: float = 0.05
    """Weighing tolerance allowed before a vehicle is reported overloaded."""
    min_quiet_m: float = 2.0
    """Least travel the recording must hold before the first axle reaches the first sensor and
    after the last leaves the last one [m] (docs/recording-format.md); less is the pass flag
    ``short_quiet_recording`` and every vehicle ``weighing_uncertain``."""
    nominal_load_tolerance: float = 0.2
    """Share of the register's nominal load (of a vehicle or an axle, when the consist records
    it) by which the weighed load may differ before the vehicle is flagged
    ``nominal_load_mismatch`` (a plausibility check: a register's nominal load is not the day's
    payload)."""
    imbalance_limit: float = 0.1
    """Left/right or front/rear imbalance (share of the total) beyond which it is flagged."""


@dataclass(frozen=True)
class Axle:
    """One axle as it passed (index in pass order) and whose it is.

    Attributes
    ----------
    index
        1 = the first axle to pass the station.
    vehicle, axle
        Vehicle (1 = first to pass) and axle number from that vehicle's A end.
    time_s
        Time the axle was over the zone centre, since the first sample [s].
    speed_m_s
        Train speed then [m/s].
    offset_m
        Distance behind the first axle, along the travel [m].
    """

    index: int
    vehicle: int
    axle: int
    time_s: float
    speed_m_s: float
    offset_m: float

    @property
    def speed_kmh(self) -> float:
        return self.speed_m_s * 3.6


@dataclass(frozen=True)
class Impact:
    """One strike of a wheel on the rail, as the sensors saw it.

    Attributes
    ----------
    time_s
        Time of the peak dynamic pad force, since the first sample [s].
    rail
        Rail struck (track frame).
    position_m
        Station track position of the wheel at that time [m].
    bay, bay_fraction
        Sleeper bay (between station sleepers ``bay`` and ``bay + 1``; 0 or K before and after
        the zone) and the place in it, 0 at sleeper ``bay`` to 1 at sleeper ``bay + 1``.
    peak_pad_force_n
        Largest pad force (offset removed) at the sensors that see it [N].
    dynamic_pad_force_n
        Largest dynamic part (measured − quasi-static) there [N].
    contact_force_n
        Estimated peak wheel–rail contact force [N] (docs/detector.md, "Contact force").
    dynamic_ratio
        Estimated peak contact force / static wheel load [-].
    sensors_seeing
        Working sensors within reach whose dynamic part exceeds half the threshold.
    observable
        Whether enough working sensors see that place (``impact_min_sensors``).
    track_defect
        Part of a cluster of strikes at one place from most wheels: a track defect.
    signature
        The dynamic pad force at the nearest sensors (for the library matcher).
    """

    time_s: float
    rail: str
    position_m: float
    bay: int
    bay_fraction: float
    peak_pad_force_n: float
    dynamic_pad_force_n: float
    contact_force_n: float
    dynamic_ratio: float
    sensors_seeing: int
    observable: bool
    track_defect: bool
    signature: ImpactSignature

    @property
    def contact_force_kn(self) -> float:
        return self.contact_force_n / 1e3

    @property
    def peak_pad_force_kn(self) -> float:
        return self.peak_pad_force_n / 1e3


@dataclass(frozen=True)
class WheelAnalysis:
    """One wheel: identity, static load, its impacts, and whether it could be judged.

    Attributes
    ----------
    vehicle, vehicle_id, vehicle_type
        Vehicle (1 = first to pass), its id and type from the consist.
    axle, side
        Axle number from the vehicle's A end; side looking towards the A end.
    rail
        Rail the wheel ran on (track frame).
    axle_index
        The axle's index in pass order (1 = first).
    speed_m_s
        Train speed when the wheel crossed the zone centre [m/s].
    static_load_n, static_load_error_n
        Static wheel load (weigh-in-motion) and its standard error from the fit [N].
    covered_m
        Longest stretch of the zone where its strikes are observable [m].
    circumference_m
        Wheel circumference the zone must cover (largest radius of the type) [m].
    impacts
        Its strikes, in time order (including those at a track defect).
    defect_type
        ``healthy`` (no impact of its own), or ``unclassified`` (an impact that the library
        matcher, still to come, has to explain).
    level
        ``ok`` only for a covered, healthy wheel; ``unknown`` otherwise, with reasons.
    reasons
        Why the level is what it is (empty for ``ok``).
    wheel_radius_m
        The wheel's radius from the vehicle register when the consist records it [m] (the
        circumference is then 2π times it, and the estimate matches at it); else None.
    """

    vehicle: int
    vehicle_id: str | None
    vehicle_type: str
    axle: int
    side: str
    rail: str
    axle_index: int
    speed_m_s: float
    static_load_n: float
    static_load_error_n: float
    covered_m: float
    circumference_m: float
    impacts: tuple[Impact, ...]
    defect_type: DefectType
    level: Level
    reasons: tuple[str, ...]
    wheel_radius_m: float | None = None

    @property
    def static_load_kn(self) -> float:
        return self.static_load_n / 1e3

    @property
    def wheel_impacts(self) -> tuple[Impact, ...]:
        """Impacts that are the wheel's own (not at a track defect)."""
        return tuple(i for i in self.impacts if not i.track_defect)


@dataclass(frozen=True)
class VehicleAnalysis:
    """One vehicle's weighing.

    Attributes
    ----------
    vehicle, vehicle_id, vehicle_type, orientation, axles
        Consist order (1 = first), id, type, which end led, number of axles found.
    total_load_n
        Sum of its static wheel loads [N].
    left_load_n, right_load_n
        Sums over its left and right wheels (vehicle frame) [N].
    a_end_load_n, b_end_load_n
        Sums over the axles of its A-end and B-end halves [N].
    left_right_imbalance
        (left − right) / total [-].
    front_rear_imbalance
        (A end − B end) / total [-].
    load_limit_n
        Its permitted total load (axles × axle limit of its type) [N].
    overloaded
        Total above the limit by more than the weighing tolerance.
    flags
        ``overloaded``, ``left_right_imbalance``, ``front_rear_imbalance``,
        ``nominal_load_mismatch`` (the weighed load of the vehicle or of one of its axles
        differs from the register's nominal one by more than ``nominal_load_tolerance``: a
        wrong consist entry, or a weighing to check), ``weighing_uncertain`` (the pass's quiet
        recording is too short: :attr:`PassAnalysis.flags`) where they apply.
    nominal_load_n
        The vehicle's nominal total load from the register when the consist records it [N].
    """

    vehicle: int
    vehicle_id: str | None
    vehicle_type: str
    orientation: str
    axles: int
    total_load_n: float
    left_load_n: float
    right_load_n: float
    a_end_load_n: float
    b_end_load_n: float
    left_right_imbalance: float
    front_rear_imbalance: float
    load_limit_n: float
    overloaded: bool
    flags: tuple[str, ...]
    nominal_load_n: float | None = None

    @property
    def total_load_kn(self) -> float:
        return self.total_load_n / 1e3


@dataclass(frozen=True)
class TrackDefect:
    """A place on one rail where most wheels strike: a defect of the track, not of the wheels.

    Attributes
    ----------
    rail, position_m, bay, bay_fraction
        Where (track frame; station track position [m]; sleeper bay and place in it).
    wheels_struck, wheels_on_rail
        How many wheels struck there, of how many that ran on that rail.
    mean_dynamic_pad_force_n
        Mean dynamic pad force of those strikes [N].
    description
        One line for people (e.g. a dipped weld or a rail joint).
    wheels
        The wheels whose strikes there are the track's: (vehicle, axle, side) each.
    mean_contact_force_n, max_contact_force_n
        Estimated peak contact force of those strikes, mean and largest [N].
    unseparated
        Wheels whose strike there may hold a defect of their own that the station could not
        separate from the track's (they are ``unknown``): (vehicle, axle, side) each.
    """

    rail: str
    position_m: float
    bay: int
    bay_fraction: float
    wheels_struck: int
    wheels_on_rail: int
    mean_dynamic_pad_force_n: float
    description: str
    wheels: tuple[tuple[int, int, str], ...] = ()
    mean_contact_force_n: float = 0.0
    max_contact_force_n: float = 0.0
    unseparated: tuple[tuple[int, int, str], ...] = ()

    @property
    def mean_contact_force_kn(self) -> float:
        return self.mean_contact_force_n / 1e3


@dataclass(frozen=True)
class StationHealth:
    """The station's state in this pass: every channel, and defects of the track itself.

    Attributes
    ----------
    channels
        One entry per pad-load channel of the pass, in the pass's order.
    track_defects
        Places where most wheels strike.
    noise_floor_n
        Each rail's floor of the dynamic part that impacts are judged against [N].
    """

    channels: tuple[ChannelHealth, ...]
    track_defects: tuple[TrackDefect, ...]
    noise_floor_n: dict[str, float]

    @property
    def flagged(self) -> tuple[ChannelHealth, ...]:
        """Channels with something wrong."""
        return tuple(c for c in self.channels if c.flags)


@dataclass(frozen=True)
class PassAnalysis:
    """Everything :func:`analyse` finds in one pass.

    Attributes
    ----------
    station_id, direction, train_id
        From the pass metadata.
    axles
        Every axle, in pass order.
    wheels
        Every wheel, in pass order (axle by axle, left rail first).
    vehicles
        Every vehicle, in consist order.
    impacts
        Every impact of every wheel, in time order.
    health
        Channels and track defects.
    influence_line
        The influence line fitted from the pass (S(ξ) of pad force per newton).
    notes
        Anything uncertain about the whole pass (identity, speed), for people.
    flags
        Pass-quality flags: ``short_quiet_recording`` (less than ``min_quiet_m`` of quiet
        rail recorded before or after the train: every vehicle is ``weighing_uncertain``).
    quiet_before_m, quiet_after_m
        Travel recorded before the first axle reached the first sensor, and after the last
        axle left the last sensor [m].
    """

    station_id: str
    direction: str
    train_id: str | None
    axles: tuple[Axle, ...]
    wheels: tuple[WheelAnalysis, ...]
    vehicles: tuple[VehicleAnalysis, ...]
    impacts: tuple[Impact, ...]
    health: StationHealth
    influence_line: InfluenceLine
    notes: tuple[str, ...]
    flags: tuple[str, ...] = ()
    quiet_before_m: float = math.nan
    quiet_after_m: float = math.nan

    @property
    def n_axles(self) -> int:
        return len(self.axles)

    def wheel(self, vehicle: int, axle: int, side: str) -> WheelAnalysis:
        """The wheel with this identity (KeyError if none)."""
        for w in self.wheels:
            if (w.vehicle, w.axle, w.side) == (vehicle, axle, side):
                return w
        raise KeyError(f"no wheel vehicle {vehicle} axle {axle} {side}")


def _decimate(x: FloatArray, d: int) -> FloatArray:
    m = x.shape[1] // d
    return np.asarray(x[:, : m * d].reshape(x.shape[0], m, d).mean(axis=2))


def _quiet_recording(traj: Trajectory, q: FloatArray, end_s: float) -> tuple[float, float]:
    """Travel [m] recorded before the first axle reaches the first sensor and after the last
    axle leaves the last sensor (at the speed of those moments: the trajectory is not
    extrapolated)."""
    last = len(traj.offsets_m) - 1
    t_in = traj.time_at(float(q.min()), 0)
    t_out = traj.time_at(float(q.max()), last)
    before = float(traj.speed(t_in)) * max(t_in, 0.0)
    after = float(traj.speed(t_out)) * max(end_s - t_out, 0.0)
    return before, after


def _nominal_mismatch(
    number: int,
    idents: list[AxleIdentity],
    wheels: list[WheelAnalysis],
    total_n: float,
    tolerance: float,
) -> list[str]:
    """Notes where a vehicle's weighed load, or one of its axles', differs from the nominal
    load of the vehicle register by more than ``tolerance`` (a share of the nominal)."""
    out: list[str] = []
    nominal = idents[0].nominal_vehicle_load_n if idents else None
    if nominal is not None and abs(total_n - nominal) > tolerance * nominal:
        out.append(
            f"vehicle {number}: weighed {total_n / 1e3:.0f} kN, the register's nominal load is "
            f"{nominal / 1e3:.0f} kN ({100 * (total_n / nominal - 1):+.0f} %): a wrong consist "
            "entry, or a weighing to check"
        )
    for ident in idents:
        axle_nominal = ident.nominal_axle_load_n
        if axle_nominal is None:
            continue
        weighed = sum(w.static_load_n for w in wheels if w.axle == ident.axle)
        if abs(weighed - axle_nominal) > tolerance * axle_nominal:
            out.append(
                f"vehicle {number} axle {ident.axle}: weighed {weighed / 1e3:.0f} kN, the "
                f"register's nominal axle load is {axle_nominal / 1e3:.0f} kN "
                f"({100 * (weighed / axle_nominal - 1):+.0f} %)"
            )
    return out


def _bay(
    position_m: float, first_position_m: float, sleepers: list[int], spacing: float
) -> tuple[int, float]:
    """Sleeper bay and place in it of a station position (bays named by the lower sleeper)."""
    s = min(sleepers) + (position_m - first_position_m) / spacing
    bay = math.floor(s)
    return int(bay), float(s - bay)


def analyse(pass_: Pass, config: AnalysisConfig | None = None) -> PassAnalysis:
    """Take a recorded pass apart: axles, wheels, speed, loads, impacts, station health.

    Parameters
    ----------
    pass_
        A validated pass (:func:`detector.recording.read_pass`).
    config
        Settings; the documented defaults when omitted.

    Returns
    -------
    PassAnalysis

    Raises
    ------
    ValueError
        No axle could be found, or fewer than two working sensors on both rails.
    RecordingError
        ``inverted_load``: the loads are negative on half the channels or more.
    """
    cfg = config or AnalysisConfig()
    fs = float(pass_.sample_rate_hz)
    loads = pass_.loads()
    n = loads.shape[1]
    t_full = np.arange(n) / fs
    sensors = pass_.sensors
    rails: list[str] = [s.rail for s in sensors]
    sleepers = [s.sleeper for s in sensors]
    positions = np.array([s.position_m for s in sensors])
    direction = pass_.metadata.direction
    spacing = float(pass_.layout.sleeper_spacing_m)
    q = travel_coordinate(positions, direction)
    rail_idx = np.array([0 if r == "left" else 1 for r in rails], dtype=np.int64)
    notes: list[str] = []

    # 1. screening and axle timing on a 1 kHz-ish slow signal
    # an inverted recording is refused (inverted_load), never taken for phantom axles; a few
    # inverted channels are flagged and left out
    inverted = pass_.inverted_channels()
    screening = screen_channels(loads, pass_.samples, cfg.dead_span_ratio, inverted)
    d1 = max(1, round(fs / 1000.0))
    slow1 = _decimate(loads, d1)
    t1 = np.asarray((np.arange(slow1.shape[1]) * d1 + 0.5 * (d1 - 1)) / fs, dtype=float)
    base1 = slow1 - np.percentile(slow1, 2, axis=1)[:, None]
    timing = find_axles(
        base1,
        t1,
        q,
        rails,
        screening.responsive,
        min_prominence_n=cfg.min_axle_prominence_n,
        min_axle_spacing_m=cfg.min_axle_spacing_m,
        knot_spacing_s=cfg.speed_knot_spacing_s,
    )
    traj = timing.trajectory
    if traj.residual_m > 0.05:
        notes.append(f"axle timing residual {100 * traj.residual_m:.1f} cm: speed less certain")

    # 2. quasi-static fit on the slow signal (a sample every slow_step_m of travel)
    v_ref = max(timing.first_speed_m_s, 0.1)
    d2 = max(1, int(round(fs * cfg.slow_step_m / v_ref)))
    slow2 = _decimate(loads, d2)
    t2 = np.asarray((np.arange(slow2.shape[1]) * d2 + 0.5 * (d2 - 1)) / fs, dtype=float)
    weight2 = 1.0 - _decimate(screening.saturated.astype(float), d2)
    weight2 = (weight2 >= 1.0).astype(float)
    fit = fit_quasi_static(
        slow2,
        t2,
        q,
        rails,
        screening.responsive,
        weight2,
        traj,
        spacing,
        reach_m=cfg.influence_reach_m,
        quiet_m=cfg.quiet_m,
        near_quiet_m=cfg.near_quiet_m,
        low_response=cfg.low_response,
    )
    channels = classify_channels(
        sleepers,
        rails,
        screening,
        fit.gain,
        fit.gain_error,
        fit.offset_n,
        fit.drift_n_per_s,
        noisy_factor=cfg.noisy_factor,
        noisy_limit_n=cfg.noisy_limit_n,
        drift_limit_n_per_s=cfg.drift_limit_n_per_s,
        low_response=cfg.low_response,
        drift_error_n_per_s=fit.drift_error_n_per_s,
    )
    # impacts are seen by the channels that behave like the library's track: not a noisy one,
    # nor a low-response one (a voided or hanging sleeper's pad rings on its own; its strike
    # response is not the library's, and its neighbours see the strike)
    working = np.array([c.used and not {"noisy", "low_response"} & set(c.flags) for c in channels])

    # 3. identity
    n_ax = len(fit.offsets_m)
    consist = pass_.metadata.consist
    ids, id_notes = identify(fit.offsets_m, consist, bogie_gap_m=cfg.bogie_gap_m)
    notes.extend(id_notes)
    q_centre = 0.5 * (float(q.min()) + float(q.max()))
    centre_times = traj.times_at(q_centre)
    speeds = traj.speed(centre_times)
    axles = tuple(
        Axle(
            index=k + 1,
            vehicle=ids[k].vehicle,
            axle=ids[k].axle,
            time_s=float(centre_times[k]),
            speed_m_s=float(speeds[k]),
            offset_m=float(fit.offsets_m[k] - fit.offsets_m[0]),
        )
        for k in range(n_ax)
    )

    # the quiet recording before and after the train (docs/recording-format.md): shorter than
    # min_quiet_m, offsets and drifts are not measured and the weighing is uncertain
    quiet_before, quiet_after = _quiet_recording(traj, q, float(t_full[-1]))
    pass_flags: list[str] = []
    if min(quiet_before, quiet_after) < cfg.min_quiet_m:
        pass_flags.append("short_quiet_recording")
        notes.append(
            f"quiet recording {quiet_before:.1f} m before the train and {quiet_after:.1f} m "
            f"after it, less than the {cfg.min_quiet_m:g} m the format asks for: channel "
            "offsets and drifts not measured, wheel loads uncertain (weighing_uncertain)"
        )

    # 4. impacts on the full-rate dynamic part
    s_full = np.asarray(traj.spline(t_full))
    if np.any(np.diff(s_full) <= 0):
        s_full = np.maximum.accumulate(s_full + 1e-12 * np.arange(n))
    xi_grid, s_grid = fit.influence.sampled(0.005)
    work_idx = np.nonzero(working)[0].astype(np.int64)
    dyn = dynamic_part(
        loads,
        t_full,
        s_full,
        fit.offsets_m,
        q,
        rail_idx,
        fit.loads_n,
        fit.gain,
        fit.offset_n,
        fit.drift_n_per_s,
        xi_grid,
        s_grid,
        work_idx,
        cfg.impact_smooth_s * fs,
    )
    base_full = fit.offset_n[:, None] + fit.drift_n_per_s[:, None] * t_full[None, :]
    radius_range = wheel_radius_range(ids)
    circumference = 2 * math.pi * radius_range[:, 1]
    step = 0.01
    grid_q = np.arange(float(q.min()) - 2 * spacing, float(q.max()) + 2 * spacing + step, step)
    observable: dict[str, tuple[FloatArray, NDArray[np.bool_]]] = {}
    covered: dict[str, float] = {}
    for rail in ("left", "right"):
        sel = np.array([r == rail for r in rails]) & working
        mask = observable_mask(
            grid_q, q, sel, spacing, cfg.impact_reach_bays, cfg.impact_min_sensors
        )
        observable[rail] = (grid_q, mask)
        covered[rail] = longest_run(mask, step)
    raw, floors = find_impacts(
        loads,
        dyn,
        t_full,
        fs,
        s_full,
        fit.offsets_m,
        q,
        rails,
        sleepers,
        working,
        fit.loads_n,
        base_full,
        spacing,
        circumference,
        observable,
        reach_bays=cfg.impact_reach_bays,
        threshold_sigma=cfg.impact_threshold_sigma,
        min_dynamic_n=cfg.candidate_min_dynamic_n,
        min_sensors=cfg.impact_min_sensors,
        joint_min_n=cfg.impact_min_dynamic_n,
        joint_share=cfg.impact_joint_share,
    )

    # 5. wheel or track (detector/track.py): a place struck by most wheels of a rail is a track
    # defect only where the wheels' revolutions say so
    first_pos = float(positions[int(np.argmin(sleepers))])
    c_range = 2 * math.pi * radius_range
    attribution = attribute_clusters(
        raw,
        n_ax,
        c_range,
        fit.loads_n,
        observable,
        TrackRules(
            tolerance_m=cfg.track_defect_tolerance_m,
            min_wheels=cfg.track_defect_min_wheels,
            min_share=cfg.track_defect_min_share,
            spread=cfg.track_defect_spread,
            excess_n=cfg.track_defect_excess_n,
            load_ratio=cfg.track_defect_load_ratio,
            candidate_min_n=cfg.candidate_min_dynamic_n,
        ),
    )
    at_defect = attribution.at_track

    def _who(w: int) -> tuple[int, int, str]:
        ident_w = ids[w // 2]
        rail_w = ("left", "right")[w % 2]
        return (ident_w.vehicle, ident_w.axle, side_of(rail_w, ident_w.orientation, direction))

    track_defects: list[TrackDefect] = []
    for cl in attribution.clusters:
        pos = float(station_position(cl.q_m, positions, direction))
        bay, frac = _bay(pos, first_pos, sleepers, spacing)
        if cl.kind != "track":
            notes.append(
                f"{len(cl.members)} wheels on the {cl.rail} rail strike near {pos:.2f} m (bay "
                f"{bay}): not a track defect, {cl.why}"
            )
            continue
        strikes = [i for w in cl.track_wheels for i in cl.members[w]]
        qm = float(np.median([raw[i].q_m for i in strikes]))
        pos = float(station_position(qm, positions, direction))
        bay, frac = _bay(pos, first_pos, sleepers, spacing)
        mean_dyn = float(np.mean([raw[i].dynamic_pad_n for i in strikes]))
        contact = [raw[i].contact_n for i in strikes]
        n_struck = len(cl.track_wheels)
        text = (
            f"{n_struck} of {n_ax} wheels on the {cl.rail} rail strike at {pos:.2f} m (bay "
            f"{bay}, {frac:.2f}) with {np.mean(contact) / 1e3:.0f} kN contact force: a track "
            "defect at the station (dipped weld, joint or rail damage), not wheel defects"
        )
        if cl.unseparated:
            text += f"; {len(cl.unseparated)} wheel(s) struck it harder and cannot be judged there"
        track_defects.append(
            TrackDefect(
                rail=cl.rail,
                position_m=pos,
                bay=bay,
                bay_fraction=frac,
                wheels_struck=n_struck,
                wheels_on_rail=n_ax,
                mean_dynamic_pad_force_n=mean_dyn,
                description=text,
                wheels=tuple(_who(w) for w in cl.track_wheels),
                mean_contact_force_n=float(np.mean(contact)),
                max_contact_force_n=float(np.max(contact)),
                unseparated=tuple(_who(w) for w in sorted(cl.unseparated)),
            )
        )

    impacts_by_wheel: dict[int, list[Impact]] = {}
    all_impacts: list[Impact] = []
    for i, r in enumerate(raw):
        if i not in at_defect and not (
            r.attributed and r.dynamic_pad_n >= cfg.impact_min_dynamic_n
        ):
            continue  # a bogie-mate's strike heard through the rail, or too weak
        pos = float(station_position(r.q_m, positions, direction))
        bay, frac = _bay(pos, first_pos, sleepers, spacing)
        static = float(fit.loads_n[r.wheel // 2, r.wheel % 2])
        imp = Impact(
            time_s=r.time_s,
            rail=r.rail,
            position_m=pos,
            bay=bay,
            bay_fraction=frac,
            peak_pad_force_n=r.peak_pad_n,
            dynamic_pad_force_n=r.dynamic_pad_n,
            contact_force_n=r.contact_n,
            dynamic_ratio=r.contact_n / static if static > 0 else math.inf,
            sensors_seeing=r.sensors_seeing,
            observable=r.observable,
            track_defect=i in at_defect,
            signature=r.signature,
        )
        impacts_by_wheel.setdefault(r.wheel, []).append(imp)
        all_impacts.append(imp)
    all_impacts.sort(key=lambda x: x.time_s)

    # 6. wheels
    wheels: list[WheelAnalysis] = []
    for k in range(n_ax):
        ident: AxleIdentity = ids[k]
        for ri, rail in enumerate(("left", "right")):
            own = sorted(impacts_by_wheel.get(2 * k + ri, []), key=lambda x: x.time_s)
            reasons: list[str] = []
            if covered[rail] < circumference[k]:
                reasons.append(
                    f"revolution not covered: {covered[rail]:.2f} m of the zone observable on "
                    f"the {rail} rail, the wheel's circumference is up to "
                    f"{circumference[k]:.2f} m"
                )
            wheel_own = [x for x in own if not x.track_defect]
            # an impact too few sensors saw says nothing of the defect's size; the wheel is
            # still judged by another strike of its revolution that enough sensors saw
            seen_well = any(x.observable for x in wheel_own)
            for x in wheel_own:
                if not x.observable and not seen_well:
                    reasons.append(
                        f"impact at t = {x.time_s:.4f} s (bay {x.bay}) seen by only "
                        f"{x.sensors_seeing} working sensor(s)"
                    )
            defect: DefectType = "healthy"
            if wheel_own:
                defect = "unclassified"
                strongest = max(x.contact_force_kn for x in wheel_own)
                reasons.append(
                    f"{len(wheel_own)} impact(s), up to {strongest:.0f} kN estimated contact "
                    "force: not yet classified (library match to come)"
                )
            if 2 * k + ri in attribution.unseparated:
                reasons.append(attribution.unseparated[2 * k + ri])
            if ident.unreconciled:
                reasons.append(ident.unreconciled)
            if ident.orientation == "unknown":
                reasons.append("vehicle orientation unknown: side and axle number assumed")
            level: Level = "ok" if not reasons else "unknown"
            wheels.append(
                WheelAnalysis(
                    vehicle=ident.vehicle,
                    vehicle_id=ident.vehicle_id,
                    vehicle_type=ident.vehicle_type,
                    axle=ident.axle,
                    side=side_of(rail, ident.orientation, direction),
                    rail=rail,
                    axle_index=k + 1,
                    speed_m_s=float(speeds[k]),
                    static_load_n=float(fit.loads_n[k, ri]),
                    static_load_error_n=float(fit.load_error_n[k, ri]),
                    covered_m=covered[rail],
                    circumference_m=float(circumference[k]),
                    impacts=tuple(own),
                    defect_type=defect,
                    level=level,
                    reasons=tuple(reasons),
                    wheel_radius_m=ident.wheel_radius_m,
                )
            )

    # 7. vehicles
    vehicles: list[VehicleAnalysis] = []
    for number in sorted({i.vehicle for i in ids}):
        ws = [w for w in wheels if w.vehicle == number]
        ident = next(i for i in ids if i.vehicle == number)
        m_ax = ident.n_axles
        total = sum(w.static_load_n for w in ws)
        left = sum(w.static_load_n for w in ws if w.side == "left")
        a_end = sum(w.static_load_n for w in ws if w.axle <= m_ax // 2)
        limit = m_ax * cfg.axle_load_limit_n.get(
            ident.vehicle_type, cfg.axle_load_limit_n["unknown"]
        )
        lr = (2 * left - total) / total if total > 0 else 0.0
        fr = (2 * a_end - total) / total if total > 0 else 0.0
        over = total > limit * (1 + cfg.overload_tolerance)
        flags = []
        if over:
            flags.append("overloaded")
        if abs(lr) > cfg.imbalance_limit:
            flags.append("left_right_imbalance")
        if abs(fr) > cfg.imbalance_limit:
            flags.append("front_rear_imbalance")
        if pass_flags:
            flags.append("weighing_uncertain")
        mismatch = _nominal_mismatch(
            number, [i for i in ids if i.vehicle == number], ws, total, cfg.nominal_load_tolerance
        )
        if mismatch:
            flags.append("nominal_load_mismatch")
            notes.extend(mismatch)
        vehicles.append(
            VehicleAnalysis(
                vehicle=number,
                vehicle_id=ident.vehicle_id,
                vehicle_type=ident.vehicle_type,
                orientation=ident.orientation,
                axles=m_ax,
                total_load_n=total,
                left_load_n=left,
                right_load_n=total - left,
                a_end_load_n=a_end,
                b_end_load_n=total - a_end,
                left_right_imbalance=lr,
                front_rear_imbalance=fr,
                load_limit_n=limit,
                overloaded=over,
                flags=tuple(flags),
                nominal_load_n=ident.nominal_vehicle_load_n,
            )
        )

    return PassAnalysis(
        station_id=pass_.metadata.station_id,
        direction=direction,
        train_id=pass_.metadata.train_id,
        axles=axles,
        wheels=tuple(wheels),
        vehicles=tuple(vehicles),
        impacts=tuple(all_impacts),
        health=StationHealth(
            channels=channels, track_defects=tuple(track_defects), noise_floor_n=floors
        ),
        influence_line=fit.influence,
        notes=tuple(notes),
        flags=tuple(pass_flags),
        quiet_before_m=quiet_before,
        quiet_after_m=quiet_after,
    )
