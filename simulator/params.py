"""Model parameters of the vehicle–track system, with the scale paper's Appendix A as defaults.

Every quantity is SI inside the code (m, s, N, kg, rad). The field names follow the paper's
notation (``m_bg4``, ``k_s01``, …) so that a reader can check them against Table A1; the unit and
the meaning of each field are in its description, and ``scalewatch simulate --print-params``
prints them all.

The open choices of the paper (damper placement, contact damping law, friction regularisation,
Hertz-constant inputs, scale layer parameters) are parameters here; their defaults and the reasons
for them are in ``docs/model.md``.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

GRAVITY = 9.81
"""Standard gravity used for the static wheel load [m/s²]."""


def _q(default: Any, unit: str, description: str, **kwargs: Any) -> Any:
    """A parameter field: its default, its unit and what it is."""
    return Field(default, description=description, json_schema_extra={"unit": unit}, **kwargs)


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True)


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


class SupportChange(_Model):
    """A sleeper whose support differs from the rest (a soft pad, a voided sleeper)."""

    sleeper: int = _q(..., "-", "sleeper number (1 = first)", ge=1)
    pad_factor: float = _q(1.0, "-", "factor on the pad's stiffness and damping", gt=0)
    ballast_factor: float = _q(
        1.0,
        "-",
        "factor on the sleeper–ballast stiffness and damping (k_s34, c_s34); about 0.01 for a "
        "voided, nearly unsupported sleeper",
        gt=0,
    )


class DippedWeld(_Model):
    """A localised dip of the rail surface (dipped weld or joint): (d/2)·(1 − cos 2πs/L)."""

    position: float = _q(..., "m", "track position of the dip's centre")
    depth: float = _q(0.5e-3, "m", "depth d of the dip", gt=0)
    length: float = _q(0.4, "m", "length L of the dip", gt=0)


class SupportGap(_Model):
    """A unilateral gap in a sleeper's support: a hanging (voided) sleeper or a loose rail.

    The link (the pad for ``rail_sleeper``, the sleeper–ballast spring and damper k_s34, c_s34
    for ``sleeper_ballast``) transmits only compression, and only once its compression exceeds
    ``gap``: f = k·max(0, Δ − gap) + c·Δ̇ while closed, clipped at zero (docs/model.md).
    """

    sleeper: int = _q(..., "-", "sleeper number (1 = first)", ge=1)
    where: Literal["rail_sleeper", "sleeper_ballast"] = Field(
        ...,
        description="the link with the gap: 'rail_sleeper' (the pad) or 'sleeper_ballast' "
        "(a hanging sleeper)",
    )
    gap: float = _q(..., "m", "clearance the link must close before it carries load", ge=0)


class RailBending(_Model):
    """Initial (permanent) bending of the rail between sleepers: a sag in every bay.

    The rail top is depressed by (d/2)·(1 − cos(2π·s/l_sl)), s the distance from the last
    sleeper: zero and flat over every sleeper, d at mid-bay (docs/model.md).
    """

    depth: float = _q(0.1e-3, "m", "sag d of the rail at mid-bay", gt=0)


class Roughness(_Model):
    """Random vertical rail irregularity from a one-sided spectral density, seeded.

    S(Ω) = A_v·Ω_c² / ((Ω² + Ω_r²)(Ω² + Ω_c²)) [m²/(rad/m)], the German track spectrum (low
    irregularity: A_v = 4.032·10⁻⁷ m·rad, Ω_c = 0.8246 rad/m, Ω_r = 0.0206 rad/m; high
    irregularity: A_v = 1.080·10⁻⁶), between the wavelengths given.
    """

    a_v: float = _q(4.032e-7, "m·rad", "spectrum level A_v (German low irregularity)", gt=0)
    omega_c: float = _q(0.8246, "rad/m", "cut-off wavenumber Ω_c", gt=0)
    omega_r: float = _q(0.0206, "rad/m", "cut-off wavenumber Ω_r", gt=0)
    wavelength_min: float = _q(0.05, "m", "shortest wavelength", gt=0)
    wavelength_max: float = _q(20.0, "m", "longest wavelength", gt=0)
    seed: int = _q(0, "-", "seed of the random phases")

    @model_validator(mode="after")
    def _band(self) -> Roughness:
        if self.wavelength_min >= self.wavelength_max:
            raise ValueError("wavelength_min must be below wavelength_max")
        return self


class TrackParams(_Model):
    """Rail on pads, sleepers and a three-layer roadbed (Table A1 of the scale paper)."""

    n_sleepers: int = _q(60, "-", "number of sleepers of the modelled track", ge=8)
    l_sl: float = _q(0.5435, "m", "spacing between the sleeper centres", gt=0)
    elements_per_bay: int = _q(10, "-", "rail finite elements between two sleepers", ge=2)
    e_r: float = _q(206e9, "Pa", "elastic modulus of the rail", gt=0)
    j_ry: float = _q(
        3.54e-5,
        "m⁴",
        "second moment of area of the rail for vertical bending (the paper's X is vertical, "
        "so this is its J_RY)",
        gt=0,
    )
    j_rz: float = _q(5.69e-6, "m⁴", "second moment of area for lateral bending (not used)", gt=0)
    m_r: float = _q(65.0, "kg/m", "rail mass per metre", gt=0)
    a_r: float = _q(82.9e-4, "m²", "cross-sectional area of the rail", gt=0)
    rho_r: float = _q(7850.0, "kg/m³", "rail density (m_r ≈ rho_r·a_r)", gt=0)
    nu_r: float = _q(0.30, "-", "Poisson's ratio of the rail", gt=-1, lt=0.5)
    rail_beam: Literal["euler_bernoulli", "timoshenko"] = Field(
        "euler_bernoulli",
        description="rail elements: Euler–Bernoulli, or Timoshenko (shear deformation and rotary "
        "inertia, Przemieniecki 1968)",
    )
    shear_coefficient: float = _q(
        0.4, "-", "Timoshenko shear coefficient κ of the rail section", gt=0, le=1
    )
    rail_temperature_rise: float = _q(
        0.0,
        "K",
        "rail temperature above its neutral (stress-free) temperature; > 0 compresses the rail "
        "by N = E·A·α·ΔT",
    )
    thermal_expansion: float = _q(
        1.15e-5, "1/K", "thermal expansion coefficient α of rail steel", gt=0
    )
    rail_crown_radius: float = _q(
        0.300,
        "m",
        "transverse radius of the rail crown (R65 rail head, 300 mm, GOST R 51685)",
        gt=0,
    )
    k_pad: float = _q(140e6, "N/m", "pad stiffness", gt=0)
    c_pad: float = _q(45e3, "N·s/m", "pad damping", ge=0)
    m_sl: float = _q(140.0, "kg", "sleeper mass (the half under one rail)", gt=0)
    b_sl: float = _q(0.15, "m", "sleeper width (not used by the vertical model)", gt=0)
    h_sl: float = _q(0.12, "m", "sleeper height (not used by the vertical model)", gt=0)
    m_s1: float = _q(800.0, "kg", "soil mass under one sleeper (layer 1, bottom)", gt=0)
    m_s2: float = _q(465.0, "kg", "subballast mass under one sleeper (layer 2)", gt=0)
    m_s3: float = _q(200.0, "kg", "ballast mass under one sleeper (layer 3, top)", gt=0)
    k_s01: float = _q(180e6, "N/m", "stiffness ground–soil", gt=0)
    k_s12: float = _q(170e6, "N/m", "stiffness soil–subballast", gt=0)
    k_s23: float = _q(160e6, "N/m", "stiffness subballast–ballast", gt=0)
    k_s34: float = _q(150e6, "N/m", "stiffness ballast–sleeper", gt=0)
    c_s01: float = _q(90e3, "N·s/m", "damping ground–soil", ge=0)
    c_s12: float = _q(70e3, "N·s/m", "damping soil–subballast", ge=0)
    c_s23: float = _q(60e3, "N·s/m", "damping subballast–ballast", ge=0)
    c_s34: float = _q(50e3, "N·s/m", "damping ballast–sleeper", ge=0)
    k_s11: float = _q(15e6, "N/m", "shear stiffness between soil masses of adjacent sleepers", ge=0)
    k_s22: float = _q(16e6, "N/m", "shear stiffness between adjacent subballast masses", ge=0)
    k_s33: float = _q(17e6, "N/m", "shear stiffness between adjacent ballast masses", ge=0)
    c_s11: float = _q(10e3, "N·s/m", "shear damping between adjacent soil masses", ge=0)
    c_s22: float = _q(13e3, "N·s/m", "shear damping between adjacent subballast masses", ge=0)
    c_s33: float = _q(15e3, "N·s/m", "shear damping between adjacent ballast masses", ge=0)
    support_changes: tuple[SupportChange, ...] = Field(
        default=(), description="sleepers whose support differs (soft pad, voided sleeper)"
    )
    dipped_welds: tuple[DippedWeld, ...] = Field(
        default=(), description="localised dips of the rail surface (welds, joints)"
    )
    roughness: Roughness | None = Field(
        default=None, description="random vertical rail irregularity; None: a smooth rail"
    )
    gaps: tuple[SupportGap, ...] = Field(
        default=(),
        description="unilateral gaps rail–sleeper or sleeper–ballast (hanging sleepers)",
    )
    rail_bending: RailBending | None = Field(
        default=None, description="initial bending of the rail between sleepers; None: straight"
    )
    rail_profile_step: float = _q(
        1e-3, "m", "spacing of the tabulated rail surface (welds, roughness, bending)", gt=0
    )

    @model_validator(mode="after")
    def _changes_on_track(self) -> TrackParams:
        for change in self.support_changes:
            if change.sleeper > self.n_sleepers:
                raise ValueError(
                    f"support change at sleeper {change.sleeper}: the track has only "
                    f"{self.n_sleepers} sleepers"
                )
        seen: set[int] = set()
        for i, gap in enumerate(self.gaps):
            if gap.sleeper > self.n_sleepers:
                raise ValueError(
                    f"gaps[{i}] at sleeper {gap.sleeper}: the track has only "
                    f"{self.n_sleepers} sleepers"
                )
            if gap.sleeper in seen:
                raise ValueError(
                    f"gaps[{i}]: sleeper {gap.sleeper} has a gap already; one gap per sleeper "
                    "(with both links open the sleeper would hang on nothing)"
                )
            seen.add(gap.sleeper)
        return self

    @property
    def axial_force(self) -> float:
        """Axial force in the rail, tension positive [N]: −E·A·α·ΔT."""
        return -self.e_r * self.a_r * self.thermal_expansion * self.rail_temperature_rise

    @property
    def shear_modulus(self) -> float:
        """G = E/(2(1 + ν)) of the rail [Pa]."""
        return self.e_r / (2 * (1 + self.nu_r))

    @property
    def length(self) -> float:
        """Length of the modelled rail, first to last sleeper [m]."""
        return (self.n_sleepers - 1) * self.l_sl

    def sleeper_position(self, number: int) -> float:
        """Track position of sleeper ``number`` (numbered from 1 at x = 0) [m]."""
        return (number - 1) * self.l_sl


class ContactParams(_Model):
    """Wheel–rail line contact: Hertz normal law, damping, friction (Appendix A)."""

    e_w: float = _q(210e9, "Pa", "elastic modulus of the wheel", gt=0)
    nu_w: float = _q(0.30, "-", "Poisson's ratio of the wheel", gt=-1, lt=0.5)
    wheel_transverse_radius: float | None = _q(
        None, "m", "transverse radius of the wheel tread; None: conical tread (infinite)", gt=0
    )
    c_h: float | None = _q(
        None,
        "N/m^1.5",
        "Hertz constant of F = C_H·δ^1.5; None: from E, ν, the wheel radius, the tread and the "
        "rail crown radius (exact Hertz theory, docs/model.md)",
        gt=0,
    )
    law: Literal["line", "trajectory", "halfspace"] = Field(
        "line",
        description=(
            "normal contact law: 'line' (the paper's distributed contact on the raw tread), "
            "'trajectory' (a Hertz spring along the wheel centre's trajectory) or 'halfspace' "
            "(the elastic half-space's non-Hertzian contact, fitted per rotation); "
            "simulator/contact_laws.py, docs/validation.md"
        ),
    )
    damping_law: Literal["flores", "lankarani_nikravesh", "none"] = Field(
        "flores",
        description=(
            "hysteretic contact damping: 'flores' (Flores et al. 2011, χ = 8(1−e)/(5e)), "
            "'lankarani_nikravesh' (1990, χ = 3(1−e²)/4) or 'none'"
        ),
    )
    restitution: float = _q(0.65, "-", "coefficient of restitution e", gt=0, le=1)
    penetration_velocity_max: float = _q(
        10.0, "m/s", "maximal penetration velocity (the damping law's reference velocity)", gt=0
    )
    contact_length: float = _q(
        0.100, "m", "length of the contact line; lengthened where a defect needs it", gt=0
    )
    element_length_max: float = _q(1.0e-4, "m", "largest contact element length", gt=0)
    n_elements_min: int = _q(1000, "-", "fewest contact elements over the contact line", ge=10)
    round_tread_merge: int = _q(
        1,
        "-",
        "contact elements integrated as one where the wheel is round under the whole contact "
        "line and the rail smooth (1: never); the fast path merges 6",
        ge=1,
    )
    mu_x0: float = _q(0.14, "-", "friction coefficient at zero slip", ge=0)
    mu_x: float = _q(0.11, "-", "friction coefficient at large slip", ge=0)
    gamma_v: float = _q(-2.5, "s/m", "decay rate of friction with slip speed", le=0)
    k_s: float = _q(800.0, "s/m", "slope of the regularised sign of the slip speed", gt=0)
    friction_regularisation: Literal["atan", "tanh"] = Field(
        "atan",
        description="regularised sign of the slip speed: (2/π)·atan(k_s·v_s) or tanh(k_s·v_s)",
    )


class LayerParams(_Model):
    """One superellipse layer of a metal scale, relative to the scale's length (eq. 7)."""

    half_length: float = _q(0.5, "L", "half-length b_Pk as a fraction of the scale length L", gt=0)
    centre: float = _q(
        0.0,
        "L",
        "centre offset Z_CPk0 as a fraction of L; negative towards the end of the scale that "
        "meets the rail first",
    )
    height: float = _q(1.0, "-", "relative height α_k (scaled together to reach h_max)", ge=0)
    n_z: float = _q(2.0, "-", "exponent n_ZPk along the scale", gt=0)
    n_x: float = _q(2.0, "-", "exponent n_XPk of the height (outer exponent 1/n_X)", gt=0)


