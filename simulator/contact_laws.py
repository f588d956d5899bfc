"""The three normal-contact laws the simulator can run, as profiles the contact kernel reads.

``contact.law`` (:class:`simulator.params.ContactParams`):

* ``line`` — the paper's distributed contact: the raw tread (with its scale or flat) against the
  rail, an elastic bedding along the rolling line (:mod:`simulator.contact`). Each point's
  stiffness is the nominal wheel's, whatever the local curvature of the tread.
* ``trajectory`` — the Hertz spring driven along the wheel centre's trajectory: the lift
  z(φ) = max_ξ g(ξ, φ) a rigid wheel at rotation φ needs to clear a rigid rail, then
  F = C_H·(z₁ − w + z)^(3/2). What most wheel–rail impact codes do for flats and scales
  (Pieringer, Kropp & Nielsen 2014, Wear 314, 273–281, doi:10.1016/j.wear.2013.12.005, found it
  close to, slightly above, a transient 3D non-Hertzian model; Steenbergen 2008, J. Sound Vib.
  312, 606–629, on the trajectory of a flat).
* ``halfspace`` — the non-Hertzian normal contact on the elastic half-space
  (:mod:`simulator.halfspace`), solved beforehand at a few approaches for every rotation where
  the tread is not round and fitted, rotation by rotation, by F = s(φ)·C_H·(z₁ − w + z(φ))^(3/2):
  an equivalent lift z and a stiffness factor s. Exact for the round tread (s = 1, z = 0:
  Hertz, which the half-space reproduces); elsewhere the fit's error is reported
  (:func:`halfspace_profile`'s ``fit_error``).

The last two are *pointwise* profiles: the kernel reads them at the wheel's rotation for every
point of the contact line (so the line integrates Hertz's parabola, shifted by z, to exactly
C_H·δ^(3/2)), and the penetration rate is Ω·∂z/∂φ.
"""

from __future__ import annotations

import functools
import hashlib
import math
import os
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from simulator import halfspace as hs
from simulator import wheel as wheel_module
from simulator.hertz import curvature_sums, effective_modulus, hertz_ellipse
from simulator.params import ContactParams, TrackParams, WheelParams
from simulator.wheel import TWO_PI, WheelProfile

FloatArray = NDArray[np.float64]

TRAJECTORY_XI_STEP = 2.5e-5  # ξ sampling of the lift's maximum [m]
HALFSPACE_ROLL_STEP = 1.0e-3  # tread between two half-space fits [m]
HALFSPACE_LOADS = (30e3, 150e3, 450e3)  # the fits' approaches: a round wheel's at these
HALFSPACE_ELEMENT = 1.0e-3  # half-space element size [m] (Hertz's force within 0.05 %)


def _live_range(profile: WheelProfile, reach: float) -> tuple[int, int]:
    """Table indices [lo, hi) (may run past the ends: read modulo n) within ``reach`` of tread
    of any point where the profile is not round."""
    n = len(profile.table) - 1
    nonzero = np.flatnonzero(profile.table[:-1] != 0.0)
    if nonzero.size == 0:
        return 0, 0
    # the defect may wrap around θ = 0: find the largest round gap and start after it
    gaps = np.diff(np.concatenate([nonzero, [nonzero[0] + n]]))
    k = int(np.argmax(gaps))
    start = int(nonzero[(k + 1) % nonzero.size])
    stop = int(nonzero[k]) + 1
    if stop <= start:
        stop += n
    pad = int(math.ceil(reach / profile.r_w * n / TWO_PI)) + 1
    return start - pad, stop + pad


def _with_tables(
    profile: WheelProfile, idx: NDArray[np.int64], lift: FloatArray, stiffness: FloatArray | None
) -> WheelProfile:
    """A pointwise profile equal to ``lift`` at table indices ``idx`` (mod n), 0 elsewhere."""
    n = len(profile.table) - 1
    dev = np.zeros(n)
    dev[idx % n] = lift
    step = TWO_PI / n
    slope = np.gradient(np.concatenate([dev[-1:], dev, dev[:1]]), step)[1:-1]
    curvature = np.gradient(np.concatenate([slope[-1:], slope, slope[:1]]), step)[1:-1]
    stiff_full = None
    if stiffness is not None:
        stiff_full = np.ones(n)
        stiff_full[idx % n] = stiffness
        stiff_full = np.concatenate([stiff_full, stiff_full[:1]])
    return replace(
        profile,
        table=np.concatenate([dev, dev[:1]]),
        slope_table=np.concatenate([slope, slope[:1]]),
        curvature_table=np.concatenate([curvature, curvature[:1]]),
        pointwise=True,
        stiffness=stiff_full,
    )


