"""The virtual wayside station: a whole train over an instrumented zone, with its ground truth.

:func:`synthesise` turns a :class:`~simulator.scenario.Scenario` into the pad loads that the
sensors of K consecutive sleepers on both rails record while the train passes, plus the truth
(every wheel, its defect, where and when its impacts happen). Pure numerics: it returns arrays
and plain data; ``scalewatch synth`` writes them as a recorded pass (docs/station.md).

How (docs/station.md, "Method"):

- The track is linear; only the contacts are not. Each bogie is run on its own, its wheels
  coupled through the track (and a shared frame for a two-axle bogie), as a short case over the
  zone: its leading wheel starts from static equilibrium ``margin_bays`` before the first
  sensor, its trailing wheel ends ``margin_bays`` past the last. The bogies' pad loads add up on
  the sensors (bogie superposition, tested within 3 % of a coupled run of two neighbouring
  bogies).
- Each rail is run separately (the model is one rail); a wheel runs on the rail on its side.
- Outside its dynamic window a bogie loads the sensors quasi-statically: wheel load times the
  static influence line of the pad (the same track model, solved once per rail), blended into
  the dynamic run over a short ramp at each end of the window.
- Each bogie runs at a constant speed, the train's speed at the time the bogie's centre passes
  the zone's centre (the speed profile is a constant acceleration).
- Bogie runs go to a process pool.

The simulator is called in one place only: :func:`run_case`.

The train and its kinematics are in simulator.station_train, the track models of the rails in
simulator.station_track, the bogie runs in simulator.station_runs; this module puts the runs
together into the pass (and its sensors and truth), and re-exports their public names.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from simulator.scenario import Scenario, StationSpec, flat_depth_m
from simulator.station_runs import (
    BogieJob,
    BogieRun,
    coupled_groups,
    plan_jobs,
    prepare_tracks,
    run_case,
    run_jobs,
)
from simulator.station_track import (
    END_MARGIN_BAYS,
    RAILS,
    ROUGHNESS_LEVELS,
    RailTrack,
    build_rail_track,
    influence_lines,
    quasi_static,
)
from simulator.station_train import (
    Kinematics,
    TrainLayout,
    TrainWheel,
    layout_train,
    rail_of,
)

__all__ = [
    "END_MARGIN_BAYS",
    "RAILS",
    "RAMP_FRACTION",
    "ROUGHNESS_LEVELS",
    "BogieJob",
    "BogieRun",
    "Channel",
    "Kinematics",
    "RailTrack",
    "StationResult",
    "TrainLayout",
    "TrainWheel",
    "apply_sensors",
    "build_rail_track",
    "coupled_groups",
    "influence_lines",
    "layout_train",
    "plan_jobs",
    "prepare_tracks",
    "quasi_static",
    "rail_of",
    "run_case",
    "run_jobs",
    "station_position",
    "synthesise",
]

FloatArray = NDArray[np.float64]
RAMP_FRACTION = 0.5  # of the margin: length of the blend from quasi-static to dynamic


# --- the result ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Channel:
    sleeper: int
    rail: str
    position_m: float


@dataclass
class StationResult:
    """Everything a synthetic pass needs, as arrays and plain data (docs/station.md)."""

    scenario: Scenario
    channels: tuple[Channel, ...]  # every sensor recorded in the pass
    sample_rate_hz: float
    loads_n: FloatArray  # (channels, samples): what the sensors record [N]
    true_loads_n: FloatArray  # (channels, samples): the pad loads without sensor effects [N]
    consist: tuple[dict[str, Any], ...]
    wheels: list[dict[str, Any]]  # ground truth per wheel, with its impacts
    sensor_truth: list[dict[str, Any]]  # gain, offset, drift, dead, saturated per sensor
    speed_kmh: float | None  # constant speed, else None
    stats: dict[str, Any] = field(default_factory=dict)

    @property
    def n_samples(self) -> int:
        return int(self.loads_n.shape[1])

    @property
    def time_s(self) -> FloatArray:
        return np.arange(self.n_samples) / self.sample_rate_hz

    def truth(self) -> dict[str, Any]:
        """The full ground truth as JSON-ready data (``--truth-json``)."""
        return {
            "scenario": self.scenario.name,
            "seed": self.scenario.seed,
            "speed_kmh": self.speed_kmh,
            "sample_rate_hz": self.sample_rate_hz,
            "direction": self.scenario.station.direction,
            "consist": list(self.consist),
            "wheels": self.wheels,
            "sensors": self.sensor_truth,
            "stats": self.stats,
        }


def _ramp(n: int, length: int) -> FloatArray:
    """Weights 0 → 1 → 0 over n samples, raised-cosine ramps of ``length`` at both ends."""
    w = np.ones(n)
    length = max(1, min(length, n // 2))
    r = 0.5 * (1 - np.cos(np.pi * (np.arange(length) + 0.5) / length))
    w[:length] = r
    w[n - length :] = r[::-1]
    return w


def synthesise(
    scenario: Scenario,
    *,
    workers: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> StationResult:
    """Run the scenario's train over its station; the loads and the truth.

    ``workers`` overrides ``scenario.numerics.workers`` (processes for the bogie runs).
    """
    started = time.perf_counter()
    station, num = scenario.station, scenario.numerics
    fs = station.sample_rate_hz
    l_sl = station.sleeper_spacing_m
    zone = station.zone_length_m
    seeds = np.random.SeedSequence(scenario.seed).spawn(3)
    rng_angles, rng_sensors = np.random.default_rng(seeds[0]), np.random.default_rng(seeds[1])
    train = layout_train(scenario, rng_angles)
    lead_in = station.lead_in_bays * l_sl
    v0 = scenario.speed.speed_kmh / 3.6
    kin = Kinematics(u0=-lead_in, v0=v0, a=scenario.speed.acceleration_m_s2)
    end_u = zone + lead_in + train.length_m
    duration = kin.time_at(end_u)
    n_samples = int(math.floor(duration * fs)) + 1
    t = np.arange(n_samples) / fs
    front_u = kin.position(t)

    bogie_base = max(
        max(w.behind_m for w in train.wheels if w.bogie in g)
        - min(w.behind_m for w in train.wheels if w.bogie in g)
        for g in coupled_groups(train, num.couple_gap_m)
    )
    tracks = {rail: build_rail_track(scenario, rail, bogie_base, scenario.seed) for rail in RAILS}
    jobs = plan_jobs(scenario, train, kin, tracks, n_samples)
    sleepers = {rail: tracks[rail].sensor_model_sleepers for rail in RAILS}
    runs = run_jobs(jobs, sleepers, workers or num.workers, progress)

    k = station.sleepers
    pads = {rail: np.zeros((n_samples, k)) for rail in RAILS}
    margin_m = num.margin_bays * l_sl
    monotone = bool(np.all(np.diff(front_u) >= 0))
    for run in runs:
        job, rt = run.job, tracks[run.job.rail]
        out = pads[job.rail]
        n = min(len(run.pads), n_samples - job.first_sample)
        lo = max(0, -job.first_sample)
        sl = slice(job.first_sample + lo, job.first_sample + n)
        static_window = np.zeros((sl.stop - sl.start, k))
        for i in job.wheels:
            w = train.wheels[i]
            x = rt.first_sensor_x + front_u - w.behind_m
            # the wheel loads the sensors only while it is on the model track
            a, b = 0, n_samples
            if monotone:
                a = int(np.searchsorted(x, rt.influence_x[0], side="left"))
                b = int(np.searchsorted(x, rt.influence_x[-1], side="right"))
            out[a:b] += w.load_n * quasi_static(rt, x[a:b])
            static_window += w.load_n * quasi_static(rt, x[sl])
        # inside the dynamic window the run takes over over raised-cosine ramps
        ramp = _ramp(n, int(RAMP_FRACTION * margin_m / job.speed * fs))[lo:n, None]
        out[sl] += ramp * (run.pads[lo:n] - static_window)

    truth_wheels = _wheel_truth(scenario, train, kin, runs, tracks)
    channels, loads, true_loads, sensor_truth = apply_sensors(scenario, pads, t, rng_sensors)
    wall = time.perf_counter() - started
    stats = {
        "bogie_runs": len(runs),
        "wall_time_s": wall,
        "run_time_s": sum(r.wall_s for r in runs),
        "run_cpu_s": sum(r.cpu_s for r in runs),
        "simulated_s": sum(r.job.case.solver.duration for r in runs),
        "wheels": len(train.wheels),
    }
    const = scenario.speed.acceleration_m_s2 == 0
    return StationResult(
        scenario=scenario,
        channels=channels,
        sample_rate_hz=fs,
        loads_n=loads,
        true_loads_n=true_loads,
        consist=train.consist,
        wheels=truth_wheels,
        sensor_truth=sensor_truth,
        speed_kmh=scenario.speed.speed_kmh if const else None,
        stats=stats,
    )


def station_position(station: StationSpec, u: float) -> float:
    """Station track position of travel coordinate u (0 at the first sensor met)."""
    return u if station.direction == "increasing" else station.zone_length_m - u


def _wheel_truth(
    scenario: Scenario,
    train: TrainLayout,
    kin: Kinematics,
    runs: Sequence[BogieRun],
    tracks: dict[str, RailTrack],
) -> list[dict[str, Any]]:
    station = scenario.station
    l_sl = station.sleeper_spacing_m
    zone = station.zone_length_m
    margin = scenario.numerics.margin_bays * l_sl
    fs = station.sample_rate_hz
    where: dict[int, tuple[BogieRun, int]] = {}
    for run in runs:
        for j, i in enumerate(run.job.wheels):
            where[i] = (run, j)
    out = []
    for i, w in enumerate(train.wheels):
        d = w.defect
        entry: dict[str, Any] = {
            "vehicle": w.vehicle,
            "axle": w.axle,
            "side": w.side,
            "rail": w.rail,
            "vehicle_type": w.vehicle_type,
            "defect_type": "healthy" if d is None else d.type,
            "height_mm": 0.0,
            "length_mm": 0.0,
            "angular_position_deg": 0.0,
            "wheel_radius_m": w.radius_m,
            "wheel_load_kn": w.load_n / 1e3,
            "zone_speed_kmh": None,
            "impacts": [],
        }
        run_j = where.get(i)
        if run_j is not None:
            entry["zone_speed_kmh"] = run_j[0].job.speed * 3.6
        if d is not None:
            height = (
                d.height_mm
                if d.type == "scale"
                else 1e3 * flat_depth_m(d.length_mm * 1e-3, w.radius_m, d.shape)
            )
            entry.update(
                height_mm=height,
                length_mm=d.length_mm,
                angular_position_deg=math.degrees(w.angle_rad) % 360.0,
            )
            if d.type == "flat":
                entry["flat_shape"] = d.shape
            u_w0 = kin.u0 - w.behind_m
            circumference = 2 * math.pi * w.radius_m
            u = u_w0 + w.radius_m * w.angle_rad
            while u <= zone + margin:
                if u >= -margin:
                    t_imp = kin.time_at(u + w.behind_m)
                    p = station_position(station, u)
                    bay = math.floor(p / l_sl) + 1
                    hit: dict[str, Any] = {
                        "time_s": t_imp,
                        "position_m": p,
                        "bay": bay,
                        "bay_fraction": p / l_sl - (bay - 1),
                        "in_zone": 0.0 <= u <= zone,
                        "contact_force_kn": None,
                    }
                    if run_j is not None:
                        run, j = run_j
                        k = round(t_imp * fs) - run.job.first_sample
                        quarter = int(0.25 * circumference / run.job.speed * fs)
                        lo, hi = max(0, k - quarter), min(len(run.normal_force), k + quarter)
                        if hi > lo:
                            hit["contact_force_kn"] = float(run.normal_force[lo:hi, j].max()) / 1e3
                    entry["impacts"].append(hit)
                u += circumference
        out.append(entry)
    del tracks
    return out


def apply_sensors(
    scenario: Scenario,
    pads: dict[str, FloatArray],
    t: FloatArray,
    rng: np.random.Generator,
) -> tuple[tuple[Channel, ...], FloatArray, FloatArray, list[dict[str, Any]]]:
    """Sensor effects on the pad loads: gain error, offset and drift, noise, dead, saturated."""
    station = scenario.station
    spec = station.sensors
    dead: dict[tuple[int, str], str] = {(c.sleeper, c.rail): c.mode for c in spec.dead}
    saturated: dict[tuple[int, str], float] = {
        (c.sleeper, c.rail): c.limit_kn * 1e3 for c in spec.saturated
    }
    channels, loads, true_loads, truth = [], [], [], []
    for s in range(1, station.sleepers + 1):
        for rail in RAILS:
            true = pads[rail][:, s - 1]
            gain = 1.0 + spec.gain_error * float(rng.standard_normal())
            offset = 1e3 * spec.offset_kn * float(rng.standard_normal())
            drift = 1e3 * spec.drift_kn_per_s * float(rng.standard_normal())
            noise = 1e3 * spec.noise_kn * rng.standard_normal(len(t))
            mode = dead.get((s, rail))
            measured = (0.0 if mode else gain) * true + offset + drift * t + noise
            limit = saturated.get((s, rail))
            if limit is not None:
                measured = np.clip(measured, -limit, limit)
            truth.append(
                {
                    "sleeper": s,
                    "rail": rail,
                    "gain": gain,
                    "offset_kn": offset / 1e3,
                    "drift_kn_per_s": drift / 1e3,
                    "noise_kn": spec.noise_kn,
                    "dead": mode,
                    "saturation_kn": None if limit is None else limit / 1e3,
                    "recorded": mode != "absent",
                }
            )
            if mode == "absent":
                continue
            channels.append(Channel(s, rail, (s - 1) * station.sleeper_spacing_m))
            loads.append(measured)
            true_loads.append(true)
    return tuple(channels), np.array(loads), np.array(true_loads), truth
