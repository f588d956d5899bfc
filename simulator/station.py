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
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse.linalg as spla
from numpy.typing import NDArray

from simulator.params import (
    AxleParams,
    BogieFrame,
    Case,
    ContactParams,
    Defect,
    DippedWeld,
    FlatDefect,
    Roughness,
    ScaleDefect,
    SolverParams,
    SupportChange,
    TrackParams,
    VehicleParams,
    WheelParams,
)
from simulator.results import Result
from simulator.scenario import (
    VEHICLE_TYPES,
    DefectSpec,
    Scenario,
    StationSpec,
    flat_depth_m,
)

FloatArray = NDArray[np.float64]
RAILS = ("left", "right")
END_MARGIN_BAYS = 6  # sleepers of model track beyond the farthest wheel (the solver needs 5)
RAMP_FRACTION = 0.5  # of the margin: length of the blend from quasi-static to dynamic
ROUGHNESS_LEVELS = {"low": 4.032e-7, "high": 1.080e-6}


def run_case(case: Case, sensor_sleepers: Sequence[int] | None = None) -> Result:
    """Run one case: the only place the station calls the simulator — the fast path, which
    tests/test_fast_path.py validates against the full model (coupled bogies included).
    ``sensor_sleepers`` (model sleeper numbers from 1): record only those pads (the others
    come out as 0)."""
    from simulator.fast import simulate

    return simulate(case, record_sleepers=sensor_sleepers)


# --- the train -------------------------------------------------------------------------------


@dataclass(frozen=True)
class TrainWheel:
    """One wheel of the train, in both frames, with its defect."""

    vehicle: int  # 1 = first to pass
    vehicle_type: str
    axle: int  # 1…n from the vehicle's A end
    side: str  # vehicle frame, looking towards the A end
    rail: str  # track frame, looking towards increasing position
    behind_m: float  # distance behind the train's leading axle, along the travel
    radius_m: float
    load_n: float
    bogie: int  # index of its bogie in the train
    defect: DefectSpec | None
    angle_rad: float  # defect centre's angle from the contact point at the first sample


@dataclass(frozen=True)
class TrainLayout:
    wheels: tuple[TrainWheel, ...]
    consist: tuple[dict[str, Any], ...]
    n_bogies: int
    length_m: float  # leading to last axle


def rail_of(side: str, orientation: str, direction: str) -> str:
    """Track rail of a wheel side: looking along the travel, A-end-leading keeps the vehicle's
    sides; travelling towards decreasing position swaps the track's."""
    same = (orientation == "a_end_leading") == (direction == "increasing")
    return side if same else ("right" if side == "left" else "left")


