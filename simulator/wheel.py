"""Wheel geometry: the radius R_W(θ) of a wheel with metal scales and flats (eqs 2–13).

The wheel profile is the nominal radius plus a radial deviation Δr(θ) over the material angle θ
(θ = 0 is the point in contact at t = 0; θ grows against the rolling, so the point at the bottom
at time t has θ = φ(t), the wheel's rotation). A scale adds metal (Δr > 0), a flat removes it
(Δr < 0). The corrected forms of the paper's equations are written out in docs/model.md.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import brentq

from simulator.params import FlatDefect, ScaleDefect, WheelParams

FloatArray = NDArray[np.float64]
TWO_PI = 2.0 * np.pi


def heaviside(x: FloatArray | float) -> FloatArray:
    """Heaviside step H(x) with H(0) = 1, as used to compose the zones in eqs (2)–(3)."""
    return np.where(np.asarray(x) >= 0.0, 1.0, 0.0)


def shape_functions(xi: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Quadratic shape functions N1, N2, N3 at ξ ∈ [0, 1], eq. (6) of the scale paper."""
    return (2 * xi - 1) * (xi - 1), 4 * xi * (1 - xi), xi * (2 * xi - 1)


def shape_function_derivatives(xi: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """dN_j/dξ of eq. (6)."""
    return 4 * xi - 3, 4 - 8 * xi, 4 * xi - 1


def quadratic_profile(
    theta: FloatArray, nodes: FloatArray, values: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Piecewise quadratic interpolation of the radius over N_P points, eqs (3)–(5).

    ``nodes`` are the N_P angles θ_1 < … < θ_NP (odd count: elements θ_i, θ_i+1, θ_i+2 with the
    mid-node in the middle, as in eq. (4)); ``values`` the radius deviation at them. Returns
    the deviation and its derivative d/dθ at ``theta``; zero outside [θ_1, θ_NP] (the zone's
    Heaviside steps of eqs (2)–(3)).
    """
    theta = np.asarray(theta, dtype=float)
    starts = nodes[0:-1:2]
    element = np.clip(np.searchsorted(starts, theta, side="right") - 1, 0, len(starts) - 1)
    t0 = nodes[2 * element]
    t2 = nodes[2 * element + 2]
    xi = (theta - t0) / (t2 - t0)  # eq. (5)
    n1, n2, n3 = shape_functions(xi)
    d1, d2, d3 = shape_function_derivatives(xi)
    v0, v1, v2 = values[2 * element], values[2 * element + 1], values[2 * element + 2]
    inside = heaviside(theta - nodes[0]) * heaviside(nodes[-1] - theta)  # zone II of eq. (2)
    value = inside * (n1 * v0 + n2 * v1 + n3 * v2)
    slope = inside * (d1 * v0 + d2 * v1 + d3 * v2) / (t2 - t0)
    return value, slope


def quadratic_profile_max(values: FloatArray) -> float:
    """Exact maximum of the piecewise quadratic through ``values`` (vertices included)."""
    v0, v1, v2 = values[0:-1:2], values[1::2], values[2::2]
    c1 = -3 * v0 + 4 * v1 - v2
    c2 = 2 * v0 - 4 * v1 + 2 * v2
    with np.errstate(divide="ignore", invalid="ignore"):
        xi = np.where(c2 < 0, -c1 / (2 * c2), -1.0)
    vertex = np.where((xi > 0) & (xi < 1), v0 + c1 * xi + c2 * xi**2, -np.inf)
    return float(max(values.max(), vertex.max()))


def layer_height(
    z: FloatArray, a: float, b: float, z0: float, n_z: float, n_x: float
) -> FloatArray:
    """Height X_CPk of one superellipse layer along the scale (eq. (8), corrected, Y = 0).

    X = a·[1 − |(Z − Z0)/b|^n_Z]^(1/n_X) for |Z − Z0| ≤ b, else 0. The paper prints the
    outer exponent as n_X; the superellipse of eq. (7) solved for X gives 1/n_X.
    """
    u = np.abs((z - z0) / b)
    inner = np.clip(1.0 - u**n_z, 0.0, None)
    return np.where(u <= 1.0, a * inner ** (1.0 / n_x), 0.0)


def alignment(z: FloatArray, b1: float, n_zc: float) -> FloatArray:
    """Alignment function Φ of eq. (12) at Y = 0: cos(πZ/(2b_P1))^(1/nzc), zero beyond ±b_P1."""
    c = np.cos(np.pi * np.clip(z / b1, -1.0, 1.0) / 2.0)
    return np.where(np.abs(z) <= b1, np.clip(c, 0.0, None) ** (1.0 / n_zc), 0.0)


def arc_rise(z: FloatArray, r_w: float, b1: float) -> FloatArray:
    """Rise of the wheel arc above the chord AB, √(R_W² − Z²) − R_WCP (eqs (9), (10))."""
    return np.sqrt(r_w**2 - z**2) - np.sqrt(r_w**2 - b1**2)


def scale_height_profile(z: FloatArray, scale: ScaleDefect, r_w: float, lam: float) -> FloatArray:
    """Height f_P(Z) of the scale above the nominal wheel surface (eqs (9), (11)–(13) corrected).

    f_P = Φ·[Σ_k X_k(Z) − (√(R_W² − Z²) − R_WCP)], with the layers measured from the chord AB.
    The base layer (k = 1) carries the sagitta: a_1 = s + λ·α_1 with s = R_W − R_WCP, the other
    layers a_k = λ·α_k; λ is set by :func:`scale_lambda` so that max f_P = h_max.
    """
    b1 = scale.length / 2
    sagitta = r_w - np.sqrt(r_w**2 - b1**2)
    stack = np.zeros_like(z)
    for k, layer in enumerate(scale.layers):
        a = lam * layer.height + (sagitta if k == 0 else 0.0)
        b = layer.half_length * scale.length
        stack += layer_height(z, a, b, layer.centre * scale.length, layer.n_z, layer.n_x)
    f = alignment(z, b1, scale.n_zc) * (stack - arc_rise(np.clip(z, -b1, b1), r_w, b1))
    return np.where(np.abs(z) <= b1, np.clip(f, 0.0, None), 0.0)


def scale_lambda(scale: ScaleDefect, r_w: float) -> float:
    """The layer-height factor λ for which the scale's highest point is h_max above R_W."""
    if scale.length / 2 >= r_w:
        raise ValueError(f"scale length {scale.length} m exceeds the wheel diameter")
    z = np.linspace(-scale.length / 2, scale.length / 2, 4001)

    def excess(lam: float) -> float:
        return float(scale_height_profile(z, scale, r_w, lam).max() - scale.height)

    hi = 1.0 * scale.height
    while excess(hi) < 0:
        hi *= 2.0
    return float(brentq(excess, 0.0, hi, xtol=1e-15, rtol=1e-13))


@functools.lru_cache(maxsize=4096)
def _scale_lambda_at_any_angle(scale: ScaleDefect, r_w: float) -> float:
    """:func:`scale_lambda`, kept per process: λ does not depend on where the scale sits on the
    wheel, and a library grid places the same scale at many angles."""
    return scale_lambda(scale, r_w)


def _wrap(theta: FloatArray) -> FloatArray:
    """Angle difference wrapped into [−π, π)."""
    return (theta + np.pi) % TWO_PI - np.pi


def scale_deviation(theta: FloatArray, scale: ScaleDefect, r_w: float) -> FloatArray:
    """Radial deviation of a scale over the whole wheel: zone II of eq. (2), zero elsewhere.

    The zone [θ_min, θ_max] around the centre θ_CP = ``scale.angle`` is divided into N_P − 1
    intervals; the profile between the points is the quadratic of eqs (3)–(6), built from
    f_P at the points (Z = R_W·sin(θ − θ_CP)). The result is normalised so that its maximum is
    exactly h_max.
    """
    lam = _scale_lambda_at_any_angle(scale.model_copy(update={"angle": 0.0}), r_w)
    half_angle = np.arcsin(scale.length / 2 / r_w)
    nodes = np.linspace(-half_angle, half_angle, scale.n_points)
    values = scale_height_profile(r_w * np.sin(nodes), scale, r_w, lam)
    values *= scale.height / quadratic_profile_max(values)
    local = _wrap(np.asarray(theta) - scale.angle)
    # zone II only (the profile is 0 outside it): the same numbers as evaluating everywhere,
    # element by element, at a twentieth of the cost for a wheel table of a whole revolution
    inside = (local >= nodes[0]) & (local <= nodes[-1])
    dev = np.zeros(local.shape)
    dev[inside], _ = quadratic_profile(local[inside], nodes, values)
    # a quadratic through non-negative nodes can dip a hair below zero between them (~1e-10 m)
    return np.clip(dev, 0.0, None)


def flat_deviation(theta: FloatArray, flat: FlatDefect, r_w: float) -> FloatArray:
    """Radial deviation of a wheel flat.

    Fresh flat: the chord of length L, Δr = R_W·cos β/cos(θ − θ_c) − R_W over |θ − θ_c| ≤ β,
    sin β = L/(2R_W); depth ≈ L²/(8R_W). Worn (rounded) flat: Δr = −(d/2)(1 + cos(2πs/L)) with
    s = R_W(θ − θ_c), d = L²/(16R_W) (Newton & Clark 1979, J. Mech. Eng. Sci. 21, 287–297,
    doi:10.1243/JMES_JOUR_1979_021_048_02).
    """
    local = _wrap(np.asarray(theta) - flat.angle)
    if flat.shape == "fresh":
        beta = np.arcsin(flat.length / 2 / r_w)
        inside = np.abs(local) <= beta
        chord = r_w * np.cos(beta) / np.cos(np.where(inside, local, 0.0)) - r_w
        return np.where(inside, np.minimum(chord, 0.0), 0.0)
    depth = flat.length**2 / (16 * r_w)
    s = r_w * local
    inside = np.abs(s) <= flat.length / 2
    return np.where(inside, -0.5 * depth * (1 + np.cos(TWO_PI * s / flat.length)), 0.0)


def defect_deviation(theta: FloatArray, wheel: WheelParams) -> FloatArray:
    """Sum of the radial deviations of all defects: R_W(θ) − R_W of eq. (2).

    Zones I and III keep the nominal radius; each defect contributes on its own zone II.
    """
    theta = np.asarray(theta, dtype=float)
    total = np.zeros_like(theta)
    for defect in wheel.defects:
        if isinstance(defect, ScaleDefect):
            total += scale_deviation(theta, defect, wheel.r_w)
        else:
            total += flat_deviation(theta, defect, wheel.r_w)
    return total


def fourier_truncate(values: FloatArray, n_harmonics: int) -> FloatArray:
    """Keep the mean and the first ``n_harmonics`` harmonics of a periodic uniform sampling."""
    spectrum = np.fft.rfft(values)
    spectrum[n_harmonics + 1 :] = 0.0
    return np.fft.irfft(spectrum, n=len(values))


@dataclass(frozen=True)
class WheelProfile:
    """The wheel's radius deviation tabulated uniformly over one revolution.

    The hot loop of the contact reads it by linear interpolation (:meth:`deviation`); the
    table spacing (2π/2^17 by default, 0.024 mm of tread) is far below the contact element.
    """

    r_w: float
    table: FloatArray  # Δr at θ_k = k·2π/n, k = 0..n (last = first)
    slope_table: FloatArray  # dΔr/dθ at the same points
    curvature_table: FloatArray  # d²Δr/dθ² at the same points

    @classmethod
    def from_params(cls, wheel: WheelParams) -> WheelProfile:
        """Build the table: the exact generated profile or its Fourier truncation (NH)."""
        n = wheel.table_points
        theta = np.arange(n, dtype=np.float64) * (TWO_PI / n)
        dev = defect_deviation(theta, wheel)
        if wheel.representation == "fourier":
            dev = fourier_truncate(dev, wheel.n_harmonics)
        step = TWO_PI / n
        slope = np.gradient(np.concatenate([dev[-1:], dev, dev[:1]]), step)[1:-1]
        curvature = np.gradient(np.concatenate([slope[-1:], slope, slope[:1]]), step)[1:-1]
        return cls(
            r_w=wheel.r_w,
            table=np.concatenate([dev, dev[:1]]),
            slope_table=np.concatenate([slope, slope[:1]]),
            curvature_table=np.concatenate([curvature, curvature[:1]]),
        )

    block: int = 256
    # An equivalent profile of a contact law other than the line contact's
    # (:mod:`simulator.contact_laws`): read at the wheel's rotation for every point of the
    # contact line, with a factor on the line stiffness at each rotation (None: ones).
    pointwise: bool = False
    stiffness: FloatArray | None = None

    @cached_property
    def stiffness_table(self) -> FloatArray:
        """The factor on the contact's line stiffness at each table point (ones by default)."""
        if self.stiffness is None:
            return np.ones_like(self.table)
        return np.ascontiguousarray(self.stiffness, dtype=np.float64)

    @cached_property
    def block_max(self) -> FloatArray:
        """Largest Δr (≥ 0) of each block of ``block`` table entries: a bound for the contact."""
        return np.maximum(self.table[:-1].reshape(-1, self.block).max(axis=1), 0.0)

    @cached_property
    def block_bounds(self) -> FloatArray:
        """Per block of ``block`` table entries: its largest Δr (≥ 0), and 1 where any of the
        three tables is non-zero on the block or at the entry after it (which the block's last
        interval interpolates to), else 0: the contact kernel skips the lookups of a round
        stretch of tread."""
        n = len(self.table) - 1
        ends = np.arange(self.block, n + 1, self.block)
        live = np.zeros(n // self.block)
        stiff = self.stiffness_table - 1.0
        for tab in (self.table, self.slope_table, self.curvature_table, stiff):
            nonzero = tab[:-1].reshape(-1, self.block).any(axis=1) | (tab[ends] != 0.0)
            live = np.maximum(live, nonzero.astype(np.float64))
        return np.ascontiguousarray(np.column_stack([self.block_max, live]))

    @property
    def healthy(self) -> bool:
        """True when the wheel is perfectly round."""
        return not np.any(self.table) and (
            self.stiffness is None or bool(np.all(self.stiffness == 1))
        )

    def deviation(self, theta: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Δr(θ) and dΔr/dθ at material angles ``theta`` [rad] (any real values)."""
        n = len(self.table) - 1
        pos = (np.asarray(theta) % TWO_PI) * (n / TWO_PI)
        k = np.minimum(pos.astype(np.int64), n - 1)
        frac = pos - k
        dev = self.table[k] + frac * (self.table[k + 1] - self.table[k])
        slope = self.slope_table[k] + frac * (self.slope_table[k + 1] - self.slope_table[k])
        return dev, slope

    def radius(self, theta: FloatArray) -> FloatArray:
        """R_W(θ) of eq. (2) [m]."""
        return self.r_w + self.deviation(theta)[0]

    @property
    def max_height(self) -> float:
        """Largest radius above nominal [m]."""
        return float(self.table.max())
