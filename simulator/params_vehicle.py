"""The vehicle's parameters (simulator.params): the quarter-car chain of four masses over one
wheel (:class:`VehicleParams`, Table A1 of the scale paper), further wheels behind the leading
one (:class:`AxleParams`) and the bogie frames two wheels share (:class:`BogieFrame`).
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from simulator.params_base import GRAVITY, _Model, _q
from simulator.params_wheel import WheelParams


class VehicleParams(_Model):
    """Quarter-car chain of four masses over one wheel (Fig. 4 and Table A1 of the scale paper)."""

    m_bg4: float = _q(8743.0, "kg", "1/8 car body mass", gt=0)
    m_bg3: float = _q(700.0, "kg", "1/4 bogie mass", gt=0)
    m_bg2: float = _q(640.0, "kg", "1/2 wheelset mass (without the mass in contact)", gt=0)
    m_bg1: float = _q(110.0, "kg", "mass in contact with the rail", gt=0)
    k_bg34: float = _q(2.55e6, "N/m", "stiffness of the car body suspension (m_bg4–m_bg3)", gt=0)
    k_bg23: float = _q(6.5e6, "N/m", "stiffness of the bogie suspension (m_bg3–m_bg2)", gt=0)
    k_bg12: float = _q(5.0e9, "N/m", "stiffness of the wheelset (m_bg2–m_bg1)", gt=0)
    c_bg4: float = _q(10.0e3, "N·s/m", "damping coefficient of the car body", ge=0)
    c_bg3: float = _q(100.0e3, "N·s/m", "damping coefficient of the bogie", ge=0)
    c_bg2: float = _q(50.0e3, "N·s/m", "damping coefficient of the wheel set", ge=0)
    c_bg1: float = _q(44.2e3, "N·s/m", "damping coefficient of the mass in contact", ge=0)
    damper_layout: Literal["chain", "named"] = Field(
        "chain",
        description=(
            "where the four dampers sit. 'chain': c_bg(i) joins m_bg(i) to m_bg(i+1) "
            "(c_bg1 ∥ k_bg12, c_bg2 ∥ k_bg23, c_bg3 ∥ k_bg34; c_bg4 has no partner and is "
            "unused). 'named': each damper beside the spring of the same name in Table A1 "
            "(c_bg2 ∥ k_bg12 'wheel set', c_bg3 ∥ k_bg23 'bogie', c_bg4 ∥ k_bg34 'car body'; "
            "c_bg1 unused). See docs/model.md."
        ),
    )
    static_wheel_load: float | None = _q(
        None,
        "N",
        "static wheel load; when given, the car-body mass m_bg4 is set so that gravity on the "
        "four masses gives this load (empty or loaded wagon). None keeps Table A1's masses, "
        "whose weight is 100 kN.",
        gt=0,
    )
    i_wy: float = _q(
        65.0, "kg·m²", "mass moment of inertia of the wheel(set) about its axle Y", gt=0
    )
    drive_torque: float = _q(
        0.0,
        "N·m",
        "torque applied to the wheel in the rolling sense (0: neither braked nor driven)",
    )

    @model_validator(mode="after")
    def _load_is_reachable(self) -> VehicleParams:
        if self.static_wheel_load is not None:
            lower = (self.m_bg3 + self.m_bg2 + self.m_bg1) * GRAVITY
            if self.static_wheel_load <= lower:
                raise ValueError(
                    f"static_wheel_load {self.static_wheel_load:.0f} N is not above the weight of "
                    f"bogie, wheelset and contact mass ({lower:.0f} N)"
                )
        return self

    @property
    def car_body_mass(self) -> float:
        """The car-body mass actually used [kg] (adjusted for ``static_wheel_load``)."""
        if self.static_wheel_load is None:
            return self.m_bg4
        return self.static_wheel_load / GRAVITY - (self.m_bg3 + self.m_bg2 + self.m_bg1)

    @property
    def masses(self) -> tuple[float, float, float, float]:
        """(car body, bogie, wheelset, contact mass) [kg]."""
        return (self.car_body_mass, self.m_bg3, self.m_bg2, self.m_bg1)

    @property
    def wheel_load(self) -> float:
        """Static wheel load from gravity on the four masses [N]."""
        return sum(self.masses) * GRAVITY

    def link_dampers(self) -> tuple[float, float, float]:
        """Damping of the links (m4–m3, m3–m2, m2–m1) under ``damper_layout`` [N·s/m]."""
        if self.damper_layout == "chain":
            return (self.c_bg3, self.c_bg2, self.c_bg1)
        return (self.c_bg4, self.c_bg3, self.c_bg2)


class AxleParams(_Model):
    """A further wheel on the same rail, behind the leading one (Simulator II: several wheels).

    Each wheel has its own four-mass chain (the shares of car body, bogie and wheelset it carries,
    Fig. 4 of the scale paper) and its own rotation; the wheels are coupled through the track.
    """

    offset: float = _q(
        ...,
        "m",
        "distance behind the leading wheel along the track (1.85 m: the second wheelset of a "
        "bogie)",
        gt=0,
    )
    wheel: WheelParams = Field(default_factory=WheelParams, description="its radius and defects")
    vehicle: VehicleParams | None = Field(
        default=None, description="its four-mass chain; None: the leading wheel's (Case.vehicle)"
    )


class BogieFrame(_Model):
    """Two wheels of the case that share one bogie frame (its side over this rail).

    The frame is a rigid bar with bounce and pitch over the two axles: its mass is the sum of the
    two wheels' m_bg3, the primary springs act at the axles and the secondary suspension (each
    wheel's k_bg34 and its damper) at the frame's centre.
    """

    wheels: tuple[int, int] = _q(
        (0, 1), "-", "the two wheels (0: the leading wheel, i: axles[i − 1])"
    )
    pitch_inertia: float | None = _q(
        None,
        "kg·m²",
        "pitch inertia of the frame side about its centre; None: its mass at the axles "
        "(m_bg3·a² each, a = half the wheelbase)",
        gt=0,
    )
