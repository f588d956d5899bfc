"""The reduced (complex-modal) track against the full track's receptance."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from simulator import reduced_track
from simulator.params import Roughness, TrackParams
from simulator.reduced_track import ModalTrack, full_receptance
from simulator.track import assemble_track

TRACK = TrackParams(n_sleepers=20)


@pytest.fixture(scope="module")
def modal() -> ModalTrack:
    return ModalTrack.from_track(TRACK, cutoff_hz=3000.0)


def _points(modal: ModalTrack) -> tuple[np.ndarray, np.ndarray]:
    layout = modal.layout
    mid_bay = layout.rail[layout.sleeper_node[10] + 5, 0]
    over_sleeper = layout.rail[layout.sleeper_node[10], 0]
    pad_sleeper = layout.sleeper[10]
    return np.array([mid_bay, over_sleeper, pad_sleeper]), np.array([mid_bay, over_sleeper])


def test_static_flexibility_is_exact(modal: ModalTrack) -> None:
    rows, cols = _points(modal)
    _, _, k = assemble_track(TRACK, modal.layout, modal.layout.n_dofs)
    np.testing.assert_allclose(
        modal.receptance(0.0, rows, cols).real,
        np.linalg.inv(k.toarray())[np.ix_(rows, cols)],
        rtol=1e-9,
    )


@pytest.mark.parametrize(
    ("frequency", "tolerance"), [(50, 1e-3), (300, 2e-3), (1000, 0.01), (2000, 0.05)]
)
def test_receptance_matches_the_full_track_below_the_cutoff(
    modal: ModalTrack, frequency: float, tolerance: float
) -> None:
    rows, cols = _points(modal)
    reduced = modal.receptance(frequency, rows, cols)
    full = full_receptance(TRACK, frequency, rows, cols)
    np.testing.assert_allclose(np.abs(reduced), np.abs(full), rtol=tolerance)


def test_kept_modes_are_damped_and_below_the_cutoff(modal: ModalTrack) -> None:
    lam = modal.eigenvalues
    assert np.all(lam.real < 0)
    assert np.all(np.abs(lam.imag) <= 2 * np.pi * 3000.0)
    # far fewer modes than the 480 DOFs: the point of the reduction
    assert 50 < modal.n_modes < 200


def test_cached_decomposition_is_the_same(tmp_path: Path) -> None:
    first = ModalTrack.cached(TRACK, 3000.0, tmp_path)
    files = list((tmp_path / "modal").glob("*.npz"))
    assert len(files) == 1 and not list((tmp_path / "modal").glob("*.tmp"))
    again = ModalTrack.cached(TRACK, 3000.0, tmp_path)
    np.testing.assert_array_equal(again.eigenvalues, first.eigenvalues)
    np.testing.assert_array_equal(again.residual, first.residual)
    # a different track gets its own file; a different rail surface does not
    ModalTrack.cached(TRACK.model_copy(update={"k_pad": 2 * TRACK.k_pad}), 3000.0, tmp_path)
    rough = TRACK.model_copy(update={"roughness": Roughness(seed=3)})
    ModalTrack.cached(rough, 3000.0, tmp_path)
    assert len(list((tmp_path / "modal").glob("*.npz"))) == 2


def test_a_corrupt_cache_file_is_rebuilt(tmp_path: Path) -> None:
    ModalTrack.cached(TRACK, 3000.0, tmp_path)
    (path,) = (tmp_path / "modal").glob("*.npz")
    path.write_bytes(b"not an npz")
    reduced_track._IN_MEMORY.clear()  # as a new process finds it
    modal = ModalTrack.cached(TRACK, 3000.0, tmp_path)
    assert modal.n_modes > 50
    with np.load(path) as data:  # rewritten whole
        np.testing.assert_array_equal(data["eigenvalues"], modal.eigenvalues)


def test_a_loaded_decomposition_is_kept_in_the_process(tmp_path: Path) -> None:
    """The runs of a library build share one loaded decomposition, read-only; a removed
    cache file is not trusted from memory."""
    first = ModalTrack.cached(TRACK, 3000.0, tmp_path)
    assert ModalTrack.cached(TRACK, 3000.0, tmp_path) is first
    with pytest.raises(ValueError, match="read-only"):
        first.shapes[0, 0] = 0.0
    for path in (tmp_path / "modal").glob("*.npz"):
        path.unlink()
    again = ModalTrack.cached(TRACK, 3000.0, tmp_path)
    assert again is not first and list((tmp_path / "modal").glob("*.npz"))
    np.testing.assert_array_equal(again.residual, first.residual)
