"""The virtual station's track models: one model of each rail, and its static influence lines.

:func:`build_rail_track` makes the model track of one rail (the zone with its margins, voided
sleepers, dipped welds and roughness on that rail); :func:`influence_lines` solves the
simulator's track model for the static pad force per newton of a point load;
:func:`quasi_static` reads it at the wheels' places. Part of :mod:`simulator.station`, which
re-exports these names.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.sparse.linalg as spla
from numpy.typing import NDArray

from simulator.params import (
    Case,
    DippedWeld,
    Roughness,
    SolverParams,
    SupportChange,
    TrackParams,
)
from simulator.scenario import Scenario, StationSpec

FloatArray = NDArray[np.float64]
RAILS = ("left", "right")
END_MARGIN_BAYS = 6  # sleepers of model track beyond the farthest wheel (the solver needs 5)
ROUGHNESS_LEVELS = {"low": 4.032e-7, "high": 1.080e-6}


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
