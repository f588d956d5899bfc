"""The signature library's grids, cases and model hash (no simulation: quick)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from simulator.library import (
    GRIDS_DIR,
    Grid,
    GridError,
    GridPoint,
    LibraryFormatError,
    build_case,
    entry_key,
    load_default_library,
    load_grid,
    model_hash,
    window,
)
from simulator.params import ScaleDefect

TINY = Path(__file__).parent / "data" / "library-tiny.yaml"


def _grid(**changes: object) -> Grid:
    data = load_grid(TINY).model_dump(mode="json")
    data.update(changes)
    return Grid.model_validate(data)


def test_default_grid_is_the_issue_s_grid() -> None:
    grid = load_grid("default")
    points = grid.points()
    kinds = [p.kind for p in points]
    # 9 speeds × 3 loads × 2 radii × 3 positions = 162 wheels; 12 heights × 3 lengths scales
    assert kinds.count("healthy") == 162
    assert kinds.count("scale") == 162 * 12 * 3
    assert kinds.count("flat") == 162 * 3
    assert len(points) == 6480
    heights = sorted({p.height_mm for p in points if p.kind == "scale"})
    assert heights[0] == 0.25 and heights[-1] == 3.0 and len(heights) == 12
    assert sorted({p.speed_kmh for p in points}) == [10, 20, 40, 60, 80, 100, 120, 140, 160]
    assert sorted({p.position for p in points}) == [0.0, 0.25, 0.5]
    assert len(set(points)) == len(points)


def test_full_grid_holds_the_paper_case() -> None:
    grid = load_grid("full")
    points = grid.points()
    assert len(points) == 192_000
    paper = GridPoint("scale", 2.0, 100.0, 40.0, 100.0, 0.495, 0.5)
    assert paper in set(points)
    assert sorted({p.radius_m for p in points}) == [0.435, 0.455, 0.475, 0.495]
    assert len({p.height_mm for p in points if p.kind == "scale"}) == 30
    # the same model as the default grid: a station can use either library
    assert model_hash(grid) == model_hash(load_grid("default"))
    assert model_hash(load_grid("full", "soft")) != model_hash(grid)
    assert load_grid("full", "soft").name == "full-soft"


def test_every_shipped_grid_builds_valid_cases() -> None:
    for path in sorted(GRIDS_DIR.glob("*.yaml")):
        grid = load_grid(path)
        points = grid.points()
        for point in (points[0], points[len(points) // 2], points[-1]):
            case = build_case(grid, point)
            where = f"{path.name}: {point.label()}"
            # the case is the point: its speed, load, radius and defect, in SI units
            assert case.speed == pytest.approx(point.speed_kmh / 3.6), where
            assert case.vehicle.static_wheel_load == pytest.approx(point.load_kn * 1e3), where
            assert case.wheel.r_w == pytest.approx(point.radius_m), where
            kinds = [d.kind for d in case.wheel.defects]
            assert kinds == ([] if point.kind == "healthy" else [point.kind]), where
            if point.kind == "scale":
                (scale,) = case.wheel.defects
                assert isinstance(scale, ScaleDefect)
                assert scale.height == pytest.approx(point.height_mm * 1e-3), where
                assert scale.length == pytest.approx(point.length_mm * 1e-3), where


def test_case_places_one_strike_at_the_impact_point() -> None:
    grid = load_grid("default")
    point = GridPoint("scale", 1.5, 100.0, 60.0, 70.0, 0.44, 0.25)
    case = build_case(grid, point)
    win = window(grid, point)
    track = case.track
    speed = 60 / 3.6
    assert case.speed == pytest.approx(speed)
    assert case.vehicle.static_wheel_load == pytest.approx(70e3)
    assert case.vehicle.wheel_load == pytest.approx(70e3)
    assert case.wheel.r_w == 0.44
    assert win.bay == 15 and track.n_sleepers == 30
    x_impact = track.sleeper_position(15) + 0.25 * track.l_sl
    assert win.x_impact == pytest.approx(x_impact)
    # the wheel reaches the impact point at t_impact …
    assert case.wheel_start + speed * win.t_impact == pytest.approx(x_impact)
    # … when the scale's centre is at the bottom (nominal rolling)
    (scale,) = case.wheel.defects
    assert isinstance(scale, ScaleDefect)
    assert scale.height == pytest.approx(1.5e-3) and scale.length == pytest.approx(0.1)
    turned = math.fmod(speed * win.t_impact / 0.44, 2 * math.pi)
    assert scale.angle == pytest.approx(turned)
    # lead-in: a whole number of samples, at least max(0.55 m, 0.04 s·V), before the window
    lay = grid.signature
    dx = (lay.xi_end_m - lay.xi_start_m) / (lay.samples - 1)
    lead = x_impact - case.wheel_start + lay.xi_start_m
    assert lead >= max(lay.lead_in_m, lay.lead_in_s * speed) - 1e-9
    assert lead / dx == pytest.approx(round(lead / dx))
    end = case.wheel_start + speed * case.solver.duration
    assert end >= x_impact + lay.xi_end_m
    # one strike: the wheel turns less than once over the run
    assert speed * case.solver.duration < 2 * math.pi * 0.44
    # the step fits the speed: a recorded sample every dx / oversample, dt ≤ the model's step
    assert case.solver.dt <= grid.model["solver"]["dt"] and case.solver.dt == win.dt
    steps_per_sample = dx / (speed * case.solver.dt)
    assert steps_per_sample == pytest.approx(round(steps_per_sample))
    assert case.solver.output_rate is not None
    recorded = speed / case.solver.output_rate
    assert recorded * lay.oversample == pytest.approx(dx)
    assert recorded / (speed * case.solver.dt) == pytest.approx(win.record_every)


def test_model_hash_ignores_the_axes_and_sees_the_model() -> None:
    tiny = load_grid(TINY)
    other_axes = _grid(speed_kmh=[40, 80], load_kn=[27, 115], radius_m=[0.44], position=[0.0])
    assert model_hash(other_axes) == model_hash(tiny)
    stiffer = _grid(model={**tiny.model, "track": {"n_sleepers": 24, "k_pad": 200e6}})
    assert model_hash(stiffer) != model_hash(tiny)
    # an entry's identity is its case and its layout
    point = tiny.points()[1]
    case = build_case(tiny, point)
    resampled = _grid(signature={**tiny.signature.model_dump(), "samples": 100})
    assert entry_key(case, resampled) != entry_key(case, tiny)
    # the simulator is part of the model: the full model, another modal cut-off
    full = _grid(simulator={"path": "full"})
    assert model_hash(full) != model_hash(tiny)
    assert model_hash(_grid(simulator={"modal_cutoff_hz": 2000})) != model_hash(tiny)
    # the fast path's contact line is in the model, so the case hash is the run's
    assert case.contact.element_length_max == 1e-3
    assert build_case(full, point).contact.element_length_max == 1e-4


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"model": {"track": {"k_pads": 1.0}}}, "model.track.k_pads: unknown parameter"),
        ({"model": {"speed": 10.0}}, "model.speed is set by the grid"),
        ({"model": {"wheel": {"r_w": 0.5}}}, "model.wheel.r_w is set by the grid"),
        ({"position": [0.5, 1.0]}, "must lie in [0, 1)"),
        ({"speed_kmh": {"start": 20, "stop": 50, "step": 20}}, "whole number of steps"),
        ({"load_kn": [70, 70]}, "repeated values"),
        ({"healthy": False, "scale": None, "flat": None}, "the grid has no wheels"),
    ],
)
def test_bad_grids_are_refused_naming_the_field(
    tmp_path: Path, changes: dict[str, object], message: str
) -> None:
    import yaml

    data = load_grid(TINY).model_dump(mode="json")
    data.update(changes)
    path = tmp_path / "grid.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(GridError) as err:
        load_grid(path)
    assert message in str(err.value)


def test_a_window_longer_than_a_revolution_is_refused() -> None:
    tiny = load_grid(TINY)
    grid = _grid(signature={**tiny.signature.model_dump(), "xi_end_m": 3.0})
    with pytest.raises(GridError, match="comes round every"):
        build_case(grid, grid.points()[0])


def test_sensors_must_fit_on_the_track() -> None:
    tiny = load_grid(TINY)
    grid = _grid(signature={**tiny.signature.model_dump(), "impact_bay": 3})
    with pytest.raises(GridError, match="do not fit"):
        build_case(grid, grid.points()[0])


def test_unknown_grid_names_the_shipped_ones() -> None:
    with pytest.raises(GridError, match="shipped grids: default, full"):
        load_grid("no-such-grid")


def test_default_library_location_is_package_data() -> None:
    text = (Path(__file__).parents[1] / "pyproject.toml").read_text()
    assert '"data/library-default/library.npz"' in text and '"grids/*.yaml"' in text
    from simulator.library import DEFAULT_LIBRARY

    if (DEFAULT_LIBRARY / "manifest.json").exists():
        assert len(load_default_library()) > 0
    else:
        with pytest.raises(LibraryFormatError, match="scalewatch library build --grid default"):
            load_default_library()
