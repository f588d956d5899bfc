"""Unilateral gaps in the sleepers' support: hanging sleepers and loose rails (Simulator III).

A gapped link (``TrackParams.gaps``) is the pad between the rail node above a sleeper and the
sleeper (``rail_sleeper``) or the spring and damper between the sleeper and its ballast mass
(``sleeper_ballast``, k_s34, c_s34). It is left out of the linear K and C and acts as a
nonlinear force on its two DOFs. With Δ the compression of the link (displacements down
positive: Δ = q_upper − q_lower) and g its gap,

    f = max(0, k·δ + c·r(δ)·Δ̇)   while δ = Δ − g > 0,   f = 0   while δ ≤ 0,
    r(δ) = min(1, δ / δ_r),

a compression spring that engages once the gap has closed, with a damper that acts only while
it is closed and never lets the link pull (the same clipping as the contact's damping). The
damper comes in over the first δ_r = 10 µm of closure (``DAMPING_RAMP``): a Kelvin–Voigt link
would jump from 0 to c·Δ̇ at the instant it closes, the unphysical force at first touch that
Hunt & Crossley (1975, J. Appl. Mech. 42, 440–445) removed by damping in proportion to the
penetration, and a jump the Newton–Raphson of a step cannot converge on (it cycles between the
open and the closed link). 10 µm is a thirtieth of a pad's static compression under a wheel
(about 0.3 mm), so a closed link has its full damping. The link
pushes the upper DOF up (−f) and the lower one down (+f). Its DOFs are constant, so the solver
keeps them in the nonlinear set S of every step (docs/model.md, §4).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import NDArray

from simulator.params import TrackParams
from simulator.track import TrackLayout, support_factors

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
DAMPING_RAMP = 1e-5
"""δ_r [m]: the closure over which a gapped link's damper comes in (module docstring)."""


