"""Hertz point contact constant from Johnson's approximate formulas."""

from __future__ import annotations

import math

from .params import ContactParams


def hertz_constant(wheel_radius: float, p: ContactParams | None = None) -> float:
    """C_H of F = C_H·δ^(3/2) for a wheel of rolling radius ``wheel_radius`` on the rail crown.

    Johnson (1985), *Contact Mechanics*, §4.2, eqs (4.36)–(4.41) in their approximate form:
    relative radii R' = R_W (along the rail, the wheel) and R'' = R_crown (across, the rail head),
    R_e = √(R'R''), 1/E* = (1 − ν₁²)/E₁ + (1 − ν₂²)/E₂, approach δ = (9F²/(16 R_e E*²))^(1/3)·F₂
    with F₂ ≈ 1 − ((R'/R'')^0.0602 − 1)^1.456 (R' ≥ R''; Johnson's fit to the exact elliptic
    integrals, within about 1 %). Hence C_H = (4/3)·E*·√R_e·F₂^(−3/2).
    (The project's simulator uses the exact elliptic-integral solution instead.)

    Parameters
    ----------
    wheel_radius
        Rolling radius [m].
    p
        Materials and rail crown radius.

    Returns
    -------
    float
        C_H [N/m^1.5].
    """
    p = p or ContactParams()
    e_star = 1.0 / ((1 - p.nu_wheel**2) / p.e_wheel + (1 - p.nu_rail**2) / p.e_rail)
    r1, r2 = wheel_radius, p.rail_crown_radius
    ratio = max(r1, r2) / min(r1, r2)
    f2 = 1.0 - (ratio**0.0602 - 1.0) ** 1.456
    r_e = math.sqrt(r1 * r2)
    return (4.0 / 3.0) * e_star * math.sqrt(r_e) * f2**-1.5


def static_approach(load: float, c_h: float) -> float:
    """Hertz approach δ = (F/C_H)^(2/3) [m]."""
    return float((load / c_h) ** (2.0 / 3.0))
