"""Pass analysis: every axle and wheel of a recorded train, its speed, load and impacts, and the
station's own health. :func:`analyse` is the entry point (pure: a :class:`~detector.passes.Pass`
in, a :class:`PassAnalysis` out, no I/O). docs/detector.md describes the method and every field.

SI units inside (N, m, s, m/s); properties named ``*_kn``, ``*_kmh``, ``*_mm`` give edge units.
Vocabulary (DESIGN.md): wheel ``side`` in the vehicle's frame (looking towards its A end, axles
1…n from the A end), ``rail`` in the track's frame (looking towards increasing position).

The settings and the result dataclasses live in detector.analysis_types; this module holds the
pipeline and re-exports them.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from detector.analysis_types import (
    GRAVITY,
    AnalysisConfig,
    Axle,
    Impact,
    PassAnalysis,
    StationHealth,
    TrackDefect,
    VehicleAnalysis,
    WheelAnalysis,
)
from detector.axles import AxleIdentity, find_axles, identify, side_of
from detector.health import classify_channels, screen_channels
from detector.impacts import dynamic_part, find_impacts, longest_run, observable_mask
from detector.passes import Pass
from detector.rules import DefectType, Level
from detector.speed import Trajectory, station_position, travel_coordinate
from detector.track import TrackRules, attribute_clusters
from detector.weigh import fit_quasi_static

__all__ = [
    "GRAVITY",
    "NOMINAL_RADIUS_M",
    "WORN_RADIUS_M",
    "AnalysisConfig",
    "Axle",
    "Impact",
    "PassAnalysis",
    "StationHealth",
    "TrackDefect",
    "VehicleAnalysis",
    "WheelAnalysis",
    "analyse",
    "wheel_radius_range",
]

FloatArray = NDArray[np.float64]

NOMINAL_RADIUS_M = {"freight": 0.4785, "passenger": 0.4785, "locomotive": 0.525, "unknown": 0.55}
"""Largest (new) wheel radius by vehicle type [m]: the revolution the zone must cover."""
WORN_RADIUS_M = {"freight": 0.43, "passenger": 0.43, "locomotive": 0.47, "unknown": 0.40}
"""Smallest (worn) wheel radius by vehicle type [m]: with the largest, the range of a wheel's
rolling circumference, at which its own strikes repeat (detector/track.py)."""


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
