"""Hertz constant against closed forms and Johnson's approximation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from simulator.contact import line_stiffness
from simulator.hertz import effective_modulus, hertz_constant, hertz_constant_approximate

STEEL = {"e_wheel": 210e9, "nu_wheel": 0.3, "e_rail": 206e9, "nu_rail": 0.3}


def test_equal_curvatures_give_the_sphere_on_a_plane() -> None:
    # A = B = 1/(2R): F = (4/3)·E*·√R·δ^1.5 (Johnson 1985, eq. 4.23)
    e_star = effective_modulus(210e9, 0.3, 206e9, 0.3)
    c_h = hertz_constant(wheel_radius=0.45, rail_crown_radius=0.45, **STEEL)
    assert c_h == pytest.approx(4 / 3 * e_star * math.sqrt(0.45), rel=1e-12)
    near = hertz_constant(wheel_radius=0.45, rail_crown_radius=0.4501, **STEEL)
    assert near == pytest.approx(c_h, rel=1e-3)


@pytest.mark.parametrize("crown", [0.08, 0.2, 0.3, 0.5])
def test_exact_constant_matches_johnsons_approximation(crown: float) -> None:
    exact = hertz_constant(wheel_radius=0.495, rail_crown_radius=crown, **STEEL)
    approx = hertz_constant_approximate(wheel_radius=0.495, rail_crown_radius=crown, **STEEL)
    assert exact == pytest.approx(approx, rel=0.01)


def test_paper_wheel_on_r65_gives_about_a_tenth_of_a_millimetre_at_100_kn() -> None:
    c_h = hertz_constant(wheel_radius=0.495, rail_crown_radius=0.3, **STEEL)
    # Johnson (1985) §4.2: the equivalent sphere of radius R_e = √(R'R'') (eq. 4.23 with R_e);
    # its correction F₂ (eq. 4.36) departs from 1 by under 1 % while R'/R'' < 2 (here 1.65)
    e_star = effective_modulus(210e9, 0.3, 206e9, 0.3)
    sphere = 4 / 3 * e_star * math.sqrt(math.sqrt(0.495 * 0.3))
    assert c_h == pytest.approx(sphere, rel=0.01)
    # the approach at 100 kN, δ = (F/C_H)^(2/3): 0.103 mm (eq. 4.36 with that sphere: 0.1036 mm)
    sphere_delta = (9 * 1e5**2 / (16 * e_star**2 * math.sqrt(0.495 * 0.3))) ** (1 / 3)
    assert (1e5 / c_h) ** (2 / 3) == pytest.approx(sphere_delta, rel=0.01)


def test_line_stiffness_integrates_to_hertz_on_a_parabolic_gap() -> None:
    c_h, r_w, delta = 9.5e10, 0.495, 1.2e-4
    half = math.sqrt(2 * r_w * delta)
    x = np.linspace(-half, half, 200001)
    force = np.trapezoid(line_stiffness(c_h, r_w) * (delta - x**2 / (2 * r_w)), x)
    assert force == pytest.approx(c_h * delta**1.5, rel=1e-8)