def _default_layers() -> tuple[LayerParams, ...]:
    return (
        # base layer: the whole scale length, on the chord AB; n_x = 1 makes it a parabola,
        # the wheel arc's own shape, so that it carries the sagitta (docs/model.md)
        LayerParams(half_length=0.50, centre=0.00, height=1.0, n_z=2.0, n_x=1.0),
        # upper layers towards the end that was the rear of the skid contact (negative Z_CP,
        # the end that meets the rail first when the wheel runs on in the skid's direction)
        LayerParams(half_length=0.34, centre=-0.04, height=0.6, n_z=2.0, n_x=2.0),
        LayerParams(half_length=0.18, centre=-0.08, height=0.5, n_z=2.0, n_x=2.0),
    )


class ScaleDefect(_Model):
    """A multi-layer metal scale on the tread (eqs 7–13 of the scale paper, corrected)."""

    kind: Literal["scale"] = "scale"
    height: float = _q(2.0e-3, "m", "maximum height h_max above the nominal radius", gt=0)
    length: float = _q(0.100, "m", "length L = 2·b_P1 along the tread", gt=0)
    angle: float = _q(
        0.0,
        "rad",
        "wheel rotation from the start until the scale's centre C_P is at the bottom",
        ge=0,
    )
    layers: tuple[LayerParams, ...] = Field(default_factory=_default_layers, min_length=1)
    n_zc: float = _q(4.0, "-", "exponent nzc of the alignment function Φ (eq. 12)", gt=0)
    n_points: int = _q(201, "-", "points N_P of the quadratic profile over the scale (eqs 3–6)")

    @model_validator(mode="after")
    def _base_layer_spans_scale(self) -> ScaleDefect:
        if self.n_points < 3 or self.n_points % 2 == 0:
            raise ValueError("n_points must be odd and at least 3 (quadratic elements)")
        if abs(self.layers[0].half_length - 0.5) > 1e-12 or self.layers[0].centre != 0.0:
            raise ValueError("layer 1 spans the whole scale: half_length 0.5, centre 0")
        if not any(layer.height > 0 for layer in self.layers):
            raise ValueError("at least one layer needs a relative height above 0")
        return self


