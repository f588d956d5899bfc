"""Wheel geometry (eqs 2–13): shape functions, corrected layer forms, normalisation, flats."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from simulator.params import FlatDefect, ScaleDefect, WheelParams
from simulator.wheel import (
    WheelProfile,
    arc_rise,
    defect_deviation,
    flat_deviation,
    layer_height,
    quadratic_profile,
    quadratic_profile_max,
    scale_deviation,
    scale_height_profile,
    scale_lambda,
    shape_functions,
)


def test_shape_functions_interpolate_and_sum_to_one() -> None:
    xi = np.array([0.0, 0.5, 1.0])
    n1, n2, n3 = shape_functions(xi)
    np.testing.assert_allclose(np.vstack([n1, n2, n3]), np.eye(3), atol=1e-15)
    grid = np.linspace(0, 1, 11)
    np.testing.assert_allclose(sum(shape_functions(grid)), 1.0, atol=1e-15)


def test_quadratic_profile_reproduces_a_parabola_exactly() -> None:
    nodes = np.linspace(-0.1, 0.1, 9)
    values = 3.0 - 2.0 * nodes + 5.0 * nodes**2
    theta = np.linspace(-0.1, 0.1, 101)
    value, slope = quadratic_profile(theta, nodes, values)
    np.testing.assert_allclose(value, 3.0 - 2.0 * theta + 5.0 * theta**2, rtol=1e-12)
    np.testing.assert_allclose(slope, -2.0 + 10.0 * theta, rtol=1e-9, atol=1e-12)


def test_layer_with_exponents_two_is_an_ellipse() -> None:
    # corrected eq. (8): X = a·[1 − (Z/b)^n_Z]^(1/n_X); n_Z = n_X = 2 is the ellipse of eq. (7)
    z = np.linspace(-0.04, 0.04, 81)
    x = layer_height(z, a=0.002, b=0.04, z0=0.0, n_z=2.0, n_x=2.0)
    np.testing.assert_allclose((x / 0.002) ** 2 + (z / 0.04) ** 2, 1.0, atol=1e-12)


def test_chord_sagitta_of_the_paper_scale_is_2_53_mm() -> None:
    # 100 mm scale on R_W = 0.495 m: the arc rises 2.53 mm above the chord AB (eq. 10)
    assert arc_rise(np.array([0.0]), 0.495, 0.05)[0] == pytest.approx(2.53e-3, abs=5e-6)


@settings(max_examples=40, deadline=None)
@example(height=0.1e-3, length=0.15, r_w=0.4375)  # once dipped 6e-10 m below zero between nodes
@given(
    height=st.floats(0.1e-3, 3.0e-3),
    length=st.floats(0.03, 0.15),
    r_w=st.floats(0.43, 0.50),
)
def test_scale_profile_is_normalised_to_h_max(height: float, length: float, r_w: float) -> None:
    scale = ScaleDefect(height=height, length=length, angle=1.0)
    half_angle = math.asin(length / 2 / r_w)
    nodes = np.linspace(-half_angle, half_angle, scale.n_points)
    lam = scale_lambda(scale, r_w)
    values = scale_height_profile(r_w * np.sin(nodes), scale, r_w, lam)
    values *= height / quadratic_profile_max(values)
    assert quadratic_profile_max(values) == pytest.approx(height, rel=1e-12)
    dev = scale_deviation(np.linspace(1 - 2 * half_angle, 1 + 2 * half_angle, 20001), scale, r_w)
    assert dev.max() == pytest.approx(height, rel=1e-4)
    assert dev.min() >= 0.0  # a scale adds metal, never removes it


def test_scale_lies_within_its_zone_and_the_table_hits_h_max() -> None:
    wheel = WheelParams(defects=(ScaleDefect(height=2e-3, length=0.1, angle=2.0),))
    profile = WheelProfile.from_params(wheel)
    assert profile.max_height == pytest.approx(2e-3, rel=1e-6)
    half = math.asin(0.05 / 0.495)
    theta = np.linspace(0, 2 * math.pi, 200001)
    dev, _ = profile.deviation(theta)
    outside = np.abs(theta - 2.0) > half + 1e-4
    assert np.all(dev[outside] == 0.0)


def test_flat_depths() -> None:
    r_w, length = 0.46, 0.06
    worn = flat_deviation(np.array([0.5]), FlatDefect(length=length, angle=0.5), r_w)
    assert -worn[0] == pytest.approx(length**2 / (16 * r_w), rel=1e-12)
    fresh = FlatDefect(length=length, angle=0.5, shape="fresh")
    depth = -flat_deviation(np.array([0.5]), fresh, r_w)[0]
    assert depth == pytest.approx(r_w * (1 - math.cos(math.asin(length / 2 / r_w))), rel=1e-12)
    assert depth == pytest.approx(length**2 / (8 * r_w), rel=2e-3)


def test_several_defects_add_up() -> None:
    a = ScaleDefect(height=1e-3, length=0.08, angle=1.0)
    b = ScaleDefect(height=2e-3, length=0.05, angle=3.0)
    f = FlatDefect(length=0.05, angle=5.0)
    theta = np.linspace(0, 2 * math.pi, 50001)
    both = defect_deviation(theta, WheelParams(defects=(a, b, f)))
    parts = sum(defect_deviation(theta, WheelParams(defects=(d,))) for d in (a, b, f))
    np.testing.assert_allclose(both, parts, atol=1e-15)
    assert both.max() == pytest.approx(2e-3, rel=1e-3)
    assert -both.min() == pytest.approx(0.05**2 / (16 * 0.495), rel=1e-5)


def test_healthy_wheel_is_round() -> None:
    profile = WheelProfile.from_params(WheelParams())
    assert profile.healthy
    np.testing.assert_array_equal(profile.radius(np.linspace(0, 7, 9)), 0.495)


def test_fourier_representation_keeps_nh_harmonics() -> None:
    scale = ScaleDefect(height=2e-3, length=0.1, angle=1.0)
    exact = WheelProfile.from_params(WheelParams(defects=(scale,)))
    fourier = WheelProfile.from_params(
        WheelParams(defects=(scale,), representation="fourier", n_harmonics=401)
    )
    spectrum = np.abs(np.fft.rfft(fourier.table[:-1]))
    assert spectrum[402:].max() < 1e-12 * spectrum[:402].max()
    assert fourier.table.mean() == pytest.approx(exact.table.mean(), rel=1e-9)
    # 401 harmonics resolve 7.8 mm wavelengths: the 100 mm scale keeps its height within 5 %
    assert fourier.max_height == pytest.approx(2e-3, rel=0.05)


@pytest.mark.parametrize(
    "defect",
    [ScaleDefect(height=1.0e-3, length=0.08, angle=1.0), FlatDefect(length=0.06, angle=4.0)],
)
def test_block_bounds_flag_every_block_the_kernel_may_not_skip(defect: object) -> None:
    """The contact kernel skips the table lookups on blocks flagged round: a flagged-round
    block's interpolation must read only zeros from all three tables (the entry after it too)."""
    profile = WheelProfile.from_params(WheelParams(r_w=0.46, defects=(defect,)))
    bounds = profile.block_bounds
    n_blocks = (len(profile.table) - 1) // profile.block
    assert bounds.shape == (n_blocks, 2)
    np.testing.assert_array_equal(bounds[:, 0], profile.block_max)
    assert 0 < bounds[:, 1].sum() < n_blocks  # the defect is local
    for b in np.flatnonzero(bounds[:, 1] == 0.0):
        span = slice(b * profile.block, (b + 1) * profile.block + 1)
        for tab in (profile.table, profile.slope_table, profile.curvature_table):
            assert not np.any(tab[span])
    assert not WheelProfile.from_params(WheelParams(r_w=0.46)).block_bounds[:, 1].any()
