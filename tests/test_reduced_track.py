"""The reduced (complex-modal) track against the full track's receptance."""

from __future__ import annotations

import numpy as np
import pytest

from simulator.params import TrackParams
from simulator.reduced_track import ModalTrack, full_receptance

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
    np.testing.assert_allclose(
        modal.receptance(0.0, rows, cols).real,
        modal.stiffness_inverse[np.ix_(rows, cols)],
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


def test_modal_track_reproduces_the_full_models_impact() -> None:
    """The paper's scale impact on the reduced track against the full model (24 sleepers)."""
    from simulator.modal_solver import ModalSimulation
    from simulator.params import paper_case
    from simulator.solver import simulate

    case = paper_case(impact_time=0.04, duration=0.06, impact_bay=12, n_sleepers=24, dt=1e-5)
    full = simulate(case)
    sim = ModalSimulation.build_modal(case, cutoff_hz=3000.0)
    reduced = sim.run()
    assert reduced.peaks["normal_force"] == pytest.approx(full.peaks["normal_force"], rel=0.005)
    pads_full = full.arrays["pad_force"].max(axis=0)
    pads_reduced = reduced.arrays["pad_force"].max(axis=0)
    loaded = pads_full > 0.1 * pads_full.max()
    np.testing.assert_allclose(pads_reduced[loaded], pads_full[loaded], rtol=0.01)
    assert reduced.metadata["track_model"]["modes"] == sim.modal.n_modes
