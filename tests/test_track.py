"""Track model against the Euler–Bernoulli pinned–pinned frequency and the Winkler beam."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.sparse.linalg as spla

from simulator.params import TrackParams
from simulator.track import (
    assemble_track,
    pinned_pinned_frequency,
    support_stiffness,
    track_layout,
    winkler_deflection,
)


def test_rail_elements_give_the_pinned_pinned_frequency() -> None:
    """Lowest mode of the rail pinned at every sleeper: one half-wave per bay (Euler formula)."""
    track = TrackParams(n_sleepers=9)
    layout = track_layout(track, 0)
    m, _, k = assemble_track(track, layout, layout.n_dofs)
    rail = layout.rail.ravel()
    pinned = layout.rail[layout.sleeper_node, 0]
    free = np.setdiff1d(rail, pinned)
    kk = k[free][:, free].toarray()
    mm = m[free][:, free].toarray()
    omega2 = sla.eigh(kk, mm, eigvals_only=True, subset_by_index=[0, 0])[0]
    frequency = np.sqrt(omega2) / (2 * np.pi)
    assert frequency == pytest.approx(pinned_pinned_frequency(track), rel=0.03)
    assert pinned_pinned_frequency(track) == pytest.approx(1781.0, rel=0.01)


@pytest.mark.parametrize("fraction", [0.0, 0.5])
def test_static_rail_deflection_matches_the_winkler_beam(fraction: float) -> None:
    """Discrete supports vs w = Pβ/(2k)·e^(−β|x|)(cos βx + sin β|x|), k = k_support / l_sl."""
    track = TrackParams(n_sleepers=41, k_s11=0.0, k_s22=0.0, k_s33=0.0)
    layout = track_layout(track, 0)
    _, _, k = assemble_track(track, layout, layout.n_dofs)
    load = 1e5
    node = layout.sleeper_node[20] + int(round(fraction * track.elements_per_bay))
    f = np.zeros(layout.n_dofs)
    f[layout.rail[node, 0]] = load
    q = spla.spsolve(k.tocsc(), f)
    w = q[layout.rail[:, 0]]
    foundation = support_stiffness(track) / track.l_sl
    expected = winkler_deflection(np.array([0.0]), load, track.e_r * track.j_ry, foundation)[0]
    assert w[node] == pytest.approx(expected, rel=0.03)
    # equilibrium: the pads carry the whole load
    pads = track.k_pad * (q[layout.rail[layout.sleeper_node, 0]] - q[layout.sleeper])
    assert pads.sum() == pytest.approx(load, rel=1e-9)


def _pad_shares(track: TrackParams) -> np.ndarray:
    layout = track_layout(track, 0)
    _, _, k = assemble_track(track, layout, layout.n_dofs)
    f = np.zeros(layout.n_dofs)
    f[layout.rail[layout.sleeper_node[20], 0]] = 1e5
    q = spla.spsolve(k.tocsc(), f)
    pads = track.k_pad * (q[layout.rail[layout.sleeper_node, 0]] - q[layout.sleeper])
    assert pads.sum() == pytest.approx(1e5, rel=1e-9)
    assert np.argmax(pads) == 20
    return pads / 1e5


def test_static_pad_share_of_the_most_loaded_sleeper() -> None:
    """Without the roadbed's shear springs the sleeper under a static wheel load carries
    Zimmermann's β·a/2 of it (the rail as a beam on a continuous foundation k = k_support/a,
    β = (k/(4EI))^(1/4); Esveld 2001, *Modern Railway Track*, ch. 5) — within 1 % for the
    discrete supports at β·a = 0.65. The shear springs of the full roadbed (Appendix A) tie each
    sleeper's ballast to its neighbours' and raise the share: 0.341 (pinned regression: the
    paper case's static pad share, docs/validation.md "What matches")."""
    bare = TrackParams(n_sleepers=41, k_s11=0.0, k_s22=0.0, k_s33=0.0)
    foundation = support_stiffness(bare) / bare.l_sl
    beta = (foundation / (4 * bare.e_r * bare.j_ry)) ** 0.25
    assert _pad_shares(bare).max() == pytest.approx(beta * bare.l_sl / 2, rel=0.01)
    full = _pad_shares(TrackParams(n_sleepers=41)).max()
    assert full == pytest.approx(0.341, abs=0.001)
    assert full > beta * bare.l_sl / 2
