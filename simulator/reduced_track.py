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

import hashlib
import os
import tempfile
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

import simulator.track as track_module
from simulator.params import TrackParams
from simulator.track import TrackLayout, assemble_track, track_layout

FloatArray = NDArray[np.float64]
RAIL_SURFACE_FIELDS = {"roughness", "dipped_welds", "rail_bending"}
ComplexArray = NDArray[np.complex128]
KEPT_IN_MEMORY = 4  # decompositions a process keeps after loading them (about 25 MB each)
_IN_MEMORY: OrderedDict[Path, ModalTrack] = OrderedDict()


@dataclass(frozen=True)
class ModalTrack:
    """Kept complex modes of the track and the residual flexibility of the rest."""

    layout: TrackLayout
    eigenvalues: ComplexArray  # λ_i of the kept modes (one of each conjugate pair, Im λ ≥ 0)
    shapes: ComplexArray  # φ_i, (n_dofs, n_kept)
    residual: FloatArray  # R, (n_dofs, n_dofs)

    @classmethod
    def from_track(cls, track: TrackParams, cutoff_hz: float) -> ModalTrack:
        """Modes of ``track`` with |Im λ| ≤ 2π·cutoff (and real modes with |λ| ≤ that).

        The pencil (−B, A) is solved in its standard form ẏ = S·y, S = [[0, I], [−M⁻¹K, −M⁻¹C]]
        (the same eigenpairs; LAPACK's dense ``geev`` is about 15 times faster than the QZ
        algorithm on the pencil). With ψ = [φ; λφ], ψᵀAψ = φᵀ(C + 2λM)φ.
        """
        layout = track_layout(track, 0)
        m_s, c_s, k_s = assemble_track(track, layout, layout.n_dofs)
        m, c, k = (x.toarray() for x in (m_s, c_s, k_s))
        n = m.shape[0]
        state = np.zeros((2 * n, 2 * n))
        state[:n, n:] = np.eye(n)
        state[n:, :n] = -np.linalg.solve(m, k)
        state[n:, n:] = -np.linalg.solve(m, c)
        lam, psi = np.linalg.eig(state)
        omega_cut = 2 * np.pi * cutoff_hz
        keep = (lam.imag >= 0) & (np.abs(lam.imag) <= omega_cut) & (np.abs(lam) <= 4 * omega_cut)
        order = np.argsort(np.abs(lam[keep]))
        lam, shapes = lam[keep][order], psi[:n, keep][:, order]
        norm = np.einsum("ji,ji->i", shapes, c_s @ shapes + 2 * lam * (m_s @ shapes))
        shapes = shapes / np.sqrt(norm)
        weight = np.where(np.abs(lam.imag) > 1e-9 * np.abs(lam), 2.0, 1.0)  # conjugate pairs
        static_kept = np.real((shapes * (weight / -lam)) @ shapes.T)
        k_inv = np.linalg.inv(k)
        return cls(layout=layout, eigenvalues=lam, shapes=shapes, residual=k_inv - static_kept)

    @classmethod
    def cached(
        cls, track: TrackParams, cutoff_hz: float, cache_dir: Path | None = None
    ) -> ModalTrack:
        """:meth:`from_track`, kept on disk: the decomposition costs seconds to a minute, and
        every run on the same track (a library, a station) shares it.

        The file is named by a hash of the track's parameters, the cut-off and the source of
        the modules that assemble and reduce the track, so a model change never reuses a stale
        decomposition. ``cache_dir`` defaults to ``$SCALEWATCH_CACHE_DIR`` or
        ``~/.cache/scalewatch``; writes are atomic (a temporary file, then a rename). The process
        keeps the last :data:`KEPT_IN_MEMORY` it loaded (read-only), so that the runs of a
        library build or a station do not read the file again each time.
        """
        root = cache_dir or Path(
            os.environ.get("SCALEWATCH_CACHE_DIR", Path.home() / ".cache" / "scalewatch")
        )
        path = root / "modal" / f"{modal_key(track, cutoff_hz)}.npz"
        kept = _IN_MEMORY.get(path)
        if kept is not None and path.exists():
            _IN_MEMORY.move_to_end(path)
            return kept
        modal = cls._load_or_build(path, track, cutoff_hz)
        for array in (modal.eigenvalues, modal.shapes, modal.residual):
            array.flags.writeable = False
        _IN_MEMORY[path] = modal
        while len(_IN_MEMORY) > KEPT_IN_MEMORY:
            _IN_MEMORY.popitem(last=False)
        return modal

    @classmethod
    def _load_or_build(cls, path: Path, track: TrackParams, cutoff_hz: float) -> ModalTrack:
        """The decomposition from ``path``, or computed and written there."""
        if path.exists():
            try:
                with np.load(path) as data:
                    return cls(
                        layout=track_layout(track, 0),
                        eigenvalues=data["eigenvalues"],
                        shapes=data["shapes"],
                        residual=data["residual"],
                    )
            except (OSError, ValueError, KeyError):
                pass  # unreadable (a partial copy, an old layout): rebuild below
        modal = cls.from_track(track, cutoff_hz)
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
        try:
            with os.fdopen(fd, "wb") as fh:
                np.savez(
                    fh,
                    eigenvalues=modal.eigenvalues,
                    shapes=modal.shapes,
                    residual=modal.residual,
                )
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        return modal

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


def modal_key(track: TrackParams, cutoff_hz: float) -> str:
    """Hash of what a modal decomposition depends on: the track's matrices (not its rail
    surface: roughness, welds and bending are seen by the contact only), the cut-off, the
    code."""
    digest = hashlib.sha256(track.model_dump_json(exclude=RAIL_SURFACE_FIELDS).encode())
    digest.update(f"{cutoff_hz!r}".encode())
    for module in (track_module.__file__, __file__):
        digest.update(Path(module).read_bytes())
    return digest.hexdigest()[:32]