def layout_train(scenario: Scenario, rng: np.random.Generator) -> TrainLayout:
    """Every wheel of the scenario's train: position, rail, load, radius, defect."""
    train = scenario.expanded_train()
    direction = scenario.station.direction
    wheels: list[TrainWheel] = []
    consist: list[dict[str, Any]] = []
    front = 0.0  # distance of the current vehicle's leading coupler behind the train's first
    first_axle: float | None = None
    n_vehicle = 0
    n_bogie = 0
    for spec in train.vehicles:
        kind = VEHICLE_TYPES[spec.type]
        for copy in range(spec.count):
            n_vehicle += 1
            positions = kind.axle_positions()  # behind the A end
            if spec.orientation == "b_end_leading":
                positions = [kind.length_m - p for p in positions]
            load = spec.wheel_load_n()
            radius = spec.wheel_radius_m or kind.wheel_radius_m
            defects = {(d.axle, d.side): d for d in spec.defects}
            ratio = spec.left_right_load_ratio
            side_load = {"left": 2 * load * ratio / (1 + ratio), "right": 2 * load / (1 + ratio)}
            vid = spec.vehicle_id if spec.count == 1 else None
            consist.append(
                {
                    "vehicle_id": vid or f"{spec.type[:3].upper()}{n_vehicle:03d}",
                    "vehicle_type": spec.type,
                    "orientation": spec.orientation,
                    "axles": kind.n_axles,
                }
            )
            for axle, pos in enumerate(positions, start=1):
                behind = front + pos
                if first_axle is None or behind < first_axle:
                    first_axle = behind if first_axle is None else min(first_axle, behind)
                bogie = n_bogie + (axle - 1) // kind.axles_per_bogie
                for side in ("left", "right"):
                    d = defects.get((axle, side))
                    angle = 0.0
                    if d is not None:
                        deg = d.angle_deg if d.angle_deg is not None else rng.uniform(0, 360)
                        angle = math.radians(deg)
                    wheels.append(
                        TrainWheel(
                            vehicle=n_vehicle,
                            vehicle_type=spec.type,
                            axle=axle,
                            side=side,
                            rail=rail_of(side, spec.orientation, direction),
                            behind_m=behind,
                            radius_m=radius,
                            load_n=side_load[side],
                            bogie=bogie,
                            defect=d,
                            angle_rad=angle,
                        )
                    )
            n_bogie += 2
            front += kind.length_m
            del copy
    assert first_axle is not None
    shifted = tuple(
        TrainWheel(**{**w.__dict__, "behind_m": w.behind_m - first_axle}) for w in wheels
    )
    length = max(w.behind_m for w in shifted)
    return TrainLayout(shifted, tuple(consist), n_bogie, length)


# --- kinematics ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Kinematics:
    """Travel coordinate u of the leading axle (0 at the first sensor met): u0 + v0·t + a·t²/2."""

    u0: float
    v0: float
    a: float

    def position(self, t: FloatArray | float) -> Any:
        return self.u0 + self.v0 * t + 0.5 * self.a * np.square(t)

    def speed(self, t: float) -> float:
        return self.v0 + self.a * t

    def time_at(self, u: float) -> float:
        """Time at which the leading axle is at u (the first time, forwards)."""
        du = u - self.u0
        if abs(self.a) < 1e-12:
            return du / self.v0
        disc = self.v0**2 + 2 * self.a * du
        if disc <= 0:
            raise ValueError(
                "speed: the train stops before it has passed the station (raise speed_kmh or "
                "the acceleration)"
            )
        return (-self.v0 + math.sqrt(disc)) / self.a


# --- track models ----------------------------------------------------------------------------


@dataclass(frozen=True)
class RailTrack:
    """The model of one rail: the track, where the zone lies on it, its influence lines."""

    rail: str
    track: TrackParams
    first_sensor_x: float  # model position of the first sensor the train meets
    sensor_model_sleepers: tuple[int, ...]  # model sleeper of each station sleeper 1…K
    influence_x: FloatArray
    influence: FloatArray  # (n_x, K): static pad force per newton at the station sleepers


def _station_to_model(station: StationSpec, first_sensor_x: float, p: float) -> float:
    """Model position of station track position p (station sleeper 1 at p = 0)."""
    if station.direction == "increasing":
        return first_sensor_x + p
    return first_sensor_x + station.zone_length_m - p


_INFLUENCE: dict[tuple[str, tuple[int, ...]], tuple[FloatArray, FloatArray]] = {}


