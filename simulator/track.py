"""Track: Euler–Bernoulli rail elements on pads, sleepers and a three-layer roadbed.

Vertical model, displacements positive downwards, measured from the unloaded track (the track's
own weight is left out, as a tared pad-load sensor reports only what the train adds). Per sleeper
i: a rail pad (k_pad, c_pad) between the rail node above the sleeper and the sleeper mass m_sl;
under it ballast m_s3, subballast m_s2 and soil m_s1 in a vertical chain (k_s34, k_s23, k_s12,
k_s01 to the ground) and joined by shear springs and dampers to the same layer under the
neighbouring sleepers (k_s33, k_s22, k_s11). The rail ends are free, at the first and the last
sleeper.

DOFs are numbered along the track so that the matrices are banded: for every rail node its
deflection w and rotation θ = dw/dx, and after the node above a sleeper that sleeper's four
masses (sleeper, ballast, subballast, soil).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from simulator.params import TrackParams

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


def beam_stiffness(ei: float, length: float) -> FloatArray:
    """Euler–Bernoulli element stiffness for DOFs (w1, θ1, w2, θ2)."""
    el = length
    return (ei / el**3) * np.array(
        [
            [12, 6 * el, -12, 6 * el],
            [6 * el, 4 * el**2, -6 * el, 2 * el**2],
            [-12, -6 * el, 12, -6 * el],
            [6 * el, 2 * el**2, -6 * el, 4 * el**2],
        ]
    )


def beam_consistent_mass(mass_per_length: float, length: float) -> FloatArray:
    """Consistent mass matrix of the Hermite beam element (w1, θ1, w2, θ2)."""
    el = length
    return (mass_per_length * el / 420.0) * np.array(
        [
            [156, 22 * el, 54, -13 * el],
            [22 * el, 4 * el**2, 13 * el, -3 * el**2],
            [54, 13 * el, 156, -22 * el],
            [-13 * el, -3 * el**2, -22 * el, 4 * el**2],
        ]
    )


def timoshenko_stiffness(ei: float, kga: float, length: float) -> FloatArray:
    """Timoshenko beam element stiffness for (w1, θ1, w2, θ2), φ = 12EI/(κGA·l²).

    Przemieniecki (1968), *Theory of Matrix Structural Analysis*, McGraw-Hill, §5.6; with θ the
    rotation of the cross-section. φ = 0 gives :func:`beam_stiffness`.
    """
    el = length
    phi = 12 * ei / (kga * el**2)
    return (ei / ((1 + phi) * el**3)) * np.array(
        [
            [12, 6 * el, -12, 6 * el],
            [6 * el, (4 + phi) * el**2, -6 * el, (2 - phi) * el**2],
            [-12, -6 * el, 12, -6 * el],
            [6 * el, (2 - phi) * el**2, -6 * el, (4 + phi) * el**2],
        ]
    )


def timoshenko_mass(
    mass_per_length: float, rho_i: float, ei: float, kga: float, length: float
) -> FloatArray:
    """Consistent Timoshenko element mass: translation plus rotary inertia ρI (Przemieniecki).

    φ = 12EI/(κGA·l²); φ = 0 and ρI = 0 give :func:`beam_consistent_mass`.
    """
    el = length
    p = 12 * ei / (kga * el**2)
    a = mass_per_length * el / (210 * (1 + p) ** 2)
    m11 = 70 * p**2 + 147 * p + 78
    m12 = (35 * p**2 + 77 * p + 44) * el / 4
    m13 = 35 * p**2 + 63 * p + 27
    m14 = (35 * p**2 + 63 * p + 26) * el / 4
    m22 = (7 * p**2 + 14 * p + 8) * el**2 / 4
    m24 = (7 * p**2 + 14 * p + 6) * el**2 / 4
    translation = a * np.array(
        [
            [m11, m12, m13, -m14],
            [m12, m22, m14, -m24],
            [m13, m14, m11, -m12],
            [-m14, -m24, -m12, m22],
        ]
    )
    b = rho_i / (30 * (1 + p) ** 2 * el)
    r12 = (3 - 15 * p) * el
    r22 = (10 * p**2 + 5 * p + 4) * el**2
    r24 = (5 * p**2 - 5 * p - 1) * el**2
    rotary = b * np.array(
        [
            [36, r12, -36, r12],
            [r12, r22, -r12, r24],
            [-36, -r12, 36, -r12],
            [r12, r24, -r12, r22],
        ]
    )
    return translation + rotary


def geometric_stiffness(axial_force: float, length: float) -> FloatArray:
    """Geometric (stress) stiffness of a beam element under axial force N, tension positive.

    K_G = N/(30l)·[[36, 3l, −36, 3l], [3l, 4l², −3l, −l²], …] (Przemieniecki 1968, §15): a
    compressive N lowers the bending stiffness, as in the beam-column equation.
    """
    el = length
    return (axial_force / (30 * el)) * np.array(
        [
            [36, 3 * el, -36, 3 * el],
            [3 * el, 4 * el**2, -3 * el, -(el**2)],
            [-36, -3 * el, 36, -3 * el],
            [3 * el, -(el**2), -3 * el, 4 * el**2],
        ]
    )


def rail_shear_parameter(track: TrackParams, length: float) -> float:
    """φ = 12EI/(κGA·l²) of the rail elements; 0 for Euler–Bernoulli."""
    if track.rail_beam != "timoshenko":
        return 0.0
    kga = track.shear_coefficient * track.shear_modulus * track.a_r
    return 12 * track.e_r * track.j_ry / (kga * length**2)


def rail_element_matrices(track: TrackParams, length: float) -> tuple[FloatArray, FloatArray]:
    """Stiffness (with the axial force's geometric stiffness) and mass of one rail element."""
    ei = track.e_r * track.j_ry
    if track.rail_beam == "timoshenko":
        kga = track.shear_coefficient * track.shear_modulus * track.a_r
        k = timoshenko_stiffness(ei, kga, length)
        m = timoshenko_mass(track.m_r, track.rho_r * track.j_ry, ei, kga, length)
    else:
        k = beam_stiffness(ei, length)
        m = beam_consistent_mass(track.m_r, length)
    if track.axial_force != 0.0:
        k = k + geometric_stiffness(track.axial_force, length)
    return k, m


def timoshenko_pinned_frequency(track: TrackParams, span: float, mode: int = 1) -> float:
    """Frequency of a simply supported Timoshenko beam of ``span``, mode n [Hz].

    With k = nπ/span, the lower root in ω² of EI·k⁴ − ρA·ω² − ρI·(1 + E/(κG))·k²·ω² +
    (ρ²I/(κG))·ω⁴ = 0 (Timoshenko 1921; Han, Benaroya & Wei 1999, J. Sound Vib. 225, 935–988).
    """
    k = mode * np.pi / span
    ei = track.e_r * track.j_ry
    rho, i, kg = track.rho_r, track.j_ry, track.shear_coefficient * track.shear_modulus
    a2 = rho**2 * i / kg
    a1 = -(track.m_r + rho * i * (1 + track.e_r / kg) * k**2)
    a0 = ei * k**4
    omega2 = (-a1 - np.sqrt(a1**2 - 4 * a2 * a0)) / (2 * a2)
    return float(np.sqrt(omega2) / (2 * np.pi))


def beam_column_frequency(track: TrackParams, span: float, mode: int = 1) -> float:
    """Simply supported Euler–Bernoulli beam under axial force N: ω² = (EI·k⁴ + N·k²)/m [Hz]."""
    k = mode * np.pi / span
    omega2 = (track.e_r * track.j_ry * k**4 + track.axial_force * k**2) / track.m_r
    return float(np.sqrt(omega2) / (2 * np.pi))


@dataclass(frozen=True)
class TrackLayout:
    """DOF numbers of the track (global, starting at ``offset``)."""

    rail: IntArray  # (n_nodes, 2): w, θ of each rail node
    sleeper: IntArray  # (n_sleepers,)
    ballast: IntArray  # m_s3
    subballast: IntArray  # m_s2
    soil: IntArray  # m_s1
    sleeper_node: IntArray  # rail node above each sleeper
    element_length: float
    n_dofs: int  # number of track DOFs

    @property
    def sleeper_x(self) -> FloatArray:
        """Track positions of the sleepers [m]."""
        return self.sleeper_node.astype(np.float64) * self.element_length


def track_layout(track: TrackParams, offset: int) -> TrackLayout:
    """Number the track's DOFs from ``offset`` in along-track order (banded matrices)."""
    epb = track.elements_per_bay
    n_nodes = (track.n_sleepers - 1) * epb + 1
    rail = np.zeros((n_nodes, 2), dtype=np.int64)
    sleeper_dofs = np.zeros((track.n_sleepers, 4), dtype=np.int64)
    k = offset
    for node in range(n_nodes):
        rail[node] = (k, k + 1)
        k += 2
        if node % epb == 0:
            sleeper_dofs[node // epb] = np.arange(k, k + 4)
            k += 4
    return TrackLayout(
        rail=rail,
        sleeper=sleeper_dofs[:, 0],
        ballast=sleeper_dofs[:, 1],
        subballast=sleeper_dofs[:, 2],
        soil=sleeper_dofs[:, 3],
        sleeper_node=np.arange(track.n_sleepers, dtype=np.int64) * epb,
        element_length=track.l_sl / epb,
        n_dofs=k - offset,
    )


class _Assembler:
    """Collects (row, col, value) triplets of symmetric matrices."""

    def __init__(self) -> None:
        self.rows: list[IntArray] = []
        self.cols: list[IntArray] = []
        self.vals: list[FloatArray] = []

    def blocks(self, dofs: IntArray, matrix: FloatArray) -> None:
        """The same element matrix on every row of ``dofs`` (elements × element DOFs)."""
        n_elements, n = dofs.shape
        self.rows.append(np.repeat(dofs, n, axis=1).ravel())
        self.cols.append(np.tile(dofs, (1, n)).ravel())
        self.vals.append(np.tile(np.asarray(matrix, dtype=float).ravel(), n_elements))

    def link(self, a: IntArray, b: IntArray | None, value: float | FloatArray) -> None:
        """Springs or dampers of ``value`` (one, or one per link) between DOFs ``a`` and ``b``
        (None: the ground)."""
        a = np.atleast_1d(a)
        ones = np.broadcast_to(np.asarray(value, dtype=float), (len(a),)).copy()
        self.rows.append(a)
        self.cols.append(a)
        self.vals.append(ones)
        if b is not None:
            b = np.atleast_1d(b)
            self.rows.extend([b, a, b])
            self.cols.extend([b, b, a])
            self.vals.extend([ones, -ones, -ones])

    def diagonal(self, dofs: IntArray, value: float) -> None:
        self.rows.append(np.atleast_1d(dofs))
        self.cols.append(np.atleast_1d(dofs))
        self.vals.append(np.full(len(np.atleast_1d(dofs)), value))

    def matrix(self, n: int) -> sp.csr_matrix:
        if not self.rows:
            return sp.csr_matrix((n, n))
        return sp.csr_matrix(
            (np.concatenate(self.vals), (np.concatenate(self.rows), np.concatenate(self.cols))),
            shape=(n, n),
        )


def support_factors(track: TrackParams) -> tuple[FloatArray, FloatArray]:
    """Per-sleeper factors on the pad and on the sleeper–ballast link (``support_changes``)."""
    pad = np.ones(track.n_sleepers)
    ballast = np.ones(track.n_sleepers)
    for change in track.support_changes:
        pad[change.sleeper - 1] *= change.pad_factor
        ballast[change.sleeper - 1] *= change.ballast_factor
    return pad, ballast


def gap_factors(track: TrackParams) -> tuple[FloatArray, FloatArray]:
    """Per sleeper 0 where the pad or the sleeper–ballast link is a gapped (nonlinear) link,
    1 elsewhere: the factors of the links that stay in the linear K and C."""
    pad = np.ones(track.n_sleepers)
    ballast = np.ones(track.n_sleepers)
    for gap in track.gaps:
        (pad if gap.where == "rail_sleeper" else ballast)[gap.sleeper - 1] = 0.0
    return pad, ballast


def assemble_track(
    track: TrackParams, layout: TrackLayout, n: int
) -> tuple[sp.csr_matrix, sp.csr_matrix, sp.csr_matrix]:
    """Mass, damping and stiffness matrices of the track in an n-DOF system."""
    m, c, k = _Assembler(), _Assembler(), _Assembler()
    le = layout.element_length
    ke, me = rail_element_matrices(track, le)
    element_dofs = np.concatenate([layout.rail[:-1], layout.rail[1:]], axis=1)
    k.blocks(element_dofs, ke)
    m.blocks(element_dofs, me)
    rail_w = layout.rail[layout.sleeper_node, 0]
    pad, ballast = support_factors(track)
    if track.gaps:
        # gapped links are nonlinear forces (simulator.gaps), not part of the linear K and C
        pad_linear, ballast_linear = gap_factors(track)
        pad, ballast = pad * pad_linear, ballast * ballast_linear
    k.link(rail_w, layout.sleeper, track.k_pad * pad)
    c.link(rail_w, layout.sleeper, track.c_pad * pad)
    chain: list[tuple[IntArray, IntArray, float | FloatArray, float | FloatArray]] = [
        (layout.sleeper, layout.ballast, track.k_s34 * ballast, track.c_s34 * ballast),
        (layout.ballast, layout.subballast, track.k_s23, track.c_s23),
        (layout.subballast, layout.soil, track.k_s12, track.c_s12),
    ]
    for upper, lower, kk, cc in chain:
        k.link(upper, lower, kk)
        c.link(upper, lower, cc)
    k.link(layout.soil, None, track.k_s01)
    c.link(layout.soil, None, track.c_s01)
    for layer, kk, cc in (
        (layout.ballast, track.k_s33, track.c_s33),
        (layout.subballast, track.k_s22, track.c_s22),
        (layout.soil, track.k_s11, track.c_s11),
    ):
        k.link(layer[:-1], layer[1:], kk)
        c.link(layer[:-1], layer[1:], cc)
    m.diagonal(layout.sleeper, track.m_sl)
    m.diagonal(layout.ballast, track.m_s3)
    m.diagonal(layout.subballast, track.m_s2)
    m.diagonal(layout.soil, track.m_s1)
    return m.matrix(n), c.matrix(n), k.matrix(n)


def support_stiffness(track: TrackParams) -> float:
    """Stiffness of one support: pad and roadbed in series, shear springs left out [N/m]."""
    return 1.0 / sum(
        1.0 / x for x in (track.k_pad, track.k_s34, track.k_s23, track.k_s12, track.k_s01)
    )


def winkler_deflection(x: FloatArray, load: float, ei: float, k_foundation: float) -> FloatArray:
    """Continuous Winkler beam under a point load: w = Pβ/(2k)·e^(−β|x|)(cos βx + sin β|x|).

    β = (k/(4EI))^(1/4), k the foundation modulus [N/m²] (Hetényi 1946, *Beams on Elastic
    Foundation*, University of Michigan Press).
    """
    beta = (k_foundation / (4 * ei)) ** 0.25
    ax = np.abs(x)
    return (
        load
        * beta
        / (2 * k_foundation)
        * np.exp(-beta * ax)
        * (np.cos(beta * ax) + np.sin(beta * ax))
    )


def pinned_pinned_frequency(track: TrackParams) -> float:
    """Euler–Bernoulli pinned–pinned frequency of the rail over one bay [Hz]."""
    return (np.pi / (2 * track.l_sl**2)) * np.sqrt(track.e_r * track.j_ry / track.m_r)
