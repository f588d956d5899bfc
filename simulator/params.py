"""Model parameters of the vehicle–track system, with the scale paper's Appendix A as defaults.

Every quantity is SI inside the code (m, s, N, kg, rad). The field names follow the paper's
notation (``m_bg4``, ``k_s01``, …) so that a reader can check them against Table A1; the unit and
the meaning of each field are in its description, and ``scalewatch simulate --print-params``
prints them all.

The open choices of the paper (damper placement, contact damping law, friction regularisation,
Hertz-constant inputs, scale layer parameters) are parameters here; their defaults and the reasons
for them are in ``docs/model.md``.

The models live in the modules of their parts: simulator.params_vehicle (vehicle, further axles,
bogie frames), simulator.params_track (track and its conditions), simulator.params_contact
(wheel–rail contact), simulator.params_wheel (wheel and its defects), with the shared field
helper and base model in simulator.params_base. This module holds the run's solver parameters
and the case (:class:`Case`, :func:`paper_case`) and re-exports every model.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Literal

from pydantic import Field, model_validator

from simulator.params_base import GRAVITY, _Model, _q
from simulator.params_contact import ContactParams
from simulator.params_track import (
    DippedWeld,
    RailBending,
    Roughness,
    SupportChange,
    SupportGap,
    TrackParams,
)
from simulator.params_vehicle import AxleParams, BogieFrame, VehicleParams
from simulator.params_wheel import Defect, FlatDefect, LayerParams, ScaleDefect, WheelParams

__all__ = [
    "GRAVITY",
    "AxleParams",
    "BogieFrame",
    "Case",
    "ContactParams",
    "Defect",
    "DippedWeld",
    "FlatDefect",
    "LayerParams",
    "RailBending",
    "Roughness",
    "ScaleDefect",
    "SolverParams",
    "SupportChange",
    "SupportGap",
    "TrackParams",
    "VehicleParams",
    "WheelParams",
    "WheelSpec",
    "defect_at",
    "impact_placement",
    "paper_case",
]


class SolverParams(_Model):
    """Newmark + Newton–Raphson time integration (eqs 14–17)."""

    dt: float = _q(5e-6, "s", "integration time step Δt", gt=0)
    duration: float = _q(1.7, "s", "simulated time", gt=0)
    beta: float = _q(0.25, "-", "Newmark β", gt=0)
    gamma: float = _q(0.5, "-", "Newmark γ", gt=0)
    tolerance: float = _q(
        1e-10, "m", "Newton–Raphson tolerance on the residual (rotations × R_W or × element)", gt=0
    )
    max_iterations: int = _q(50, "-", "Newton–Raphson iterations before giving up", ge=1)
    output_rate: float | None = _q(
        20000.0, "Hz", "rate of the recorded time series; None records every step", gt=0
    )
    pressure_rate: float = _q(
        1000.0, "Hz", "rate of the recorded contact-pressure distribution", gt=0
    )


@dataclass(frozen=True)
class WheelSpec:
    """One wheel of a case, leading (offset 0) or further behind: position, wheel, vehicle."""

    offset: float
    wheel: WheelParams
    vehicle: VehicleParams
    field: str  # the case field that defines it, for error messages


class Case(_Model):
    """One simulator run: vehicle, track, contact, wheel and its defects, speed and solver."""

    speed: float = _q(40 / 3.6, "m/s", "vehicle speed V", gt=0)
    wheel_start: float = _q(
        10 * 0.5435, "m", "track position of the wheel centre at t = 0 (sleeper 1 at x = 0)"
    )
    vehicle: VehicleParams = Field(default_factory=VehicleParams)
    track: TrackParams = Field(default_factory=TrackParams)
    contact: ContactParams = Field(default_factory=ContactParams)
    wheel: WheelParams = Field(default_factory=WheelParams)
    solver: SolverParams = Field(default_factory=SolverParams)
    axles: tuple[AxleParams, ...] = Field(
        default=(),
        description="further wheels behind the leading one (wheel, vehicle) on the same rail",
    )
    bogies: tuple[BogieFrame, ...] = Field(
        default=(), description="pairs of wheels that share a bogie frame (bounce and pitch)"
    )

    @model_validator(mode="after")
    def _bogies_join_existing_wheels(self) -> Case:
        used: set[int] = set()
        for i, bogie in enumerate(self.bogies):
            a, b = bogie.wheels
            if a == b:
                raise ValueError(f"bogies[{i}].wheels: a bogie joins two different wheels")
            for w in (a, b):
                if not 0 <= w < self.n_wheels:
                    raise ValueError(
                        f"bogies[{i}].wheels: wheel {w} does not exist (the case has "
                        f"{self.n_wheels} wheels, 0 … {self.n_wheels - 1})"
                    )
                if w in used:
                    raise ValueError(f"bogies[{i}].wheels: wheel {w} is already in a bogie")
                used.add(w)
        return self

    @property
    def wheels(self) -> tuple[WheelSpec, ...]:
        """Every wheel, the leading one (``wheel``, ``vehicle``) first, then ``axles``."""
        lead = WheelSpec(offset=0.0, wheel=self.wheel, vehicle=self.vehicle, field="wheel_start")
        behind = (
            WheelSpec(
                offset=axle.offset,
                wheel=axle.wheel,
                vehicle=axle.vehicle or self.vehicle,
                field=f"axles[{i}].offset",
            )
            for i, axle in enumerate(self.axles)
        )
        return (lead, *behind)

    @property
    def n_wheels(self) -> int:
        return 1 + len(self.axles)

    @model_validator(mode="after")
    def _wheel_stays_on_track(self) -> Case:
        margin = 5 * self.track.l_sl
        for spec in self.wheels:
            start = self.wheel_start - spec.offset
            end = start + self.speed * self.solver.duration
            if start < margin or end > self.track.length - margin:
                which = "the wheel" if spec.offset == 0 else f"the wheel of {spec.field}"
                raise ValueError(
                    f"{which} runs from x = {start:.2f} m to {end:.2f} m, but it must "
                    f"stay at least 5 bays ({margin:.2f} m) inside the {self.track.length:.2f} m "
                    f"track: add sleepers (track.n_sleepers) or shorten the run"
                )
        return self

    @model_validator(mode="after")
    def _wheels_do_not_overlap(self) -> Case:
        """Offsets distinct and wheels at least their radii apart (a wheel is 2·R_W long)."""
        specs = sorted(self.wheels, key=lambda spec: spec.offset)
        for ahead, behind in itertools.pairwise(specs):
            gap = behind.offset - ahead.offset
            if gap <= ahead.wheel.r_w + behind.wheel.r_w:
                raise ValueError(
                    f"{behind.field} = {behind.offset:.3f} m puts that wheel {gap:.3f} m behind "
                    f"the one at offset {ahead.offset:.3f} m ({ahead.field}): offsets must be "
                    f"distinct and at least the sum of the two radii "
                    f"({ahead.wheel.r_w + behind.wheel.r_w:.3f} m) apart"
                )
        return self


def impact_placement(
    *,
    speed: float,
    r_w: float,
    track: TrackParams,
    bay: int,
    fraction: float,
    time: float,
) -> tuple[float, float]:
    """Start position and defect angle so that the defect is at the bottom at ``time``.

    The defect's centre reaches the contact at track position ``x = x(sleeper bay) +
    fraction·l_sl`` (``bay`` k lies between sleepers k and k+1) at time ``time``, under nominal
    rolling (Ω = V/R_W). Returns ``(wheel_start, angle)`` with ``angle`` in [0, 2π).
    """
    x_impact = track.sleeper_position(bay) + fraction * track.l_sl
    wheel_start = x_impact - speed * time
    angle = math.fmod(speed * time / r_w, 2 * math.pi)
    return wheel_start, angle


def defect_at(
    defect: Literal["scale", "flat", "healthy"], height_mm: float, length_mm: float, angle: float
) -> tuple[Defect, ...]:
    """The wheel's defects for a defect kind given in millimetres, centred at ``angle``."""
    if defect == "scale":
        return (ScaleDefect(height=height_mm * 1e-3, length=length_mm * 1e-3, angle=angle),)
    if defect == "flat":
        return (FlatDefect(length=length_mm * 1e-3, angle=angle),)
    return ()


