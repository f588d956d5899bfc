"""The elastic half-space contact (simulator/halfspace.py) and the contact laws built on it.

Independent expectations: Hertz's elliptical contact (Johnson 1985, eqs 3.63–3.68, through
``simulator.hertz.hertz_ellipse``, itself checked against Johnson's approximation in
test_hertz.py), Boussinesq's rigid flat punch (F = 2·a·E*·δ, Johnson 1985 eq. 3.36 — a
non-Hertzian contact with a singular edge), and the complementarity conditions themselves.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from simulator import halfspace as hs
from simulator.contact import contact_half_length
from simulator.contact_laws import halfspace_fit, lift_line, trajectory_profile
from simulator.hertz import curvature_sums, effective_modulus, hertz_constant, hertz_ellipse
from simulator.params import ContactParams, ScaleDefect, WheelParams
from simulator.wheel import WheelProfile

E_STAR = effective_modulus(210e9, 0.3, 210e9, 0.3)
R_W, R_CROWN = 0.46, 0.30
A_CUR, B_CUR = curvature_sums(R_W, R_CROWN, None)
C_H = hertz_constant(
    wheel_radius=R_W, rail_crown_radius=R_CROWN, e_wheel=210e9, nu_wheel=0.3,
    e_rail=210e9, nu_rail=0.3,
)  # fmt: skip


def _hertz_solve(force: float, h: float) -> tuple[hs.HalfSpaceGrid, hs.ContactSolution]:
    ax, ay, delta, _ = hertz_ellipse(A_CUR, B_CUR, E_STAR, force)
    grid = hs.HalfSpaceGrid.covering(1.3 * ax, 1.3 * ay, h, E_STAR)
    sep = A_CUR * grid.x[None, :] ** 2 + B_CUR * grid.y[:, None] ** 2
    return grid, hs.solve_normal_contact(grid, sep, delta)


@pytest.mark.parametrize("force", [30e3, 100e3, 400e3])
def test_round_wheel_gives_hertz_load_approach_length_and_peak(force: float) -> None:
    ax, ay, _, p0 = hertz_ellipse(A_CUR, B_CUR, E_STAR, force)
    grid, sol = _hertz_solve(force, h=ax / 14)
    assert sol.force == pytest.approx(force, rel=0.01)  # load–approach
    assert sol.pressure.max() == pytest.approx(p0, rel=0.01)  # pressure peak
    # contact length: the elliptical pressure p² = p0²·(1 − x²/a²) along the rolling line
    row = sol.pressure[len(grid.y) // 2 - 1 : len(grid.y) // 2 + 1].mean(axis=0)
    yc = grid.y[len(grid.y) // 2]  # the rows nearest the line sit half an element off it
    inside = row > 0.3 * row.max()
    slope, intercept = np.polyfit(grid.x[inside] ** 2, row[inside] ** 2, 1)
    half_length = math.sqrt(-intercept / slope)
    expected = ax * math.sqrt(1.0 - (yc / ay) ** 2)
    assert half_length == pytest.approx(expected, rel=0.01)
    # and the contact area is Hertz's ellipse, π·a·b, to the grid's resolution
    area = sol.contact.sum() * grid.element_area
    assert area == pytest.approx(math.pi * ax * ay, rel=0.04)


def test_hertz_constant_follows_from_the_half_space() -> None:
    _, _, delta, _ = hertz_ellipse(A_CUR, B_CUR, E_STAR, 150e3)
    _, sol = _hertz_solve(150e3, h=0.5e-3)
    assert sol.force == pytest.approx(C_H * delta**1.5, rel=0.01)


def test_rigid_flat_punch_gives_boussinesq_force() -> None:
    """A flat-ended cylinder of radius a pressed δ into the half-space: F = 2·a·E*·δ (Johnson
    eq. 3.36), with the pressure singular at the rim — a contact Hertz cannot describe."""
    a, delta, h = 5e-3, 2e-6, 0.2e-3
    grid = hs.HalfSpaceGrid.covering(1.2 * a, 1.2 * a, h, E_STAR)
    r = np.hypot(grid.x[None, :], grid.y[:, None])
    sep = np.where(r <= a, 0.0, 1.0)  # outside the punch: far away
    sol = hs.solve_normal_contact(grid, sep, delta)
    # the grid's punch has the area of its elements inside r ≤ a: compare at the same area
    a_grid = math.sqrt((r <= a).sum() * grid.element_area / math.pi)
    assert sol.force == pytest.approx(2 * a_grid * E_STAR * delta, rel=0.02)
    # Boussinesq's pressure p(r) = F/(2πa·√(a² − r²)) at the centre
    centre = sol.pressure[len(grid.y) // 2, len(grid.x) // 2]
    assert centre == pytest.approx(sol.force / (2 * math.pi * a_grid**2), rel=0.03)


def test_solution_meets_the_contact_conditions_on_a_scale() -> None:
    profile = WheelProfile.from_params(
        WheelParams(r_w=R_W, defects=(ScaleDefect(height=2.0e-3, length=0.06),))
    )
    grid = hs.HalfSpaceGrid.covering(0.05, 0.01, 1e-3, E_STAR)
    for phi in (-0.07, -0.05, 0.0, 0.06):  # before, on the edge of, on top of, leaving the scale
        sep = hs.wheel_rail_separation(profile, phi, grid, B_CUR)
        approach = float(-sep.min()) + 1e-4 if sep.min() < 0 else float(sep.min()) + 1e-4
        sol = hs.solve_normal_contact(grid, sep, approach)
        gap = sep - approach
        flat = np.arange(gap.size)
        deformed = gap.ravel() + grid.influence(flat) @ sol.pressure.ravel()
        assert (sol.pressure >= 0).all()  # no tension
        assert deformed.min() > -1e-9  # no penetration
        touching = sol.pressure.ravel() > 0
        assert np.abs(deformed[touching]).max() < 1e-9  # closed where it presses
        assert sol.force > 0


def _scale_profile(height: float, length: float) -> WheelProfile:
    return WheelProfile.from_params(
        WheelParams(r_w=R_W, defects=(ScaleDefect(height=height, length=length),))
    )


def test_trajectory_lift_rises_to_the_scale_height_and_is_zero_on_a_round_tread() -> None:
    profile = _scale_profile(1.5e-3, 0.08)
    phi = np.linspace(-0.3, 0.3, 601)
    lift = lift_line(profile, phi, 0.05)
    assert lift.max() == pytest.approx(1.5e-3, rel=1e-3)
    assert np.all(lift[np.abs(phi) > 0.2] == pytest.approx(0.0, abs=1e-12))
    assert np.all(lift >= -1e-12)  # a scale only ever lifts the wheel
    round_profile = trajectory_profile(WheelProfile.from_params(WheelParams(r_w=R_W)), 0.05)
    assert round_profile.pointwise and not np.any(round_profile.table)


def test_halfspace_fit_on_the_scale_top_is_hertz_for_the_local_curvature() -> None:
    """On top of a long, smooth scale the contact is Hertzian again, but with the tread's local
    curvature along the rolling line (the wheel's plus the scale's): the fitted stiffness factor
    must be Hertz's C_H(A_local, B)/C_H(A, B) and the lift the scale's height."""
    height, length = 1.0e-3, 0.15
    profile = _scale_profile(height, length)
    wheel = WheelParams(r_w=R_W, defects=(ScaleDefect(height=height, length=length),))
    half = contact_half_length(ContactParams(), wheel)
    fit = halfspace_fit(
        profile, C_H, E_STAR, B_CUR, half, roll_step=5e-3, loads=(60e3, 150e3),
        quadratic_tolerance=0.0,  # solve the half-space at every rotation
    )  # fmt: skip
    top = int(np.argmax(fit.lift))
    # the tread's curvature at the top: 1/R_W − Δr''(θ)/R_W² along the rolling line
    n = len(profile.table) - 1
    k = int(round((fit.phi[top] % (2 * np.pi)) / (2 * np.pi) * n)) % n
    local_a = 0.5 * (1.0 / R_W - profile.curvature_table[k] / R_W**2)
    _, _, d_local, _ = hertz_ellipse(local_a, B_CUR, E_STAR, 100e3)
    c_local = 100e3 / d_local**1.5
    assert fit.lift[top] == pytest.approx(height, abs=0.03e-3)
    assert fit.stiffness[top] * C_H == pytest.approx(c_local, rel=0.02)
    assert fit.fit_error[top] < 0.01


def test_the_three_laws_agree_exactly_on_a_round_wheel() -> None:
    """On a round tread the trajectory is flat and the half-space is Hertz: each law's profile is
    the round one, and a pass gives the same contact and pad forces to the last bit."""
    from simulator import fast
    from simulator.windows import impact_window

    base = impact_window(speed_kmh=60, load_kn=80, defect="healthy", dt=2e-5)
    peaks = []
    for law in ("line", "trajectory", "halfspace"):
        case = base.model_copy(update={"contact": base.contact.model_copy(update={"law": law})})
        result = fast.simulate(case)
        peaks.append((result.peaks["normal_force"], result.arrays["pad_force"].max()))
    assert peaks[0] == peaks[1] == peaks[2]
    assert peaks[0][0] == pytest.approx(80e3, rel=0.05)  # a round wheel: about its static load


def test_the_hertz_shortcut_agrees_with_the_solve() -> None:
    """Where the gap is a parabola over the patch the fit takes Hertz's formulas instead of
    solving: at every rotation of a long scale, both give the same force within 1 %."""
    profile = _scale_profile(1.0e-3, 0.15)
    wheel = WheelParams(r_w=R_W, defects=(ScaleDefect(height=1.0e-3, length=0.15),))
    half = contact_half_length(ContactParams(), wheel)
    kw = {"roll_step": 4e-3, "loads": (40e3, 200e3)}
    fast_fit = halfspace_fit(profile, C_H, E_STAR, B_CUR, half, **kw)  # type: ignore[arg-type]
    solved = halfspace_fit(profile, C_H, E_STAR, B_CUR, half, quadratic_tolerance=0.0, **kw)  # type: ignore[arg-type]
    shortcut = fast_fit.fit_error == 0.0
    assert shortcut.any() and (~shortcut).any()  # the round tread beside it; the scale solved
    for load in (40e3, 200e3):
        delta = (load / C_H) ** (2.0 / 3.0)
        f_fast = fast_fit.stiffness * (delta + fast_fit.lift) ** 1.5
        f_solved = solved.stiffness * (delta + solved.lift) ** 1.5
        np.testing.assert_allclose(f_fast[shortcut], f_solved[shortcut], rtol=0.01)


def test_fits_are_kept_on_disk_and_shared(tmp_path: Path) -> None:
    """A library build's processes share each defect's fit through the cache directory: the
    file a first fit writes gives a second (in a process that has not fitted it) the same
    arrays, and a file that cannot be read is fitted again, not trusted."""
    from simulator import contact_laws

    wheel = WheelParams(r_w=R_W, defects=(ScaleDefect(height=1.5e-3, length=0.05),))
    profile = WheelProfile.from_params(wheel)
    half = contact_half_length(ContactParams(), wheel)
    args = (profile, wheel, C_H, E_STAR, B_CUR, half)
    first = contact_laws.cached_fit(*args, cache_dir=tmp_path)
    files = list((tmp_path / "halfspace").glob("*.npz"))
    assert len(files) == 1 and first.phi.size > 0
    contact_laws._FITS.clear()  # as another process would start
    again = contact_laws.cached_fit(*args, cache_dir=tmp_path)
    for name in ("phi", "lift", "stiffness", "fit_error"):
        np.testing.assert_array_equal(getattr(again, name), getattr(first, name))
    files[0].write_bytes(b"not an npz")
    contact_laws._FITS.clear()
    refit = contact_laws.cached_fit(*args, cache_dir=tmp_path)
    np.testing.assert_array_equal(refit.lift, first.lift)
    # another wheel is another file
    other = WheelParams(r_w=R_W, defects=(ScaleDefect(height=1.0e-3, length=0.05),))
    contact_laws.cached_fit(
        WheelProfile.from_params(other), other, C_H, E_STAR, B_CUR, half, cache_dir=tmp_path
    )
    assert len(list((tmp_path / "halfspace").glob("*.npz"))) == 2


@pytest.mark.parametrize("angle", [0.05, 1.3, 4.0])
def test_a_turned_defect_shares_its_canonical_fit(angle: float) -> None:
    """The contact profile of a defect at any angle, made from the fit of the same wheel turned
    to the canonical angle, equals the profile fitted where the defect is: the half-space sees
    the tread's shape, not where on the wheel it sits (so a library's runs at every speed and
    impact position share one fit per defect). Near θ = 0 the defect's rotations wrap."""
    from dataclasses import replace as dc_replace

    from simulator import contact_laws

    wheel = WheelParams(r_w=R_W, defects=(ScaleDefect(height=1.2e-3, length=0.05, angle=angle),))
    half = contact_half_length(ContactParams(), wheel)
    profile = WheelProfile.from_params(wheel)
    direct = contact_laws.halfspace_profile(
        profile, halfspace_fit(profile, C_H, E_STAR, B_CUR, half)
    )
    canonical, turn = contact_laws.canonical_wheel(wheel)
    assert canonical.defects[0].angle == pytest.approx(contact_laws.CANONICAL_ANGLE)
    fit = halfspace_fit(WheelProfile.from_params(canonical), C_H, E_STAR, B_CUR, half)
    shared = contact_laws.halfspace_profile(profile, dc_replace(fit, phi=fit.phi - turn))
    assert np.abs(direct.table).max() > 1e-4  # the lift is there
    # the same lift and stiffness at every table point, to the table's and the fit's sampling
    np.testing.assert_allclose(shared.table, direct.table, rtol=0, atol=1e-7)
    np.testing.assert_allclose(shared.stiffness, direct.stiffness, rtol=0, atol=1e-3)