def build_rail_track(scenario: Scenario, rail: str, longest_bogie_m: float, seed: int) -> RailTrack:
    station = scenario.station
    l_sl = station.sleeper_spacing_m
    margin = scenario.numerics.margin_bays * l_sl
    reach = margin + longest_bogie_m  # how far a wheel goes beyond the zone
    before = math.ceil(reach / l_sl) + END_MARGIN_BAYS
    m1 = before + 1  # model sleeper of the first sensor met
    k = station.sleepers
    n_sleepers = m1 + (k - 1) + before
    first_x = (m1 - 1) * l_sl

    def model_sleeper(s: int) -> int:
        return m1 + (s - 1) if station.direction == "increasing" else m1 + (k - s)

    cond = station.track
    changes = tuple(
        SupportChange(sleeper=model_sleeper(v.sleeper), ballast_factor=v.ballast_factor)
        for v in cond.voided_sleepers
        if v.rail in (rail, "both")
    )
    welds = tuple(
        DippedWeld(
            position=_station_to_model(station, first_x, w.position_m),
            depth=w.depth_mm * 1e-3,
            length=w.length_m,
        )
        for w in cond.dipped_welds
        if w.rail in (rail, "both")
    )
    roughness = None
    if cond.roughness is not None:
        r = cond.roughness
        base = seed if r.seed is None else r.seed
        roughness = Roughness(
            a_v=ROUGHNESS_LEVELS[r.level],
            wavelength_min=r.wavelength_min_m,
            wavelength_max=r.wavelength_max_m,
            seed=2 * base + (0 if rail == "left" else 1),
        )
    track = TrackParams(
        n_sleepers=n_sleepers,
        l_sl=l_sl,
        support_changes=changes,
        dipped_welds=welds,
        roughness=roughness,
        rail_profile_step=1e-3,
    )
    sleepers = tuple(model_sleeper(s) for s in range(1, k + 1))
    # the rail's surface does not change its static response: both rails of a station
    # without a voided sleeper share one solve
    key = (track.model_dump_json(exclude={"roughness", "dipped_welds", "rail_bending"}), sleepers)
    if key not in _INFLUENCE:
        _INFLUENCE.clear()
        _INFLUENCE[key] = influence_lines(track, sleepers)
    xs, infl = _INFLUENCE[key]
    return RailTrack(rail, track, first_x, sleepers, xs, infl)


def influence_lines(
    track: TrackParams, sleepers: Sequence[int], step: float = 0.01
) -> tuple[FloatArray, FloatArray]:
    """Static pad force at ``sleepers`` per newton of a point load on the rail at x.

    The track model of the simulator (pads, sleepers, roadbed, support changes) solved for a
    unit point load at every ``step`` [m] along the rail.
    """
    from simulator.model import VEHICLE_DOFS
    from simulator.solver import Simulation

    probe = Case(
        speed=10.0,
        wheel_start=track.length / 2,
        track=track.model_copy(update={"dipped_welds": (), "roughness": None}),
        solver=SolverParams(duration=1e-3),
    )
    sim = Simulation.build(probe)
    model = sim.model
    n = model.n_dofs
    keep = np.arange(VEHICLE_DOFS, n)
    lu = spla.splu(model.stiffness[keep][:, keep].tocsc())
    xs = np.arange(0.0, track.length - 1e-9, step)
    rhs = np.zeros((len(keep), len(xs)))
    for j, x in enumerate(xs):
        dofs, forces = sim.contact.rail_point_load(float(x), 1.0)
        rhs[dofs - VEHICLE_DOFS, j] += forces
    q = np.zeros((len(xs), n))
    q[:, keep] = lu.solve(rhs).T
    pads = model.pad_forces(q, np.zeros_like(q))
    return xs, pads[:, [s - 1 for s in sleepers]]


def quasi_static(rail_track: RailTrack, x: FloatArray) -> FloatArray:
    """Static pad forces (len(x), K) per newton for loads at model positions x (0 off track)."""
    xs, infl = rail_track.influence_x, rail_track.influence
    out = np.empty((len(x), infl.shape[1]))
    for j in range(infl.shape[1]):
        out[:, j] = np.interp(x, xs, infl[:, j], left=0.0, right=0.0)
    return out


# --- bogie runs ------------------------------------------------------------------------------


@dataclass(frozen=True)
class BogieJob:
    """One bogie on one rail: its case and where its samples go."""

    rail: str
    bogies: tuple[int, ...]  # the coupled bogies of this run
    wheels: tuple[int, ...]  # indices into TrainLayout.wheels, leading first
    case: Case
    first_sample: int  # global sample index of the run's t = 0
    speed: float
    start_u: float  # travel coordinate of the leading wheel at the run's t = 0


