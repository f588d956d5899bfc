"""Rail elements: Timoshenko against Euler–Bernoulli, and the axial force of a warm rail."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.sparse.linalg as spla

from simulator import _contact_kernel as kernel
from simulator.params import TrackParams, paper_case
from simulator.solver import simulate
from simulator.track import (
    assemble_track,
    beam_column_frequency,
    beam_consistent_mass,
    beam_stiffness,
    pinned_pinned_frequency,
    timoshenko_mass,
    timoshenko_pinned_frequency,
    timoshenko_stiffness,
    track_layout,
)


def _pinned_frequency(track: TrackParams) -> float:
    """Lowest mode of the rail pinned at every sleeper (one half-wave per bay)."""
    layout = track_layout(track, 0)
    m, _, k = assemble_track(track, layout, layout.n_dofs)
    free = np.setdiff1d(layout.rail.ravel(), layout.rail[layout.sleeper_node, 0])
    omega2 = sla.eigh(
        k[free][:, free].toarray(),
        m[free][:, free].toarray(),
        eigvals_only=True,
        subset_by_index=[0, 0],
    )[0]
    return float(np.sqrt(omega2) / (2 * np.pi))


def test_timoshenko_lowers_the_pinned_pinned_frequency_as_the_formula_says() -> None:
    track = TrackParams(n_sleepers=9, rail_beam="timoshenko")
    frequency = _pinned_frequency(track)
    assert frequency == pytest.approx(timoshenko_pinned_frequency(track, track.l_sl), rel=0.03)
    assert frequency < 0.8 * pinned_pinned_frequency(track)


def test_timoshenko_and_euler_bernoulli_agree_at_low_frequency() -> None:
    lowest = {}
    static = {}
    for beam in ("euler_bernoulli", "timoshenko"):
        track = TrackParams(n_sleepers=31, rail_beam=beam)
        layout = track_layout(track, 0)
        m, _, k = assemble_track(track, layout, layout.n_dofs)
        omega2 = sla.eigh(k.toarray(), m.toarray(), eigvals_only=True, subset_by_index=[0, 9])
        lowest[beam] = np.sqrt(omega2) / (2 * np.pi)
        f = np.zeros(layout.n_dofs)
        node = layout.rail[layout.sleeper_node[15], 0]
        f[node] = 1e5
        static[beam] = spla.spsolve(k.tocsc(), f)[node]
    np.testing.assert_allclose(lowest["timoshenko"], lowest["euler_bernoulli"], rtol=0.01)
    # shear adds a few per cent to the static deflection under the load
    assert static["timoshenko"] == pytest.approx(static["euler_bernoulli"], rel=0.06)
    assert static["timoshenko"] > static["euler_bernoulli"]


def test_timoshenko_element_tends_to_euler_bernoulli_when_shear_is_stiff() -> None:
    ei, length, m = 7.29e6, 0.05, 65.0
    np.testing.assert_allclose(
        timoshenko_stiffness(ei, 1e20, length), beam_stiffness(ei, length), rtol=1e-9
    )
    np.testing.assert_allclose(
        timoshenko_mass(m, 0.0, ei, 1e20, length), beam_consistent_mass(m, length), rtol=1e-9
    )


@pytest.mark.parametrize("phi", [0.0, 5.0, 113.0])
def test_deflection_shape_functions_reproduce_rigid_and_uniform_bending_free_fields(
    phi: float,
) -> None:
    le = 0.05
    h = np.empty(4)
    for s in np.linspace(0, 1, 11):
        kernel.hermite(s, le, phi, h)
        assert h[0] + h[2] == pytest.approx(1.0, abs=1e-12)  # translation
        # a rigid rotation b: w = b·x, θ = b at both nodes
        assert le * h[2] + h[1] + h[3] == pytest.approx(le * s, abs=1e-12)


def test_compressive_axial_force_lowers_the_bending_frequency_as_the_beam_column_formula() -> None:
    warm = TrackParams(n_sleepers=9, rail_temperature_rise=40.0)
    assert warm.axial_force == pytest.approx(-206e9 * 82.9e-4 * 1.15e-5 * 40.0)
    frequency = _pinned_frequency(warm)
    assert frequency == pytest.approx(beam_column_frequency(warm, warm.l_sl), rel=0.03)
    assert frequency < _pinned_frequency(TrackParams(n_sleepers=9))
    # a long wave feels the force much more than one bay: the drop is bigger for a longer span
    long_span = beam_column_frequency(warm, 8 * warm.l_sl) / beam_column_frequency(
        TrackParams(n_sleepers=9), 8 * warm.l_sl
    )
    assert long_span < frequency / _pinned_frequency(TrackParams(n_sleepers=9))


def test_scale_impact_on_a_timoshenko_rail() -> None:
    euler = simulate(paper_case(impact_time=0.04, duration=0.05, dt=1e-5))
    timoshenko_case = paper_case(impact_time=0.04, duration=0.05, dt=1e-5)
    timoshenko_case = timoshenko_case.model_copy(
        update={"track": timoshenko_case.track.model_copy(update={"rail_beam": "timoshenko"})}
    )
    timoshenko = simulate(timoshenko_case)
    ratio = timoshenko.peaks["normal_force"] / euler.peaks["normal_force"]
    assert 0.8 < ratio < 1.05  # a softer rail, a little less force
    static = timoshenko.arrays["normal_force"][0]
    assert static == pytest.approx(timoshenko_case.vehicle.wheel_load, rel=1e-9)