def lift_line(profile: WheelProfile, phi: FloatArray, half: float) -> FloatArray:
    """The trajectory's lift z(φ) = max over |ξ| ≤ half of g(ξ, φ) [m], for each φ."""
    r_w = profile.r_w
    xi = np.arange(-half, half + TRAJECTORY_XI_STEP / 2, TRAJECTORY_XI_STEP)
    alpha = np.arcsin(xi / r_w)
    out = np.empty(len(phi))
    chunk = max(1, 2_000_000 // len(xi))
    for lo in range(0, len(phi), chunk):
        ph = phi[lo : lo + chunk, None]
        dev, _ = profile.deviation(ph + alpha[None, :])
        g = -(xi**2)[None, :] / (2 * r_w) + dev * np.cos(alpha)[None, :]
        out[lo : lo + chunk] = g.max(axis=1)
    return out


def trajectory_profile(profile: WheelProfile, half: float) -> WheelProfile:
    """The pointwise profile of the ``trajectory`` law: the lift at every table point."""
    lo, hi = _live_range(profile, half)
    if hi <= lo:
        return replace(profile, pointwise=True)
    idx = np.arange(lo, hi)
    n = len(profile.table) - 1
    theta = idx.astype(np.float64) * (TWO_PI / n)
    return _with_tables(profile, idx, lift_line(profile, theta, half), None)


@dataclass(frozen=True)
class HalfSpaceFit:
    """The half-space contact at the fitted rotations: what the pointwise profile is made of."""

    phi: FloatArray  # rotations [rad]
    lift: FloatArray  # equivalent lift z [m]
    stiffness: FloatArray  # factor s on C_H
    fit_error: FloatArray  # largest |F_fit/F − 1| over the fitted approaches


def halfspace_fit(
    profile: WheelProfile,
    c_h: float,
    e_star: float,
    transverse_curvature: float,
    half: float,
    roll_step: float = HALFSPACE_ROLL_STEP,
    element: float = HALFSPACE_ELEMENT,
    loads: tuple[float, ...] = HALFSPACE_LOADS,
    quadratic_tolerance: float = 2.0e-7,
) -> HalfSpaceFit:
    """Fit F = s·C_H·(δ + z)^(3/2) to the half-space's force at the approaches a round wheel
    needs for ``loads``, shifted by the trajectory's lift, at rotations ``roll_step`` of tread
    apart over the part of the tread that is not round (a straight line in F^(2/3) against δ).

    Where the separation along the rolling line is a parabola to within ``quadratic_tolerance``
    [m] over the deepest approach's overlap (a scale's smooth top, the round tread beside a
    defect), the half-space's answer is Hertz's for that curvature and is taken from Hertz's
    formulas instead of solved (0: solve everywhere)."""
    lo, hi = _live_range(profile, half)
    n = len(profile.table) - 1
    if hi <= lo:
        empty = np.zeros(0)
        return HalfSpaceFit(empty, empty, empty, empty)
    phi = np.arange(lo * TWO_PI / n, hi * TWO_PI / n, roll_step / profile.r_w)
    lift_traj = lift_line(profile, phi, half)
    d_round = np.array([(f / c_h) ** (2.0 / 3.0) for f in loads])
    half_y = math.sqrt(d_round[-1] / transverse_curvature) * 1.05
    grid = hs.HalfSpaceGrid.covering(half, half_y, element, e_star)
    lift = np.empty(len(phi))
    stiff = np.empty(len(phi))
    err = np.empty(len(phi))
    c_of = _local_hertz(c_h, e_star, transverse_curvature)
    for i, ph in enumerate(phi):
        local = None
        if quadratic_tolerance > 0.0:
            # the deepest approach overlaps the tread where its separation is below its
            # minimum (−lift) plus the round wheel's approach for the largest load
            local = _quadratic_patch(profile, float(ph), grid.x, d_round[-1], quadratic_tolerance)
        if local is not None:
            # the gap is Hertz's quadratic over every patch the fit's loads make: the half-space
            # solution is Hertz's for that curvature (translation does not change it)
            curvature, lowest = local
            stiff[i], lift[i], err[i] = c_of(curvature), -lowest, 0.0
            continue
        sep = hs.wheel_rail_separation(profile, float(ph), grid, transverse_curvature)
        approaches = d_round - lift_traj[i]
        forces = np.array([hs.solve_normal_contact(grid, sep, float(a)).force for a in approaches])
        y = forces ** (2.0 / 3.0)
        slope, intercept = np.polyfit(approaches, y, 1)
        stiff[i] = slope**1.5 / c_h
        lift[i] = intercept / slope
        fitted = stiff[i] * c_h * np.clip(approaches + lift[i], 0.0, None) ** 1.5
        err[i] = float(np.max(np.abs(fitted / forces - 1.0)))
    return HalfSpaceFit(phi=phi, lift=lift, stiffness=stiff, fit_error=err)


def _quadratic_patch(
    profile: WheelProfile, phi: float, x: FloatArray, deepest: float, tolerance: float
) -> tuple[float, float] | None:
    """(A, lowest separation) when the separation along the rolling line is a parabola A·(x −
    x₀)² + s₀ to within ``tolerance`` wherever the fit's deepest approach ``deepest`` (from the
    separation's minimum) overlaps it; None otherwise."""
    r_w = profile.r_w
    alpha = np.arcsin(x / r_w)
    dev, _ = profile.deviation(phi + alpha)
    along = x**2 / (2.0 * r_w) - dev * np.cos(alpha)
    low = float(along.min())
    inside = along < low + 1.5 * deepest
    if inside.sum() < 5 or inside[0] or inside[-1]:
        return None
    xs, ys = x[inside], along[inside]
    c2, c1, c0 = np.polyfit(xs, ys, 2)
    if c2 <= 0.0:
        return None
    if float(np.max(np.abs(np.polyval((c2, c1, c0), xs) - ys))) > tolerance:
        return None
    return float(c2), float(c0 - c1 * c1 / (4.0 * c2))


def _local_hertz(
    c_h: float, e_star: float, transverse_curvature: float
) -> Callable[[float], float]:
    """s(A): Hertz's constant for the gap A·x² + B·y², relative to ``c_h``."""

    def factor(a_curvature: float) -> float:
        _, _, delta, _ = hertz_ellipse(a_curvature, transverse_curvature, e_star, 1.0e5)
        return float(1.0e5 / delta**1.5 / c_h)

    return factor


def halfspace_profile(profile: WheelProfile, fit: HalfSpaceFit) -> WheelProfile:
    """The pointwise profile of the ``halfspace`` law from its fit (linear between the fitted
    rotations; round, z = 0 and s = 1, outside them)."""
    if fit.phi.size == 0:
        return replace(profile, pointwise=True)
    n = len(profile.table) - 1
    step = TWO_PI / n
    idx = np.arange(int(math.ceil(fit.phi[0] / step)), int(math.floor(fit.phi[-1] / step)) + 1)
    theta = idx * step
    lift = np.interp(theta, fit.phi, fit.lift)
    stiff = np.interp(theta, fit.phi, fit.stiffness)
    return _with_tables(profile, idx, lift, stiff)


def contact_profile(
    contact: ContactParams, track: TrackParams, wheel: WheelParams, c_h: float, half: float
) -> WheelProfile:
    """The profile the contact kernel reads for ``wheel`` under ``contact.law``."""
    profile = WheelProfile.from_params(wheel)
    if contact.law == "line":
        return profile
    if profile.healthy:
        return replace(profile, pointwise=True)  # round: both laws are Hertz's, z = 0, s = 1
    if contact.law == "trajectory":
        return trajectory_profile(profile, half)
    e_star = effective_modulus(contact.e_w, contact.nu_w, track.e_r, track.nu_r)
    _, b_cur = curvature_sums(wheel.r_w, track.rail_crown_radius, contact.wheel_transverse_radius)
    canonical, turn = canonical_wheel(wheel)
    fit = cached_fit(WheelProfile.from_params(canonical), canonical, c_h, e_star, b_cur, half)
    return halfspace_profile(profile, replace(fit, phi=fit.phi - turn))


def needs_halfspace_fit(contact: ContactParams, wheel: WheelParams) -> bool:
    """Whether this wheel's contact is the half-space's fit (a round wheel's is Hertz's law)."""
    return contact.law == "halfspace" and bool(wheel.defects)


CANONICAL_ANGLE = math.pi
"""Where the first defect of a wheel sits when it is fitted (away from θ = 0, where a fit's
rotations would wrap)."""


def canonical_wheel(wheel: WheelParams) -> tuple[WheelParams, float]:
    """The wheel turned so that its first defect sits at :data:`CANONICAL_ANGLE`, and the turn
    Δ [rad]. The half-space's answer depends on the tread's shape, not on where the defect is:
    a wheel's fit at rotation φ is its canonical wheel's at φ + Δ, so every run of a defect
    shares one fit, whatever speed or impact position puts its defect at another angle."""
    if not wheel.defects:
        return wheel, 0.0
    turn = CANONICAL_ANGLE - wheel.defects[0].angle
    defects = tuple(
        d.model_copy(update={"angle": (d.angle + turn) % TWO_PI}) for d in wheel.defects
    )
    return wheel.model_copy(update={"defects": defects}), turn


FIT_CACHE_SIZE = 256
_FITS: dict[str, HalfSpaceFit] = {}
"""The half-space fits this process has used, by :func:`fit_key`."""


def fit_key(wheel: WheelParams, c_h: float, e_star: float, b_cur: float, half: float) -> str:
    """Hash of what a half-space fit depends on: the wheel (its radius and defects), C_H, E*,
    the transverse curvature, the contact line's half-length, the fit's settings and the code
    that makes it — none of speed, load, track or position, so every run of a library on one
    defect shares it."""
    digest = hashlib.sha256(wheel.model_dump_json().encode())
    settings = (c_h, e_star, b_cur, half, HALFSPACE_ROLL_STEP, HALFSPACE_ELEMENT, HALFSPACE_LOADS)
    digest.update(repr(settings).encode())
    digest.update(_code_digest())
    return digest.hexdigest()[:32]


@functools.cache
def _code_digest() -> bytes:
    """Hash of the code a fit runs (read once per process)."""
    digest = hashlib.sha256()
    for module in (__file__, hs.__file__, wheel_module.__file__):
        digest.update(Path(module).read_bytes())
    return digest.digest()


def cached_fit(
    profile: WheelProfile,
    wheel: WheelParams,
    c_h: float,
    e_star: float,
    b_cur: float,
    half: float,
    cache_dir: Path | None = None,
) -> HalfSpaceFit:
    """:func:`halfspace_fit`, kept on disk like the modal track (``cache_dir``, else
    ``$SCALEWATCH_CACHE_DIR`` or ``~/.cache/scalewatch``, under ``halfspace/``; written atomically)
    and in this process: a fit costs seconds, and the processes of a library build share it."""
    key = fit_key(wheel, c_h, e_star, b_cur, half)
    fit = _FITS.get(key)
    if fit is not None:
        return fit
    root = cache_dir or Path(
        os.environ.get("SCALEWATCH_CACHE_DIR", Path.home() / ".cache" / "scalewatch")
    )
    path = root / "halfspace" / f"{key}.npz"
    fit = _read_fit(path)
    if fit is None:
        fit = halfspace_fit(profile, c_h, e_star, b_cur, half)
        _write_fit(path, fit)
    if len(_FITS) >= FIT_CACHE_SIZE:
        _FITS.pop(next(iter(_FITS)))
    _FITS[key] = fit
    return fit


def _read_fit(path: Path) -> HalfSpaceFit | None:
    if not path.exists():
        return None
    try:
        with np.load(path) as data:
            return HalfSpaceFit(**{name: data[name] for name in HalfSpaceFit.__dataclass_fields__})
    except (OSError, ValueError, KeyError):
        return None  # unreadable (a partial copy, an old layout): fit again


def _write_fit(path: Path, fit: HalfSpaceFit) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, **{name: getattr(fit, name) for name in HalfSpaceFit.__dataclass_fields__})
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