@dataclass(frozen=True)
class BogieRun:
    job: BogieJob
    pads: FloatArray  # (n, K) at the station sleepers
    normal_force: FloatArray  # (n, wheels)
    wall_s: float
    cpu_s: float = 0.0  # CPU time of the worker for this run (the machine may be shared)


def _defect(w: TrainWheel, rolled: float) -> tuple[Defect, ...]:
    d = w.defect
    if d is None:
        return ()
    angle = (w.angle_rad - rolled / w.radius_m) % (2 * math.pi)
    if d.type == "scale":
        assert d.height_mm is not None
        return (ScaleDefect(height=d.height_mm * 1e-3, length=d.length_mm * 1e-3, angle=angle),)
    return (FlatDefect(length=d.length_mm * 1e-3, shape=d.shape, angle=angle),)


def coupled_groups(train: TrainLayout, couple_gap_m: float) -> list[list[int]]:
    """Bogies that run together: neighbours whose nearest axles are closer than the gap.

    Bogies of adjacent vehicles (3.4 m apart for freight wagons) interact through the rail
    beyond what superposition allows; bogies farther apart (6.8 m within a freight wagon) add
    up on the sensors (docs/station.md, "Superposition").
    """
    spans = []
    for b in range(train.n_bogies):
        behind = [w.behind_m for w in train.wheels if w.bogie == b]
        spans.append((min(behind), max(behind), b))
    spans.sort()
    groups: list[list[int]] = []
    last_end = -math.inf
    for lo, hi, b in spans:
        if groups and lo - last_end < couple_gap_m:
            groups[-1].append(b)
        else:
            groups.append([b])
        last_end = max(last_end, hi)
    return groups


def plan_jobs(
    scenario: Scenario,
    train: TrainLayout,
    kin: Kinematics,
    tracks: dict[str, RailTrack],
    n_samples: int,
) -> list[BogieJob]:
    """One job per group of coupled bogies and rail: its case, speed and first sample."""
    station, num = scenario.station, scenario.numerics
    fs = station.sample_rate_hz
    every = max(1, round(1 / (fs * num.dt_s)))
    dt = 1 / (fs * every)
    margin = num.margin_bays * station.sleeper_spacing_m
    zone = station.zone_length_m
    jobs = []
    for group in coupled_groups(train, num.couple_gap_m):
        for rail in RAILS:
            rt = tracks[rail]
            idx = sorted(
                (i for i, w in enumerate(train.wheels) if w.bogie in group and w.rail == rail),
                key=lambda i: train.wheels[i].behind_m,
            )
            if not idx:
                continue
            ws = [train.wheels[i] for i in idx]
            b0, b1 = ws[0].behind_m, ws[-1].behind_m
            base = b1 - b0
            t_c = kin.time_at(0.5 * zone + 0.5 * (b0 + b1))
            speed = kin.speed(t_c)
            lead_at_tc = 0.5 * zone + 0.5 * base
            k0 = round((t_c - (lead_at_tc + margin) / speed) * fs)
            start_u = lead_at_tc + speed * (k0 / fs - t_c)
            n_out = math.ceil((zone + 2 * margin + base) / speed * fs)
            n_out = min(n_out, n_samples - 1 - k0)
            if n_out <= 10:
                continue
            wheels = []
            for w in ws:
                u_w0 = kin.u0 - w.behind_m  # at the first sample
                u_ws = start_u - (w.behind_m - b0)
                wheels.append(WheelParams(r_w=w.radius_m, defects=_defect(w, u_ws - u_w0)))
            vehicles = [VehicleParams(static_wheel_load=w.load_n) for w in ws]
            frames = []
            for b in group:
                pair = [j for j, w in enumerate(ws) if w.bogie == b]
                if len(pair) == 2:
                    frames.append(BogieFrame(wheels=(pair[0], pair[1])))
            case = Case(
                speed=speed,
                wheel_start=rt.first_sensor_x + start_u,
                vehicle=vehicles[0],
                wheel=wheels[0],
                track=rt.track,
                contact=ContactParams(
                    n_elements_min=num.contact_elements,
                    element_length_max=num.element_length_max_mm * 1e-3,
                    round_tread_merge=num.round_tread_merge,
                ),
                axles=tuple(
                    AxleParams(offset=w.behind_m - b0, wheel=wp, vehicle=vp)
                    for w, wp, vp in zip(ws[1:], wheels[1:], vehicles[1:], strict=True)
                ),
                bogies=tuple(frames),
                solver=SolverParams(
                    dt=dt, duration=n_out / fs, output_rate=fs, pressure_rate=fs / 100
                ),
            )
            jobs.append(BogieJob(rail, tuple(group), tuple(idx), case, k0, speed, start_u))
    return jobs


