"""A reduced track: the state-space (complex) modes of the linear track, truncated, with the
static residual of the modes left out. A building block of the fast path (Simulator II).

The track's equations M·q̈ + C·q̇ + K·q = f (non-proportional damping: pads and roadbed) are
written in first-order symmetric form (Foss 1958; Tisseur & Meerbergen 2001, SIAM Rev. 43,
235–286):

    A·ẏ + B·y = F,   A = [[C, M], [M, 0]],   B = [[K, 0], [0, −M]],   y = [q, q̇],   F = [f, 0],

whose eigenpairs (λ_i, ψ_i) with ψ_iᵀ·A·ψ_i = 1 decouple it: ż_i = λ_i·z_i + φ_iᵀ·f, q = Σ φ_i·z_i
(φ_i the displacement half of ψ_i). Modes up to a cut-off frequency are kept; the others answer
quasi-statically, which the residual flexibility R = K⁻¹ − Σ_kept φ_i·φ_iᵀ/(−λ_i) restores
(the "modal acceleration" correction; Craig & Kurdila 2006, *Fundamentals of Structural
Dynamics*, §14.7).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
from numpy.typing import NDArray

from simulator.params import TrackParams
from simulator.track import TrackLayout, assemble_track, track_layout

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]


@dataclass(frozen=True)
class ModalTrack:
    """Kept complex modes of the track and the residual flexibility of the rest."""

    layout: TrackLayout
    eigenvalues: ComplexArray  # λ_i of the kept modes (one of each conjugate pair, Im λ ≥ 0)
    shapes: ComplexArray  # φ_i, (n_dofs, n_kept)
    residual: FloatArray  # R, (n_dofs, n_dofs)
    stiffness_inverse: FloatArray  # K⁻¹ (for checks)

    @classmethod
    def from_track(cls, track: TrackParams, cutoff_hz: float) -> ModalTrack:
        """Modes of ``track`` with |Im λ| ≤ 2π·cutoff (and real modes with |λ| ≤ that)."""
        layout = track_layout(track, 0)
        m, c, k = (x.toarray() for x in assemble_track(track, layout, layout.n_dofs))
        n = m.shape[0]
        zeros = np.zeros((n, n))
        a = np.block([[c, m], [m, zeros]])
        b = np.block([[k, zeros], [zeros, -m]])
        lam, psi = sla.eig(-b, a)
        omega_cut = 2 * np.pi * cutoff_hz
        keep = (lam.imag >= 0) & (np.abs(lam.imag) <= omega_cut) & (np.abs(lam) <= 4 * omega_cut)
        lam, psi = lam[keep], psi[:, keep]
        norm = np.einsum("ji,jk,ki->i", psi, a, psi)  # ψᵀAψ (plain transpose: A is symmetric)
        psi = psi / np.sqrt(norm)
        shapes = psi[:n]
        weight = np.where(np.abs(lam.imag) > 1e-9 * np.abs(lam), 2.0, 1.0)  # conjugate pairs
        static_kept = np.real((shapes * (weight / -lam)) @ shapes.T)
        k_inv = np.linalg.inv(k)
        return cls(
            layout=layout,
            eigenvalues=lam,
            shapes=shapes,
            residual=k_inv - static_kept,
            stiffness_inverse=k_inv,
        )

    @property
    def n_modes(self) -> int:
        """Kept modes (counting a conjugate pair once)."""
        return len(self.eigenvalues)

    def receptance(
        self, frequency_hz: float, rows: NDArray[np.int64], cols: NDArray[np.int64]
    ) -> ComplexArray:
        """H(iω)[rows, cols] of the reduced model: Σ φφᵀ/(iω − λ) + c.c. part + R [m/N]."""
        s = 2j * np.pi * frequency_hz
        phi_r, phi_c = self.shapes[rows], self.shapes[cols]
        pair = np.abs(self.eigenvalues.imag) > 1e-9 * np.abs(self.eigenvalues)
        direct = (phi_r / (s - self.eigenvalues)) @ phi_c.T
        mirror = (phi_r[:, pair].conj() / (s - self.eigenvalues[pair].conj())) @ phi_c[
            :, pair
        ].conj().T
        return direct + mirror + self.residual[np.ix_(rows, cols)]


def full_receptance(
    track: TrackParams, frequency_hz: float, rows: NDArray[np.int64], cols: NDArray[np.int64]
) -> ComplexArray:
    """H(iω)[rows, cols] = (K + iωC − ω²M)⁻¹ of the full track model [m/N]."""
    layout = track_layout(track, 0)
    m, c, k = (x.toarray() for x in assemble_track(track, layout, layout.n_dofs))
    w = 2 * np.pi * frequency_hz
    dynamic = k + 1j * w * c - w**2 * m
    unit = np.zeros((dynamic.shape[0], len(cols)), dtype=complex)
    unit[cols, np.arange(len(cols))] = 1.0
    return np.linalg.solve(dynamic, unit)[rows]
