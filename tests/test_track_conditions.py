"""Track as stations see it: a voided sleeper, a dipped weld, random rail irregularity."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse.linalg as spla
from scipy.integrate import quad

from simulator.params import Case, DippedWeld, Roughness, SolverParams, SupportChange, TrackParams
from simulator.rail import dipped_weld, rail_surface, random_irregularity, roughness_spectrum
from simulator.solver import simulate
from simulator.track import assemble_track, support_stiffness, track_layout

NO_SHEAR = {"n_sleepers": 41, "k_s11": 0.0, "k_s22": 0.0, "k_s33": 0.0}


def _static(track: TrackParams) -> tuple[float, np.ndarray]:
    layout = track_layout(track, 0)
    _, _, k = assemble_track(track, layout, layout.n_dofs)
    f = np.zeros(layout.n_dofs)
    node = layout.sleeper_node[20]
    f[layout.rail[node, 0]] = 1e5
    q = spla.spsolve(k.tocsc(), f)
    rail = q[layout.rail[layout.sleeper_node, 0]]
    pad = np.array([track.k_pad] * track.n_sleepers)
    for change in track.support_changes:
        pad[change.sleeper - 1] *= change.pad_factor
    return q[layout.rail[node, 0]], pad * (rail - q[layout.sleeper])


def test_voided_sleeper_raises_deflection_and_neighbouring_pad_loads() -> None:
    """Hand calculation: a Winkler beam that loses one concentrated support k_void under the
    load deflects P·g/(1 − k_void·g), g = β/(2k) its point flexibility."""
    intact = TrackParams(**NO_SHEAR)
    voided = TrackParams(
        **NO_SHEAR, support_changes=(SupportChange(sleeper=21, ballast_factor=0.01),)
    )
    w_intact, pads_intact = _static(intact)
    w_voided, pads_voided = _static(voided)
    k_support = support_stiffness(intact)
    k_left = 1 / sum(
        1 / x for x in (intact.k_pad, 0.01 * intact.k_s34, intact.k_s23, intact.k_s12, intact.k_s01)
    )
    foundation = k_support / intact.l_sl
    beta = (foundation / (4 * intact.e_r * intact.j_ry)) ** 0.25
    g = beta / (2 * foundation)
    assert w_voided / w_intact == pytest.approx(1 / (1 - (k_support - k_left) * g), rel=0.02)
    assert pads_voided[20] < 0.1 * pads_intact[20]
    assert pads_voided[19] > 1.3 * pads_intact[19] and pads_voided[21] > 1.3 * pads_intact[21]
    assert pads_voided.sum() == pytest.approx(1e5, rel=1e-9)


def test_support_change_must_be_on_the_track() -> None:
    with pytest.raises(ValueError, match="sleeper 70"):
        TrackParams(support_changes=(SupportChange(sleeper=70),))


def test_dipped_weld_shape() -> None:
    weld = DippedWeld(position=3.0, depth=0.6e-3, length=0.4)
    x = np.array([3.0, 2.9, 3.2, 3.5])
    np.testing.assert_allclose(dipped_weld(x, weld), [0.6e-3, 0.3e-3, 0.0, 0.0], atol=1e-15)


def _over_weld(speed_kmh: float, load_n: float | None = None) -> tuple[float, float, float]:
    weld = DippedWeld(position=6.0, depth=0.5e-3, length=0.4)
    speed = speed_kmh / 3.6
    case = Case(
        speed=speed,
        wheel_start=4.6,
        track=TrackParams(n_sleepers=24, dipped_welds=(weld,)),
        vehicle={"static_wheel_load": load_n},
        solver=SolverParams(dt=1e-5, duration=1.9 / speed),
    )
    result = simulate(case)
    return result.peaks["normal_force"], result.peaks["normal_force_x"], case.vehicle.wheel_load


def test_dipped_weld_gives_an_impact_at_the_same_place_for_every_wheel() -> None:
    runs = [_over_weld(100), _over_weld(40), _over_weld(100, 60e3)]
    for peak, x, load in runs:
        assert peak > 1.05 * load
        assert 5.8 < x < 6.6  # in the dip or just after it, where the wheel climbs out
    # the unsprung mass following the dip's curvature: m·V²·(d/2)·(2π/L)² at 100 km/h
    fast, slow = runs[0][0] - runs[0][2], runs[1][0] - runs[1][2]
    inertia = 750.0 * (100 / 3.6) ** 2 * 0.25e-3 * (2 * np.pi / 0.4) ** 2
    assert 0.3 * inertia < fast < 3 * inertia
    assert slow < fast


def test_random_irregularity_has_the_spectrums_variance_and_is_seeded() -> None:
    rough = Roughness(wavelength_min=0.1, wavelength_max=10.0, seed=3)
    n, step = 2**20, 1e-3
    profile = random_irregularity(n, step, rough)
    expected = quad(
        lambda w: float(roughness_spectrum(np.array(w), rough)),
        2 * np.pi / 10.0,
        2 * np.pi / 0.1,
        limit=200,
    )[0]
    assert profile.var() == pytest.approx(expected, rel=0.1)
    again = random_irregularity(n, step, rough)
    np.testing.assert_array_equal(profile, again)
    other = random_irregularity(n, step, rough.model_copy(update={"seed": 4}))
    assert not np.allclose(profile, other)


def test_rough_rail_changes_the_contact_force_around_the_static_load() -> None:
    track = TrackParams(n_sleepers=24, roughness=Roughness(wavelength_min=0.05, wavelength_max=2.0))
    table, step = rail_surface(track)
    assert len(table) == int(np.ceil(track.length / step)) + 1
    case = Case(
        speed=20.0, wheel_start=4.0, track=track, solver=SolverParams(dt=1e-5, duration=0.1)
    )
    fn = simulate(case).arrays["normal_force"]
    smooth = simulate(case.model_copy(update={"track": TrackParams(n_sleepers=24)}))
    load = case.vehicle.wheel_load
    assert abs(fn.mean() - load) < 0.05 * load
    assert fn.std() > 5 * smooth.arrays["normal_force"].std()


def test_static_start_on_a_rough_rail_finds_the_contact() -> None:
    """The first guess of the static equilibrium lowers the wheel into the rail's depression
    (0.33 mm at the paper case's start with the low spectrum, seed 0: more than the 0.1 mm
    static approach, so a guess on the nominal rail top would miss the contact)."""
    from simulator.params import paper_case
    from simulator.solver import Simulation

    base = paper_case(impact_time=0.04, duration=0.065)
    case = base.model_copy(
        update={"track": base.track.model_copy(update={"roughness": Roughness()})}
    )
    sim = Simulation.build(case)
    q = sim.static_equilibrium()
    geom = sim.contact.geometry(sim.wheel_x(0.0))
    state = sim.contact.evaluate(geom, q[geom.dofs], np.zeros(len(geom.dofs)), 0.0)
    assert state.normal_force == pytest.approx(case.vehicle.wheel_load, rel=1e-9)
