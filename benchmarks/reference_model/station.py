"""A whole train over the instrumented zone: per-wheel runs superposed on the linear track.

Each wheel runs alone on its rail's modal track (its contact nonlinear, the track linear) from
static equilibrium 3 m before the first sensor to 3 m past the last; outside that window it
loads the sensors quasi-statically (its static load × the exact static pad influence line of
the same model, which equals the run's state at its start by construction); over the run's last
0.5 m the run is blended back into the quasi-static load (raised cosine). The wheels' pad loads
add up. Neglected: the wheels' dynamic interaction through the rail (a neighbour's strike
moving another wheel's contact) — the project's station couples whole bogies instead.

Station frame as in docs/station.md: K = 10 instrumented sleepers on both rails, sleeper 1 at
track position 0, spacing 0.5435 m, 10 kHz, direction ``increasing``, the first axle 10 bays
before the zone at the first sample and the last 10 bays past it at the end. Vehicles run
A end leading, so a wheel's side is its rail. The sensors (gain error, offset, drift, noise)
are the project's own model, :func:`benchmarks.reference_model.recording.add_sensor_effects`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .params import TrackParams, VehicleParams
from .profile import Defect
from .track import ModalTrack, cached
from .wheel import simulate

FloatArray = NDArray[np.float64]
RAILS = ("left", "right")

VEHICLE_KINDS: dict[str, dict[str, float]] = {
    # freight: gondola 12-132 on 18-100 bogies; passenger: 24.5 m coach on 2.4 m bogies
    # (the figures of docs/station.md's vehicle table)
    "freight": {"length": 13.92, "centres": 8.65, "wheelbase": 1.85},
    "passenger": {"length": 24.537, "centres": 17.0, "wheelbase": 2.4},
}
FIRST_SENSOR = 11
"""Model sleeper index of station sleeper 1 (the model has 32: 11 before, 11 after the zone)."""
WINDOW_M = 3.0
"""Dynamic run from this far before the first sensor to this far past the last [m]."""
BLEND_M = 0.5
MARGIN_BAYS = 3
"""Strikes listed in the truth: from this many bays before the zone to as many past it."""


@dataclass
class WagonSpec:
    """One vehicle: type, wheel load, left/right ratio, radii by axle, defects by (axle, side)."""

    vehicle_type: str
    load_kn: float
    left_right_ratio: float = 1.0
    radii_m: tuple[float, ...] = (0.4785,) * 4
    defects: dict[tuple[int, str], Defect] = field(default_factory=dict)
    vehicle_id: str | None = None


@dataclass
class PassSpec:
    """A pass of the second model's test set (constant speed)."""

    name: str
    seed: int
    speed_kmh: float
    wagons: list[WagonSpec]
    track_factor: float = 1.0
    noise_kn: float = 0.8
    gain_error: float = 0.03
    offset_kn: float = 0.3
    drift_kn_per_s: float = 0.1
    sleepers: int = 10
    sleeper_spacing_m: float = 0.5435
    sample_rate_hz: float = 10_000.0
    lead_in_bays: float = 10.0
    dt_s: float = 2e-5


@dataclass
class TrainWheel:
    vehicle: int
    axle: int
    side: str
    vehicle_type: str
    behind_m: float  # behind the first axle
    load_n: float
    radius_m: float
    defect: Defect | None


def layout(spec: PassSpec) -> list[TrainWheel]:
    """Every wheel of the train, A end leading, the first axle at ``behind_m`` = 0."""
    out, front = [], 0.0
    first: float | None = None
    for v, w in enumerate(spec.wagons, start=1):
        kind = VEHICLE_KINDS[w.vehicle_type]
        axles = []
        for bogie in (-1.0, 1.0):
            centre = 0.5 * kind["length"] + 0.5 * bogie * kind["centres"]
            axles += [centre - 0.5 * kind["wheelbase"], centre + 0.5 * kind["wheelbase"]]
        for a, pos in enumerate(axles, start=1):
            behind = front + pos
            if first is None:
                first = behind
            for side in RAILS:
                share = w.left_right_ratio / (1 + w.left_right_ratio)
                load = 2e3 * w.load_kn * (share if side == "left" else 1 - share)
                out.append(
                    TrainWheel(
                        vehicle=v,
                        axle=a,
                        side=side,
                        vehicle_type=w.vehicle_type,
                        behind_m=behind - first,
                        load_n=load,
                        radius_m=w.radii_m[a - 1],
                        defect=w.defects.get((a, side)),
                    )
                )
        front += kind["length"]
    return out


@dataclass
class Synthesis:
    """True pad loads by rail (samples, sleepers) [N], the wheels' truth, the run statistics."""

    spec: PassSpec
    pads: dict[str, FloatArray]
    wheels: list[dict[str, Any]]
    consist: list[dict[str, Any]]
    stats: dict[str, Any]

    @property
    def n_samples(self) -> int:
        return int(self.pads["left"].shape[0])


def _ramp_up(n: int) -> FloatArray:
    return 0.5 * (1 - np.cos(np.pi * (np.arange(n) + 0.5) / max(n, 1)))