@dataclass(frozen=True)
class GapLinks:
    """The gapped links of a track: their DOFs, stiffness, damping and gaps."""

    sleepers: IntArray  # sleeper number of each link (1 = first)
    rail_sleeper: NDArray[np.bool_]  # True: the pad; False: sleeper–ballast
    upper: IntArray  # global DOF of the upper end of each link
    lower: IntArray  # and of its lower end
    stiffness: FloatArray  # [N/m]
    damping: FloatArray  # [N·s/m]
    gap: FloatArray  # [m]
    dofs: IntArray  # the links' DOFs, each once
    up: IntArray  # position of each link's upper DOF in ``dofs``
    lo: IntArray  # and of its lower DOF

    @classmethod
    def build(cls, track: TrackParams, layout: TrackLayout) -> GapLinks | None:
        """The gapped links of ``track`` (None when it has none)."""
        if not track.gaps:
            return None
        pad, ballast = support_factors(track)
        rail_w = layout.rail[layout.sleeper_node, 0]
        upper, lower, k, c = [], [], [], []
        for gap in track.gaps:
            i = gap.sleeper - 1
            if gap.where == "rail_sleeper":
                upper.append(rail_w[i])
                lower.append(layout.sleeper[i])
                k.append(track.k_pad * pad[i])
                c.append(track.c_pad * pad[i])
            else:
                upper.append(layout.sleeper[i])
                lower.append(layout.ballast[i])
                k.append(track.k_s34 * ballast[i])
                c.append(track.c_s34 * ballast[i])
        position: dict[int, int] = {}
        for d in (*upper, *lower):
            position.setdefault(int(d), len(position))
        return cls(
            sleepers=np.array([g.sleeper for g in track.gaps], dtype=np.int64),
            rail_sleeper=np.array([g.where == "rail_sleeper" for g in track.gaps]),
            upper=np.array(upper, dtype=np.int64),
            lower=np.array(lower, dtype=np.int64),
            stiffness=np.array(k, dtype=np.float64),
            damping=np.array(c, dtype=np.float64),
            gap=np.array([g.gap for g in track.gaps], dtype=np.float64),
            dofs=np.fromiter(position, dtype=np.int64, count=len(position)),
            up=np.array([position[int(d)] for d in upper], dtype=np.int64),
            lo=np.array([position[int(d)] for d in lower], dtype=np.int64),
        )

    def __len__(self) -> int:
        return len(self.gap)

    def link_forces(self, q: FloatArray, v: FloatArray) -> FloatArray:
        """Force in every gapped link, compression positive, from the global q and q̇ [N]
        (rows: time if q is 2-D)."""
        return self._forces(
            q[..., self.upper] - q[..., self.lower], v[..., self.upper] - v[..., self.lower]
        )[0]

    def openings(self, q: FloatArray) -> FloatArray:
        """How far every gapped link is open, max(0, g − Δ) [m]."""
        return np.maximum(0.0, self.gap - (q[..., self.upper] - q[..., self.lower]))

    def _forces(
        self, compression: FloatArray, rate: FloatArray
    ) -> tuple[FloatArray, NDArray[np.bool_], FloatArray]:
        """Each link's force, whether it acts, and its damper's share r(δ)."""
        closure = compression - self.gap
        ramp = np.clip(closure / DAMPING_RAMP, 0.0, 1.0)
        trial = self.stiffness * closure + self.damping * ramp * rate
        active = (closure > 0.0) & (trial > 0.0)
        return np.where(active, trial, 0.0), active, ramp

    def evaluate(
        self, q_g: FloatArray, v_g: FloatArray, c_v: float
    ) -> tuple[FloatArray, FloatArray]:
        """Generalised forces on ``dofs`` (down positive) and their tangent
        ∂F/∂q + c_v·∂F/∂q̇, for the displacements ``q_g`` and velocities ``v_g`` of ``dofs``.

        ``c_v`` is ∂q̇/∂q of the integrator (γ/(βΔt) for Newmark; 0 for a static solve).
        """
        rate = v_g[self.up] - v_g[self.lo]
        f, active, ramp = self._forces(q_g[self.up] - q_g[self.lo], rate)
        n = len(self.dofs)
        forces = np.zeros(n)
        np.add.at(forces, self.up, -f)
        np.add.at(forces, self.lo, f)
        # ∂f/∂δ gains c·Δ̇/δ_r while the damper comes in (r < 1)
        d_closure = self.stiffness + np.where(ramp < 1.0, self.damping * rate / DAMPING_RAMP, 0.0)
        slope = np.where(active, d_closure + c_v * self.damping * ramp, 0.0)
        jac = np.zeros((n, n))
        np.add.at(jac, (self.up, self.up), -slope)
        np.add.at(jac, (self.lo, self.lo), -slope)
        np.add.at(jac, (self.up, self.lo), slope)
        np.add.at(jac, (self.lo, self.up), slope)
        return forces, jac


def solve_static(
    stiffness: sp.spmatrix,
    force: FloatArray,
    gaps: GapLinks | None,
    *,
    tolerance: float = 1e-12,
    max_iterations: int = 50,
) -> FloatArray:
    """Static displacements under ``force`` of a structure whose linear stiffness (gapped
    links left out) is ``stiffness``: Newton on K·q = f + F_gap(q), from all gaps open [m]."""
    k = stiffness.tocsc()
    q = spla.spsolve(k, force)
    if gaps is None:
        return np.asarray(q)
    n = k.shape[0]
    for _ in range(max_iterations):
        g_forces, g_jac = gaps.evaluate(q[gaps.dofs], np.zeros(len(gaps.dofs)), 0.0)
        residual = k @ q - force
        residual[gaps.dofs] -= g_forces
        rows = np.repeat(gaps.dofs, len(gaps.dofs))
        cols = np.tile(gaps.dofs, len(gaps.dofs))
        tangent = k - sp.csc_matrix((g_jac.ravel(), (rows, cols)), shape=(n, n))
        dq = spla.spsolve(tangent.tocsc(), -residual)
        q = q + dq
        if np.max(np.abs(dq)) < tolerance:
            return np.asarray(q)
    raise RuntimeError("static solution with gaps did not converge")
