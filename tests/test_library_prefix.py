"""The shared prefix of a library cell (simulator.fast.simulate_family, library.compute_unit):
every forked run equals the independent run of its case, bit for bit, and the fork lies before
any defect can come under the contact line."""

from __future__ import annotations

import numpy as np
import pytest

from simulator import fast
from simulator.library import (
    GridPoint,
    build_case,
    compute_entry,
    compute_unit,
    load_grid,
    window,
)
from simulator.results import Result

KW = {"cutoff_hz": 3000.0, "contact_element_length": None}


def _cell(
    grid_name: str, speed: float, load: float, radius: float, position: float
) -> list[GridPoint]:
    grid = load_grid(grid_name)
    return [
        p
        for p in grid.points()
        if (p.speed_kmh, p.load_kn, p.radius_m, p.position) == (speed, load, radius, position)
    ]


def _assert_same_result(a: Result, b: Result) -> None:
    assert sorted(a.arrays) == sorted(b.arrays)
    for name, value in a.arrays.items():
        other = b.arrays[name]
        assert value.shape == other.shape, name
        assert np.array_equal(value, other), f"{name} differs"
    assert a.peaks == b.peaks


def test_forked_runs_equal_independent_runs_and_fork_before_the_first_touch() -> None:
    grid = load_grid("default")
    picks = [
        GridPoint("healthy", 0.0, 0.0, 100.0, 115.0, 0.44, 0.25),
        GridPoint("scale", 0.25, 50.0, 100.0, 115.0, 0.44, 0.25),
        GridPoint("scale", 1.5, 150.0, 100.0, 115.0, 0.44, 0.25),
        GridPoint("scale", 2.5, 100.0, 100.0, 115.0, 0.44, 0.25),  # a longer contact line
        GridPoint("scale", 2.5, 50.0, 100.0, 115.0, 0.44, 0.25),
        GridPoint("flat", 0.0, 30.0, 100.0, 115.0, 0.44, 0.25),
        GridPoint("flat", 0.0, 90.0, 100.0, 115.0, 0.44, 0.25),  # alone on its line
    ]
    cases = [build_case(grid, p) for p in picks]
    runs = fast.simulate_family(cases, **KW)
    for case, run in zip(cases, runs, strict=True):
        alone = fast.simulate(case, **KW)
        _assert_same_result(run.result, alone)
        assert run.result.metadata["case_hash"] == alone.metadata["case_hash"]
    assert [r.sharing for r in runs] == [4, 4, 4, 2, 2, 4, 1]
    assert runs[6].forked_at == 0
    win = window(grid, picks[0])
    for point, case, run in zip(picks, cases, runs, strict=True):
        if run.sharing == 1:
            continue
        # independent of the rule: at the fork, every defect of the group was still farther
        # from the contact point than the contact line reaches (its half-length), edge to edge
        half = fast.FastSimulation.build_fast(case, **KW).contact.half_length
        group = [p for p, r in zip(picks, runs, strict=True) if r.forked_at == run.forked_at]
        longest = max(p.length_mm for p in group) * 1e-3 / 2
        gap = case.speed * (win.t_impact - run.forked_at * win.dt) - longest
        assert gap > half, (point.label(), gap, half)
        # and the sharing is worth it: more than a third of the run
        assert run.forked_at > win.steps / 3


def test_a_fork_past_a_defect_s_first_touch_is_refused() -> None:
    grid = load_grid("default")
    picks = [
        GridPoint("healthy", 0.0, 0.0, 120.0, 70.0, 0.48, 0.0),
        GridPoint("scale", 1.0, 100.0, 120.0, 70.0, 0.48, 0.0),
        GridPoint("flat", 0.0, 60.0, 120.0, 70.0, 0.48, 0.0),
    ]
    cases = [build_case(grid, p) for p in picks]
    win = window(grid, picks[0])
    at_impact = int(win.t_impact / win.dt)
    runs = fast.simulate_family(cases, force_fork_step=at_impact, **KW)
    # the lead (the healthy wheel) has no defect: its prefix holds for itself only
    assert [r.forked_at for r in runs] == [at_impact, 0, 0]
    for case, run in zip(cases, runs, strict=True):
        _assert_same_result(run.result, fast.simulate(case, **KW))
    # with a scale leading, no member may use its prefix
    runs = fast.simulate_family([cases[1], cases[0]], force_fork_step=at_impact, **KW)
    assert [r.forked_at for r in runs] == [0, 0]


def test_a_family_must_differ_only_in_the_defects() -> None:
    grid = load_grid("default")
    a = build_case(grid, GridPoint("healthy", 0.0, 0.0, 120.0, 70.0, 0.48, 0.0))
    b = build_case(grid, GridPoint("healthy", 0.0, 0.0, 120.0, 115.0, 0.48, 0.0))
    with pytest.raises(ValueError, match=r"only in wheel\.defects"):
        fast.simulate_family([a, b], **KW)
    assert fast.simulate_family([], **KW) == []
    (alone,) = fast.simulate_family([a], **KW)
    assert alone.sharing == 1 and alone.forked_at == 0


def test_a_unit_of_the_library_equals_its_entries_computed_alone() -> None:
    grid = load_grid("default")
    cell = _cell("default", 120.0, 27.0, 0.48, 0.5)
    assert len(cell) == 40
    points = [cell[0], cell[1], cell[20], cell[39], cell[38]]  # healthy, scales, flats
    grid_json = grid.model_dump_json()
    entries = compute_unit(grid_json, points)
    for point, entry in zip(points, entries, strict=True):
        alone = compute_entry(grid_json, point)
        assert entry.key == alone.key and entry.case_hash == alone.case_hash
        assert np.array_equal(entry.signature_kn, alone.signature_kn), point.label()
        assert entry.results == alone.results, point.label()