def prepare_tracks(jobs: Sequence[BogieJob]) -> int:
    """Build (or load) every job's modal track once, here, before any worker starts.

    The fast path reads the track's modal decomposition from the disk cache
    (:meth:`simulator.reduced_track.ModalTrack.cached`); on a cold cache each worker would
    otherwise compute the same decomposition at the same time (about a minute of CPU for the
    station's 56-sleeper track). Importing :mod:`simulator.fast` here also spares each forked
    worker the import. Returns the number of distinct tracks.
    """
    from simulator.fast import DEFAULT_CUTOFF_HZ, refusal
    from simulator.reduced_track import ModalTrack, modal_key

    seen: set[str] = set()
    for job in jobs:
        if refusal(job.case) is not None:
            continue
        key = modal_key(job.case.track, DEFAULT_CUTOFF_HZ)
        if key not in seen:
            seen.add(key)
            ModalTrack.cached(job.case.track, DEFAULT_CUTOFF_HZ)
    return len(seen)


def run_jobs(
    jobs: Sequence[BogieJob],
    sleepers: dict[str, tuple[int, ...]],
    workers: int | None,
    progress: Callable[[int, int], None] | None = None,
) -> list[BogieRun]:
    """Run every bogie job, in a process pool when ``workers`` > 1."""
    n = workers or os.cpu_count() or 1
    n = max(1, min(n, len(jobs)))
    tasks = [(job, sleepers[job.rail]) for job in jobs]
    order = sorted(range(len(tasks)), key=lambda i: -_cost(jobs[i]))
    runs: list[BogieRun | None] = [None] * len(jobs)
    done = 0
    prepare_tracks(jobs)
    if n == 1:
        for i in order:
            runs[i] = _run_task(tasks[i])
            done += 1
            if progress:
                progress(done, len(jobs))
    else:
        import multiprocessing as mp

        with mp.get_context("fork").Pool(n) as pool:
            for i, run in pool.imap_unordered(_run_indexed, [(i, tasks[i]) for i in order]):
                runs[i] = run
                done += 1
                if progress:
                    progress(done, len(jobs))
    return [r for r in runs if r is not None]


def _cost(job: BogieJob) -> float:
    return job.case.solver.duration * job.case.n_wheels


def _run_task(task: tuple[BogieJob, tuple[int, ...]]) -> BogieRun:
    job, sleepers = task
    started, cpu = time.perf_counter(), time.process_time()
    result = run_case(job.case, sleepers)
    pads = result.arrays["pad_force"][:, [s - 1 for s in sleepers]]
    fn = result.arrays["normal_force_wheels"]
    return BogieRun(job, pads, fn, time.perf_counter() - started, time.process_time() - cpu)


def _run_indexed(item: tuple[int, tuple[BogieJob, tuple[int, ...]]]) -> tuple[int, BogieRun]:
    i, task = item
    return i, _run_task(task)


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
