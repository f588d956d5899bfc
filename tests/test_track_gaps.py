"""Unilateral gaps in the sleepers' support (hanging sleepers, loose rails) and initial bending
of the rail between sleepers (Simulator III)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import scipy.sparse.linalg as spla

from simulator.gaps import GapLinks, solve_static
from simulator.model import SystemModel
from simulator.params import (
    Case,
    RailBending,
    SolverParams,
    SupportChange,
    SupportGap,
    TrackParams,
)
from simulator.rail import rail_bending, rail_surface
from simulator.results import Result, canonical_case_json
from simulator.solver import simulate
from simulator.track import assemble_track, track_layout
from tests.conftest import impact_window

HANGING = 21  # sleeper with the gap, in the middle of a 41-sleeper track


def _static_pads(
    track: TrackParams, load: float, sleeper: int = HANGING
) -> tuple[np.ndarray, np.ndarray, GapLinks | None]:
    """Static solution under a point load over ``sleeper``: q, pad forces, the gapped links."""
    layout = track_layout(track, 0)
    _, _, k = assemble_track(track, layout, layout.n_dofs)
    gaps = GapLinks.build(track, layout)
    f = np.zeros(layout.n_dofs)
    f[layout.rail[layout.sleeper_node[sleeper - 1], 0]] = load
    q = solve_static(k, f, gaps)
    pads = track.k_pad * (q[layout.rail[layout.sleeper_node, 0]] - q[layout.sleeper])
    if gaps is not None:
        for i in np.flatnonzero(gaps.rail_sleeper):
            pads[gaps.sleepers[i] - 1] = gaps.link_forces(q, np.zeros_like(q))[i]
    return q, pads, gaps


def test_hanging_sleeper_closes_its_gap_at_the_hand_calculated_load() -> None:
    """With the gap open the sleeper hangs on the rail through its pad; the track is then linear
    with that support removed, so the gap closes at P_c = g / (compression of the open link per
    newton), computed here from the linear track without the link."""
    gap = 0.5e-3
    track = TrackParams(
        n_sleepers=41, gaps=(SupportGap(sleeper=HANGING, where="sleeper_ballast", gap=gap),)
    )
    layout = track_layout(track, 0)
    removed = TrackParams(
        n_sleepers=41, support_changes=(SupportChange(sleeper=HANGING, ballast_factor=1e-12),)
    )
    _, _, k_removed = assemble_track(removed, layout, layout.n_dofs)
    unit = np.zeros(layout.n_dofs)
    unit[layout.rail[layout.sleeper_node[HANGING - 1], 0]] = 1.0
    q1 = spla.spsolve(k_removed.tocsc(), unit)
    closure = gap / (q1[layout.sleeper[HANGING - 1]] - q1[layout.ballast[HANGING - 1]])
    assert 20e3 < closure < 80e3  # a 0.5 mm void closes under a fraction of a wheel load

    intact = TrackParams(n_sleepers=41)
    near = [HANGING - 2, HANGING]  # pads of the neighbours (0-based columns)
    _, pads_intact, _ = _static_pads(intact, 1.0)
    share_intact = pads_intact[near]

    # just below closure: open, no force, the neighbours carry more than on the intact track
    q, pads, gaps = _static_pads(track, 0.98 * closure)
    assert gaps is not None
    assert gaps.link_forces(q, np.zeros_like(q))[0] == 0.0
    assert gaps.openings(q)[0] > 0.0
    share_open = pads[near] / (0.98 * closure)
    assert np.all(share_open > 1.3 * share_intact)
    assert pads[HANGING - 1] == pytest.approx(0.0, abs=1e-6 * closure)
    assert pads.sum() == pytest.approx(0.98 * closure, rel=1e-9)

    # just above: closed, carrying load
    q, pads, _ = _static_pads(track, 1.02 * closure)
    assert gaps.link_forces(q, np.zeros_like(q))[0] > 0.0
    assert gaps.openings(q)[0] == 0.0
    assert pads.sum() == pytest.approx(1.02 * closure, rel=1e-9)

    # heavier loads: the neighbours' shares fall back towards the intact values
    previous = share_open
    for factor in (2.0, 4.0, 8.0):
        _, pads, _ = _static_pads(track, factor * closure)
        share = pads[near] / (factor * closure)
        assert np.all(share < previous) and np.all(share > share_intact)
        previous = share
    assert np.all(previous - share_intact < 0.4 * (share_open - share_intact))


def test_closed_gap_of_zero_is_the_intact_link_under_compression() -> None:
    """A gap of 0 in a compressed link is just the linear link (pad and sleeper–ballast)."""
    _, pads_intact, _ = _static_pads(TrackParams(n_sleepers=41), 1e5)
    for where in ("rail_sleeper", "sleeper_ballast"):
        track = TrackParams(
            n_sleepers=41, gaps=(SupportGap(sleeper=HANGING, where=where, gap=0.0),)
        )
        _, pads, _ = _static_pads(track, 1e5)
        np.testing.assert_allclose(pads, pads_intact, rtol=1e-9, atol=1e-6)


def test_loose_rail_over_a_gap_lifts_off_its_pad() -> None:
    """A rail–sleeper gap: the gapped pad reports its nonlinear force, zero while open, and the
    sleeper stays on the ballast (the track stays solvable)."""
    track = TrackParams(
        n_sleepers=41, gaps=(SupportGap(sleeper=HANGING, where="rail_sleeper", gap=2e-3),)
    )
    q, pads, gaps = _static_pads(track, 1e5)
    assert gaps is not None
    assert pads[HANGING - 1] == 0.0 and gaps.openings(q)[0] > 0.0
    assert pads.sum() == pytest.approx(1e5, rel=1e-9)
    model = SystemModel.build(Case(track=track, solver=SolverParams(duration=0.01)))
    full = np.zeros(model.n_dofs)
    full[model.layout.rail[:, 0]] = 1e-3  # rail 1 mm down, sleepers still: pads compressed
    recorded = model.pad_forces(full, np.zeros_like(full))
    assert recorded[HANGING - 1] == 0.0  # 1 mm does not close a 2 mm gap
    assert recorded[HANGING] == pytest.approx(track.k_pad * 1e-3)


def test_gaps_are_validated() -> None:
    with pytest.raises(ValueError, match="sleeper 70"):
        TrackParams(gaps=(SupportGap(sleeper=70, where="rail_sleeper", gap=1e-4),))
    with pytest.raises(ValueError, match="one gap per sleeper"):
        TrackParams(
            gaps=(
                SupportGap(sleeper=7, where="rail_sleeper", gap=1e-4),
                SupportGap(sleeper=7, where="sleeper_ballast", gap=1e-4),
            )
        )
    with pytest.raises(ValueError):
        SupportGap(sleeper=7, where="rail_sleeper", gap=-1e-4)


def test_options_off_keep_the_case_identity() -> None:
    case = impact_window()
    text = canonical_case_json(case)
    assert '"gaps"' not in text and '"rail_bending"' not in text
    gapped = case.model_copy(
        update={
            "track": case.track.model_copy(
                update={"gaps": (SupportGap(sleeper=45, where="sleeper_ballast", gap=5e-4),)}
            )
        }
    )
    assert '"gaps"' in canonical_case_json(gapped)


def test_scale_impact_near_a_hanging_sleeper(impact_result_coarse: Result, tmp_path: Path) -> None:
    """The paper's impact (mid-bay 44–45) with a 0.5 mm void under sleeper 45."""
    case = impact_window(dt=1e-5)
    case = case.model_copy(
        update={
            "track": case.track.model_copy(
                update={"gaps": (SupportGap(sleeper=45, where="sleeper_ballast", gap=5e-4),)}
            )
        }
    )
    result = simulate(case)
    force = result.arrays["gap_force"][:, 0]
    opening = result.arrays["gap_opening"][:, 0]
    assert force.min() >= 0.0
    assert np.any(opening > 0) and np.any(force > 0)  # it opens and closes
    assert np.all(force[opening > 0] == 0.0)
    # the sleepers either side of the hanging one carry more than on the intact track
    pads = result.arrays["pad_force"].max(axis=0)
    intact = impact_result_coarse.arrays["pad_force"].max(axis=0)
    assert pads[43] > 1.03 * intact[43] and pads[45] > 1.05 * intact[45]
    assert pads[44] < intact[44]
    back = Result.load(result.save(tmp_path / "gap.npz"))
    np.testing.assert_array_equal(back.arrays["gap_sleeper"], [45])
    np.testing.assert_array_equal(back.arrays["gap_force"], result.arrays["gap_force"])


