"""Non-Hertzian normal contact on the elastic half-space: the reference for the line contact.

Wheel and rail are each taken as an elastic half-space (their contact patch, ~15 mm, is small
beside their radii), the contact area as a grid of rectangular elements of uniform pressure
along (x, the rolling direction) and across (y) the rolling line. The surface displacement that
a uniform pressure p on one rectangle makes at the centre of another is p·A_ij with Love's
closed form (Love 1929, Phil. Trans. R. Soc. A 228, 377–420; Johnson 1985, *Contact Mechanics*,
eq. 3.25): for the two bodies together

    A_ij = 1/(π·E*) · ∫∫_rect_j dξ dη / √((x_i − ξ)² + (y_i − η)²).

Given the rigid approach δ of the two bodies and their undeformed separation s(x, y), the
pressures p ≥ 0 satisfy the no-penetration / no-tension conditions

    s − δ + A·p ≥ 0,   p ≥ 0,   p·(s − δ + A·p) = 0,

a linear complementarity problem with a symmetric positive definite A, solved by an active set
(Kalker 1990, *Three-dimensional elastic bodies in rolling contact*, ch. 2, the NORM
algorithm's "drop the tensile, add the penetrating" iteration). Only points inside the
geometric overlap s < δ can touch (the displacements A·p are ≥ 0), so the system is set up on
those alone.

The separation of a wheel with a scale or flat on a rail that is straight along x:

    s(x, y) = x²/(2R_W) − Δr(φ + asin(x/R_W))·cos(asin(x/R_W)) + B·y²,

the negative of the line contact's gap g (:mod:`simulator.contact`) plus the transverse term
B·y² = y²/2·(1/R_crown + 1/R_tread) (the tread is conical by default). The scale or flat is
taken as uniform across the patch's width, as the line contact takes it. δ here is the line
contact's z₁ − w: the approach of the wheel centre towards the rail measured from the round
wheel's first touch, so the three contact laws of :mod:`simulator.contact_laws` compare at the
same δ.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import cho_factor, cho_solve

from simulator.wheel import WheelProfile

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

MAX_ACTIVE_SET_ITERATIONS = 200


def _quadrant_integral(x: FloatArray, y: FloatArray) -> FloatArray:
    """∫₀^x ∫₀^y dξ dη / √(ξ² + η²), odd in x and in y: x·asinh(y/x) + y·asinh(x/y)."""
    ax, ay = np.abs(x), np.abs(y)
    with np.errstate(divide="ignore", invalid="ignore"):
        value = np.where(ax > 0, ax * np.arcsinh(ay / np.where(ax > 0, ax, 1.0)), 0.0) + np.where(
            ay > 0, ay * np.arcsinh(ax / np.where(ay > 0, ay, 1.0)), 0.0
        )
    return np.sign(x) * np.sign(y) * value


def rectangle_influence(
    dx_offset: FloatArray, dy_offset: FloatArray, hx: float, hy: float, e_star: float
) -> FloatArray:
    """Surface displacement [m per Pa] at offset (dx, dy) from the centre of an hx × hy
    rectangle of uniform pressure, both bodies together (Love 1929; Johnson eq. 3.25)."""
    x1, x2 = dx_offset + hx / 2, dx_offset - hx / 2
    y1, y2 = dy_offset + hy / 2, dy_offset - hy / 2
    total = (
        _quadrant_integral(x1, y1)
        - _quadrant_integral(x2, y1)
        - _quadrant_integral(x1, y2)
        + _quadrant_integral(x2, y2)
    )
    return total / (math.pi * e_star)


@dataclass(frozen=True)
class HalfSpaceGrid:
    """A regular grid of nx × ny elements of size hx × hy centred on the rolling line."""

    x: FloatArray  # element centres along the rolling direction [m] (nx,)
    y: FloatArray  # element centres across it [m] (ny,)
    e_star: float  # contact modulus E* [Pa]

    @classmethod
    def covering(cls, half_x: float, half_y: float, h: float, e_star: float) -> HalfSpaceGrid:
        """Elements of size h over [−half_x, half_x] × [−half_y, half_y] (rounded up)."""
        nx = 2 * math.ceil(half_x / h)
        ny = 2 * math.ceil(half_y / h)
        x = (np.arange(nx) - (nx - 1) / 2) * h
        y = (np.arange(ny) - (ny - 1) / 2) * h
        return cls(x=x, y=y, e_star=e_star)

    @property
    def hx(self) -> float:
        return float(self.x[1] - self.x[0])

    @property
    def hy(self) -> float:
        return float(self.y[1] - self.y[0])

    @property
    def element_area(self) -> float:
        return self.hx * self.hy

    @cached_property
    def kernel(self) -> FloatArray:
        """Influence of one element on another |i| columns and |j| rows away, (ny, nx)."""
        di = np.arange(len(self.x), dtype=np.float64) * self.hx
        dj = np.arange(len(self.y), dtype=np.float64) * self.hy
        return rectangle_influence(di[None, :], dj[:, None], self.hx, self.hy, self.e_star)

    def influence(self, flat_index: NDArray[np.int64]) -> FloatArray:
        """Influence matrix among the elements of ``flat_index`` (row-major over (ny, nx))."""
        nx = len(self.x)
        ix, iy = flat_index % nx, flat_index // nx
        return self.kernel[np.abs(iy[:, None] - iy[None, :]), np.abs(ix[:, None] - ix[None, :])]


@dataclass(frozen=True)
class ContactSolution:
    """The pressure field of one normal-contact solve."""

    pressure: FloatArray  # (ny, nx) [Pa]
    force: float  # total normal force [N]
    approach: float  # rigid approach δ [m]
    iterations: int

    @property
    def contact(self) -> BoolArray:
        return self.pressure > 0.0


def solve_normal_contact(
    grid: HalfSpaceGrid, separation: FloatArray, approach: float, tol: float = 1e-12
) -> ContactSolution:
    """Pressures for the rigid approach ``approach`` of bodies ``separation`` (ny, nx) apart.

    Active set: start from the geometric overlap; solve A_CC·p_C = δ − s_C on the set C; drop
    every element with p < 0; add every element of the overlap that penetrates; repeat until
    neither happens (Kalker 1990, §2.3). ``tol`` [m] is the penetration an element may keep.
    """
    h = separation - approach  # the gap before deformation
    candidates = np.flatnonzero(h.ravel() < 0.0)
    pressure = np.zeros(h.size)
    if candidates.size == 0:
        return ContactSolution(pressure.reshape(h.shape), 0.0, approach, 0)
    a_cand = grid.influence(candidates)
    rhs = -h.ravel()[candidates]
    # Hertz's contact holds the half of the overlap that is deepest (a² = R·δ against the
    # overlap's 2R·δ): start there, the iteration adds what penetrates
    active = rhs > 0.5 * rhs.max()
    p_cand = np.zeros(candidates.size)
    iteration = 0
    for iteration in range(1, MAX_ACTIVE_SET_ITERATIONS + 1):  # noqa: B007 (counted, returned)
        while True:
            idx = np.flatnonzero(active)
            p_cand[:] = 0.0
            if idx.size == 0:
                break
            factor = cho_factor(a_cand[np.ix_(idx, idx)], check_finite=False)
            p_cand[idx] = cho_solve(factor, rhs[idx], check_finite=False)
            tensile = p_cand[idx] < 0.0
            if not tensile.any():
                break
            active[idx[tensile]] = False
        gap = a_cand @ p_cand - rhs  # deformed gap at every candidate
        penetrating = (~active) & (gap < -tol)
        if not penetrating.any():
            break
        active |= penetrating
    else:
        raise RuntimeError("the half-space contact's active set did not settle")
    pressure[candidates] = p_cand
    force = float(p_cand.sum() * grid.element_area)
    return ContactSolution(pressure.reshape(h.shape), force, approach, iteration)


def wheel_rail_separation(
    profile: WheelProfile, phi: float, grid: HalfSpaceGrid, transverse_curvature: float
) -> FloatArray:
    """Undeformed separation s(x, y) of the wheel at rotation φ and a straight rail (ny, nx)."""
    r_w = profile.r_w
    alpha = np.arcsin(grid.x / r_w)
    dev, _ = profile.deviation(phi + alpha)
    along = grid.x**2 / (2.0 * r_w) - dev * np.cos(alpha)
    return along[None, :] + transverse_curvature * grid.y[:, None] ** 2
