"""Pass analysis: its settings and what it finds.

:class:`AnalysisConfig` (the settings of :func:`detector.analysis.analyse`, docs/detector.md)
and the results, all in one :class:`PassAnalysis`: every :class:`Axle`, every wheel
(:class:`WheelAnalysis`, with its strikes, :class:`Impact`), every vehicle's weighing
(:class:`VehicleAnalysis`) and the station's health (:class:`StationHealth`, with the defects of
the track itself, :class:`TrackDefect`). Part of :mod:`detector.analysis`, which re-exports
them.

SI units inside (N, m, s, m/s); properties named ``*_kn``, ``*_kmh``, ``*_mm`` give edge units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from detector.health import ChannelHealth
from detector.impacts import ImpactSignature
from detector.rules import DefectType, Level
from detector.weigh import InfluenceLine

GRAVITY = 9.80665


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