class FlatDefect(_Model):
    """A wheel flat: fresh (sharp chord) or worn (rounded, depth L²/16R)."""

    kind: Literal["flat"] = "flat"
    length: float = _q(0.060, "m", "flat length L along the tread", gt=0)
    shape: Literal["fresh", "worn"] = Field(
        "worn", description="'fresh': sharp-edged chord; 'worn': rounded, depth L²/(16·R_W)"
    )
    angle: float = _q(
        0.0, "rad", "wheel rotation from the start until the flat's centre is down", ge=0
    )


Defect = Annotated[ScaleDefect | FlatDefect, Field(discriminator="kind")]


class WheelParams(_Model):
    """Nominal wheel and its defects."""

    r_w: float = _q(0.495, "m", "nominal wheel radius R_W", gt=0.2, lt=0.7)
    defects: tuple[Defect, ...] = Field(default=(), description="scales and flats on the tread")
    representation: Literal["exact", "fourier"] = Field(
        "exact",
        description="'exact': the generated profile; 'fourier': truncated to n_harmonics "
        "as in the paper (NH = 401)",
    )
    n_harmonics: int = _q(401, "-", "harmonics of the Fourier representation", ge=1)
    table_points: int = _q(
        2**17,
        "-",
        "points of the tabulated radius over one revolution (uniform in θ)",
        ge=1024,
        multiple_of=256,
    )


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