def test_loose_rail_pad_channel_is_the_gap_force() -> None:
    track = TrackParams(
        n_sleepers=30, gaps=(SupportGap(sleeper=10, where="rail_sleeper", gap=0.3e-3),)
    )
    case = Case(
        speed=40.0, wheel_start=4.2, track=track, solver=SolverParams(dt=2e-5, duration=0.04)
    )
    result = simulate(case)
    gap_force = result.arrays["gap_force"][:, 0]
    np.testing.assert_array_equal(result.arrays["pad_force"][:, 9], gap_force)
    assert gap_force.min() >= 0.0
    assert result.arrays["normal_force"][0] == pytest.approx(case.vehicle.wheel_load, rel=1e-9)


def test_rail_bending_shape() -> None:
    bend = RailBending(depth=0.2e-3)
    l_sl = 0.5435
    x = np.array([0.0, l_sl / 2, l_sl, 3.5 * l_sl, 7 * l_sl])
    np.testing.assert_allclose(rail_bending(x, bend, l_sl), [0, 0.2e-3, 0, 0.2e-3, 0], atol=1e-15)
    table, _ = rail_surface(TrackParams(n_sleepers=10, rail_bending=bend))
    assert table.max() == pytest.approx(0.2e-3, rel=1e-4) and table.min() >= 0.0


def _dominant_frequency(t: np.ndarray, signal: np.ndarray) -> float:
    """Frequency of the largest peak of the Hann-windowed, 16× zero-padded spectrum [Hz]."""
    x = (signal - signal.mean()) * np.hanning(len(signal))
    n = 16 * len(x)
    spectrum = np.abs(np.fft.rfft(x, n))
    frequency = np.fft.rfftfreq(n, t[1] - t[0])
    band = frequency > 10.0
    return float(frequency[band][np.argmax(spectrum[band])])


def test_wheel_on_bent_rail_oscillates_at_the_sleeper_passing_frequency() -> None:
    speed = 40.0
    bent = TrackParams(n_sleepers=30, rail_bending=RailBending(depth=0.1e-3))
    case = Case(
        speed=speed, wheel_start=4.2, track=bent, solver=SolverParams(dt=2e-5, duration=0.12)
    )
    result = simulate(case)
    fn, t = result.arrays["normal_force"], result.arrays["time"]
    # static: a round wheel on a sloping, bent rail still carries its load
    assert fn[0] == pytest.approx(case.vehicle.wheel_load, rel=1e-9)
    settled = t > 0.02
    assert _dominant_frequency(t[settled], fn[settled]) == pytest.approx(
        speed / bent.l_sl, rel=0.05
    )
    straight = simulate(case.model_copy(update={"track": TrackParams(n_sleepers=30)}))
    # the bending, not the discrete supports alone, drives the oscillation
    assert fn[settled].std() > 5 * straight.arrays["normal_force"][settled].std()
