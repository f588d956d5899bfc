"""The virtual station's bogie runs: each group of coupled bogies on each rail, one short case.

:func:`coupled_groups` finds the bogies that run together, :func:`plan_jobs` makes the case of
each group and rail, :func:`run_jobs` runs them (in a process pool), each through
:func:`run_case`, the only place the station calls the simulator. Part of
:mod:`simulator.station`, which re-exports these names.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from simulator.params import (
    AxleParams,
    BogieFrame,
    Case,
    ContactParams,
    Defect,
    FlatDefect,
    ScaleDefect,
    SolverParams,
    VehicleParams,
    WheelParams,
)
from simulator.results import Result
from simulator.scenario import Scenario
from simulator.station_track import RAILS, RailTrack
from simulator.station_train import Kinematics, TrainLayout, TrainWheel

FloatArray = NDArray[np.float64]


def run_case(case: Case, sensor_sleepers: Sequence[int] | None = None) -> Result:
    """Run one case: the only place the station calls the simulator — the fast path, which
    tests/test_fast_path.py validates against the full model (coupled bogies included).
    ``sensor_sleepers`` (model sleeper numbers from 1): record only those pads (the others
    come out as 0)."""
    from simulator.fast import simulate

    return simulate(case, record_sleepers=sensor_sleepers)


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
