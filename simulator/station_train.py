"""The virtual station's train: every wheel in both frames, and how the train moves.

:func:`layout_train` places every wheel of a scenario's train (vehicle, axle, side and rail,
distance behind the leading axle, load, radius, defect); :class:`Kinematics` is the leading
axle's travel at constant acceleration. Part of :mod:`simulator.station`, which re-exports
these names.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from simulator.scenario import VEHICLE_TYPES, DefectSpec, Scenario

FloatArray = NDArray[np.float64]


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
