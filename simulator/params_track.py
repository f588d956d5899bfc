"""The track's parameters (simulator.params): rail, pads, sleepers and the three-layer roadbed
(:class:`TrackParams`, Table A1 of the scale paper) and its conditions: support changes (soft
pads, voided sleepers), dipped welds, unilateral support gaps, initial rail bending and random
rail roughness.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from simulator.params_base import _Model, _q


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
