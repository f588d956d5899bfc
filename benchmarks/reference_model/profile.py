"""Wheel defects and the wheel-centre trajectory they impose (the rolling-circle input).

A rigid wheel of radius R(θ) = R + Δr(θ) rolling without slip on a rigid, straight rail has
its centre at height H(ψ) = max_θ R(θ)·cos(θ − ψ) above the rail, ψ the material angle at the
bottom. Δz(ψ) = H(ψ) − R is the vertical input of the defect: the "wheel-centre trajectory"
or geometric-filter input used with a Hertz spring by Pieringer, Kropp & Nielsen (2014, Wear,
"The influence of contact modelling on simulated wheel/rail interaction due to wheel flats")
and by Steenbergen (2008, Vehicle Syst. Dyn., "The role of the contact geometry in wheel–rail
impact due to wheel flats: Part II") — the wheel pivots on a flat's edges, a scale lifts it
before its apex is under the centre.

Defects (implemented here from the scale paper's description, not from the simulator):

- ``scale``: the paper's three stacked layers (eqs 7–8: ((Z − Z_k0)/b_k)^n_Z + (X/a_k)^n_X = 1),
  progressively shorter and shifted towards the end that meets the rail first (Figs 1–3),
  smoothed by the alignment function of eq. (12), Φ = cos(πZ/L)^(1/nzc), nzc = 4; the layers
  are measured from the nominal tread (not from the chord AB: the same to O(L⁴/R³)) and scaled
  so that max Δr = h. Layer table (half-length/L, centre/L, relative height, n_Z, n_X): (0.5, 0,
  1, 2, 1), (0.34, −0.04, 0.6, 2, 2), (0.18, −0.08, 0.5, 2, 2) — docs/model.md's reading of
  Figs 1–3.
- ``flat`` ``fresh``: a sharp-edged chord of length L: Δr = R·cos β / cos(θ − θ_c) − R,
  sin β = L/(2R); depth R(1 − cos β) ≈ L²/(8R).
- ``flat`` ``worn``: rounded, Δr = −(d/2)(1 + cos(2πs/L)), d = L²/(16R) (Newton & Clark 1979,
  J. Mech. Eng. Sci. 21, 287–297).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

LAYERS = ((0.5, 0.0, 1.0, 2.0, 1.0), (0.34, -0.04, 0.6, 2.0, 2.0), (0.18, -0.08, 0.5, 2.0, 2.0))
NZC = 4.0
STEP = 5e-5
"""Arc-length step of the profile and trajectory tables [m]."""


@dataclass(frozen=True)
class Defect:
    """One defect on a wheel: ``kind`` scale or flat; ``shape`` fresh or worn for a flat."""

    kind: str
    length: float  # [m] along the tread
    height: float = 0.0  # [m] a scale's height; a flat's is its depth (see :meth:`depth`)
    shape: str = "worn"
    angle: float = 0.0  # [rad] centre, in the rolling direction from the contact at t = 0

    def depth(self, radius: float) -> float:
        """Truth height [m]: a scale's height, a flat's depth."""
        if self.kind == "scale":
            return self.height
        if self.shape == "fresh":
            beta = math.asin(self.length / (2 * radius))
            return radius * (1 - math.cos(beta))
        return self.length**2 / (16 * radius)


def radial_deviation(defect: Defect, radius: float, z: FloatArray) -> FloatArray:
    """Δr [m] at arc coordinates ``z`` [m] from the defect centre (z < 0 meets the rail first)."""
    L = defect.length
    if defect.kind == "scale":
        out = np.zeros_like(z)
        for b, z0, alpha, n_z, n_x in LAYERS:
            u = np.abs((z - z0 * L) / (b * L))
            inside = u < 1
            out[inside] += alpha * (1 - u[inside] ** n_z) ** (1 / n_x)
        out *= np.cos(np.clip(np.pi * z / L, -np.pi / 2, np.pi / 2)) ** (1 / NZC)
        out[np.abs(z) >= L / 2] = 0.0
        peak = out.max()
        return out * (defect.height / peak) if peak > 0 else out
    if defect.kind != "flat":
        raise ValueError(f"kind: {defect.kind!r} is neither scale nor flat")
    if defect.shape == "fresh":
        beta = math.asin(L / (2 * radius))
        theta = z / radius
        out = np.where(np.abs(theta) <= beta, radius * math.cos(beta) / np.cos(theta) - radius, 0.0)
        return np.minimum(out, 0.0)
    if defect.shape == "worn":
        d = L**2 / (16 * radius)
        return np.where(np.abs(z) <= L / 2, -0.5 * d * (1 + np.cos(2 * np.pi * z / L)), 0.0)
    raise ValueError(f"shape: {defect.shape!r} is neither fresh nor worn")


@numba.njit(cache=True)
def _envelope(
    sigma: FloatArray, theta: FloatArray, r_theta: FloatArray, radius: float, a: float
) -> FloatArray:
    out = np.empty(len(sigma))
    for i in range(len(sigma)):
        s = sigma[i]
        if -a < s < a:
            d = min(s + a, a - s)
            best = radius * math.cos(d)
        else:
            best = radius
        for j in range(len(theta)):
            v = r_theta[j] * math.cos(theta[j] - s)
            if v > best:
                best = v
        out[i] = best - radius
    return out


@dataclass(frozen=True)
class Trajectory:
    """Δz over σ = ψ − θ_c on a uniform grid; zero outside ±``half_width`` [rad]."""

    half_width: float
    step: float  # [rad]
    values: FloatArray  # [m]
    angle: float  # θ_c [rad]

    def at(self, psi: FloatArray) -> FloatArray:
        s = np.mod(psi - self.angle + np.pi, 2 * np.pi) - np.pi
        x = -self.half_width + self.step * np.arange(len(self.values))
        return np.interp(s, x, self.values, left=0.0, right=0.0)


def trajectory(defect: Defect | None, radius: float) -> Trajectory:
    """The wheel-centre lift Δz(ψ) [m] of a defect on a wheel of nominal ``radius`` [m]."""
    if defect is None:
        return Trajectory(0.01, 0.01, np.zeros(3), 0.0)
    if defect.kind == "flat" and defect.shape == "fresh":
        a = math.asin(0.5 * defect.length / radius) + 1e-12  # the chord's half-angle β
    else:
        a = 0.5 * defect.length / radius + 1e-9
    lift = 0.0 if defect.kind == "flat" else math.acos(radius / (radius + defect.height))
    half = a + lift + 0.01
    step = STEP / radius
    n = int(math.ceil(half / step))
    sigma: FloatArray = step * np.arange(-n, n + 1, dtype=np.float64)
    theta: FloatArray = sigma[np.abs(sigma) <= a]
    r_theta: FloatArray = radius + radial_deviation(defect, radius, radius * theta)
    values = _envelope(sigma, theta, r_theta, radius, a if defect.kind == "flat" else 0.0)
    return Trajectory(n * step, step, values, defect.angle)