def synthesise(spec: PassSpec) -> Synthesis:
    """The true pad loads of the pass and the truth of every wheel."""
    import time

    t_cpu = time.process_time()
    params = TrackParams(sleeper_spacing=spec.sleeper_spacing_m).scaled(spec.track_factor)
    track: ModalTrack = cached(params)
    l_sl, fs, v = spec.sleeper_spacing_m, spec.sample_rate_hz, spec.speed_kmh / 3.6
    zone = (spec.sleepers - 1) * l_sl
    lead = spec.lead_in_bays * l_sl
    wheels = layout(spec)
    duration = (zone + 2 * lead + wheels[-1].behind_m) / v
    n = int(math.floor(duration * fs)) + 1
    t = np.arange(n) / fs
    sensors = list(range(FIRST_SENSOR, FIRST_SENSOR + spec.sleepers))
    x_first = float(track.sleeper_x[FIRST_SENSOR])
    out_every = int(round(1.0 / (fs * spec.dt_s)))
    pads = {rail: np.zeros((n, spec.sleepers)) for rail in RAILS}
    truth = []
    simulated = 0.0
    for w in wheels:
        u = -lead - w.behind_m + v * t  # travel coordinate, 0 at sleeper 1
        x = x_first + u
        qs = w.load_n * np.stack(
            [np.interp(x, track.x, track.static_pad[:, j], left=0, right=0) for j in sensors],
            axis=1,
        )
        ia = int(np.searchsorted(u, -WINDOW_M))
        ib = int(np.searchsorted(u, zone + WINDOW_M))
        run = None
        if ib - ia > 2:
            run = simulate(
                track,
                sensors,
                VehicleParams(static_load=w.load_n),
                w.radius_m,
                w.defect,
                float(x[ia]),
                float(x[ib - 1] - x[ia]),
                v,
                psi_start=float(v * t[ia] / w.radius_m),
                dt=spec.dt_s,
                out_every=out_every,
            )
            simulated += (ib - ia) / fs
            m = min(ib - ia, len(run.force))
            dyn = run.pads[:m]
            nb = min(m, int(BLEND_M / v * fs))
            blend = np.zeros(m)
            blend[m - nb :] = _ramp_up(nb)
            qs[ia : ia + m] = dyn * (1 - blend[:, None]) + qs[ia : ia + m] * blend[:, None]
        pads[w.side] += qs
        truth.append(_truth(spec, w, v, lead, zone, ia, run))
    consist = [
        {
            "vehicle_id": wg.vehicle_id or f"REF-{spec.seed}-{i}",
            "vehicle_type": wg.vehicle_type,
            "orientation": "a_end_leading",
            "axles": 4,
        }
        for i, wg in enumerate(spec.wagons, start=1)
    ]
    stats = {
        "wheels": len(wheels),
        "simulated_s": simulated,
        "cpu_s": time.process_time() - t_cpu,
        "modes": len(track.lam),
    }
    return Synthesis(spec, pads, truth, consist, stats)


def _truth(
    spec: PassSpec, w: TrainWheel, v: float, lead: float, zone: float, ia: int, run: Any
) -> dict[str, Any]:
    d = w.defect
    fs, l_sl = spec.sample_rate_hz, spec.sleeper_spacing_m
    entry: dict[str, Any] = {
        "vehicle": w.vehicle,
        "axle": w.axle,
        "side": w.side,
        "rail": w.side,
        "vehicle_type": w.vehicle_type,
        "defect_type": "healthy" if d is None else d.kind,
        "height_mm": 0.0,
        "length_mm": 0.0,
        "angular_position_deg": 0.0,
        "wheel_radius_m": w.radius_m,
        "wheel_load_kn": w.load_n / 1e3,
        "zone_speed_kmh": spec.speed_kmh,
        "impacts": [],
    }
    if d is None:
        return entry
    entry.update(
        height_mm=1e3 * d.depth(w.radius_m),
        length_mm=1e3 * d.length,
        angular_position_deg=math.degrees(d.angle) % 360.0,
    )
    if d.kind == "flat":
        entry["flat_shape"] = d.shape
    circumference = 2 * math.pi * w.radius_m
    margin = MARGIN_BAYS * l_sl
    k = 0
    while True:
        s = w.radius_m * (d.angle % (2 * math.pi)) + k * circumference  # rolled distance
        k += 1
        u = -lead - w.behind_m + s
        if u > zone + margin:
            break
        if u < -margin:
            continue
        t_imp = s / v
        bay = math.floor(u / l_sl) + 1
        hit: dict[str, Any] = {
            "time_s": t_imp,
            "position_m": u,
            "bay": bay,
            "bay_fraction": u / l_sl - (bay - 1),
            "in_zone": 0.0 <= u <= zone,
            "contact_force_kn": None,
        }
        if run is not None:
            j = round(t_imp * fs) - ia
            quarter = int(0.25 * circumference / v * fs)
            lo, hi = max(0, j - quarter), min(len(run.force), j + quarter)
            if hi > lo:
                hit["contact_force_kn"] = float(run.force[lo:hi].max()) / 1e3
        entry["impacts"].append(hit)
    return entry
