"""Hertz constant C_H of the wheel–rail contact, F = C_H·δ^(3/2).

Exact Hertz theory for two bodies with principal radii along the rolling direction (the wheel,
R_W) and across it (the rail crown; the wheel tread is conical, so its transverse radius is
infinite by default). Johnson, K. L. (1985) *Contact Mechanics*, Cambridge University Press,
§4.2, eqs (3.63)–(3.65) and (4.36)–(4.41).
"""

from __future__ import annotations

import math

from scipy.optimize import brentq
from scipy.special import ellipe, ellipk


def effective_modulus(e_1: float, nu_1: float, e_2: float, nu_2: float) -> float:
    """Contact modulus E* with 1/E* = (1 − ν1²)/E1 + (1 − ν2²)/E2 [Pa] (Johnson eq. 4.22)."""
    return 1.0 / ((1 - nu_1**2) / e_1 + (1 - nu_2**2) / e_2)


def curvature_sums(
    wheel_radius: float, rail_crown_radius: float, wheel_transverse_radius: float | None
) -> tuple[float, float]:
    """Relative curvatures A (rolling direction) and B (transverse) of the gap A·x² + B·y²."""
    a = 1.0 / (2.0 * wheel_radius)
    inv_wheel_y = 0.0 if wheel_transverse_radius is None else 1.0 / wheel_transverse_radius
    b = 0.5 * (1.0 / rail_crown_radius + inv_wheel_y)
    return a, b


def hertz_constant(
    *,
    wheel_radius: float,
    rail_crown_radius: float,
    e_wheel: float,
    nu_wheel: float,
    e_rail: float,
    nu_rail: float,
    wheel_transverse_radius: float | None = None,
) -> float:
    """C_H of F = C_H·δ^(3/2) from exact Hertz theory [N/m^1.5].

    With the contact ellipse semi-axes a (along the smaller relative curvature) ≥ b, k = b/a,
    e² = 1 − k² and the complete elliptic integrals K(e), E(e) (Johnson eqs 3.63–3.65):

    * B/A = [E/k² − K] / [K − E] fixes e (or its inverse when A > B);
    * δ = A·e²·K·a² / (K − E) and F = (2/3)·π·E*·A·e²·a³ / (K − E),

    so C_H = (2/3)·π·E*·√(K − E) / (K^(3/2)·√(A·e²)). For A = B it tends to (4/3)·E*·√R.
    """
    e_star = effective_modulus(e_wheel, nu_wheel, e_rail, nu_rail)
    a_cur, b_cur = curvature_sums(wheel_radius, rail_crown_radius, wheel_transverse_radius)
    small, large = sorted((a_cur, b_cur))
    ratio = large / small
    if ratio - 1.0 < 1e-9:
        return (4.0 / 3.0) * e_star * math.sqrt(1.0 / (2.0 * small))

    m = _ellipse_parameter(ratio)
    k_int, e_int = ellipk(m), ellipe(m)
    return float(
        (2.0 / 3.0)
        * math.pi
        * e_star
        * math.sqrt(k_int - e_int)
        / (k_int**1.5 * math.sqrt(small * m))
    )


def _ellipse_parameter(ratio: float) -> float:
    """e² of the contact ellipse for curvatures in the ratio B/A = ``ratio`` > 1:
    B/A = [E/k² − K] / [K − E] (Johnson eq. 3.63; scipy's ellipk/ellipe take m = e²)."""

    def mismatch(m: float) -> float:
        k_int, e_int = ellipk(m), ellipe(m)
        return (e_int / (1.0 - m) - k_int) / (k_int - e_int) - ratio

    return float(brentq(mismatch, 1e-12, 1.0 - 1e-15, xtol=1e-16, rtol=1e-15))


def hertz_constant_approximate(
    *,
    wheel_radius: float,
    rail_crown_radius: float,
    e_wheel: float,
    nu_wheel: float,
    e_rail: float,
    nu_rail: float,
) -> float:
    """C_H from Johnson's approximation δ = (9F²/(16E*²R_e))^(1/3)·F₂ (Johnson eq. 4.36).

    R_e = √(R'R''), F₂ ≈ 1 − [(R'/R'')^0.0602 − 1]^1.456. An independent check of
    :func:`hertz_constant` (within about 1 %).
    """
    e_star = effective_modulus(e_wheel, nu_wheel, e_rail, nu_rail)
    r1, r2 = sorted((wheel_radius, rail_crown_radius), reverse=True)
    r_e = math.sqrt(r1 * r2)
    f2 = 1.0 - ((r1 / r2) ** 0.0602 - 1.0) ** 1.456
    # δ = f2 · (9/(16 E*² R_e))^(1/3) · F^(2/3)  ⇒  F = [δ / (f2·c)]^(3/2)
    c = (9.0 / (16.0 * e_star**2 * r_e)) ** (1.0 / 3.0)
    return float((f2 * c) ** -1.5)


def hertz_ellipse(
    a_curvature: float, b_curvature: float, e_star: float, force: float
) -> tuple[float, float, float, float]:
    """Hertz's contact of the gap A·x² + B·y² under ``force``: semi-axes along x and y [m], the
    approach δ [m] and the peak pressure p₀ [Pa] (Johnson 1985, eqs 3.63–3.65, 3.68).

    With a ≥ b the semi-axes along the smaller and the larger curvature, k = b/a, e² = 1 − k²:
    a³ = 3F(K − E)/(2π·E*·A_s·e²) (A_s the smaller curvature), δ = A_s·e²·K·a²/(K − E),
    p₀ = 3F/(2π·a·b).
    """
    small, large = sorted((a_curvature, b_curvature))
    if large / small - 1.0 < 1e-9:
        radius = 1.0 / (2.0 * small)
        a = (3.0 * force * radius / (4.0 * e_star)) ** (1.0 / 3.0)
        b = a
        delta = a * a / radius
    else:
        m = _ellipse_parameter(large / small)
        k_int, e_int = float(ellipk(m)), float(ellipe(m))
        a = (3.0 * force * (k_int - e_int) / (2.0 * math.pi * e_star * small * m)) ** (1.0 / 3.0)
        b = a * math.sqrt(1.0 - m)
        delta = small * m * k_int * a * a / (k_int - e_int)
    p0 = 3.0 * force / (2.0 * math.pi * a * b)
    along_x, along_y = (a, b) if a_curvature <= b_curvature else (b, a)
    return along_x, along_y, delta, p0