def paper_case(
    *,
    speed_kmh: float = 40.0,
    height_mm: float = 2.0,
    length_mm: float = 100.0,
    load_kn: float | None = None,
    defect: Literal["scale", "flat", "healthy"] = "scale",
    impact_bay: int = 44,
    impact_fraction: float = 0.5,
    impact_time: float = 1.637,
    duration: float = 1.7,
    dt: float = 5e-6,
    n_sleepers: int = 60,
) -> Case:
    """The paper's case: h_max = 2 mm, L = 100 mm, 100 kN, R_W = 0.495 m, 40 km/h, 1.7 s.

    The scale is placed so that one of its impacts (about every 0.28 s at 40 km/h) falls between
    sleepers 44 and 45 near t = 1.637 s, as in the paper's Fig. 11.
    """
    speed = speed_kmh / 3.6
    track = TrackParams(n_sleepers=n_sleepers)
    wheel = WheelParams()
    start, angle = impact_placement(
        speed=speed,
        r_w=wheel.r_w,
        track=track,
        bay=impact_bay,
        fraction=impact_fraction,
        time=impact_time,
    )
    defects = defect_at(defect, height_mm, length_mm, angle)
    vehicle = VehicleParams(static_wheel_load=None if load_kn is None else load_kn * 1e3)
    return Case(
        speed=speed,
        wheel_start=start,
        vehicle=vehicle,
        track=track,
        wheel=WheelParams(defects=defects),
        solver=SolverParams(dt=dt, duration=duration),
    )
