"""The signature library's entries: one grid point (or one unit of points) run and extracted.

:func:`simulate_case` is the one place where the library calls the simulator;
:func:`extract_entry` takes a run's signature and peaks; :func:`compute_entry` and
:func:`compute_unit` (the points of one cell that share the prefix of their runs,
:func:`unit_key`) are what a worker process or a Dask worker runs. Part of
:mod:`simulator.library`, which re-exports these names.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from simulator.library_grid import (
    Grid,
    GridPoint,
    LibraryBuildError,
    SimulatorChoice,
    build_case,
    window,
)
from simulator.library_store import Entry, entry_key
from simulator.params import Case
from simulator.results import Result, code_version

# --------------------------------------------------------------------------------------------
# One entry


def simulate_case(
    case: Case, choice: SimulatorChoice, sensors: Sequence[int] | None = None
) -> Result:
    """Run one library case: the one place where the library calls the simulator.

    The fast path runs the case as it is (its contact line is already the fast path's, set by
    the grid's model), so the result's case hash is the entry's. ``sensors``: the sleepers
    whose pads the fast path computes (:func:`sensor_sleepers`; the others are recorded as 0).
    """
    if choice.path == "full":
        from simulator.solver import simulate

        return simulate(case)
    from simulator import fast

    return fast.simulate(
        case,
        cutoff_hz=choice.modal_cutoff_hz,
        contact_element_length=None,
        record_sleepers=sensors,
    )


def sensor_sleepers(grid: Grid, point: GridPoint) -> list[int]:
    """The sleepers (numbered from 1) of a point's signature: the only pads an entry keeps.
    The wheel runs over none but them in its window (from ``lead_in_m`` before the signature's
    first position to its last), so the peak pad force is among them too."""
    return [int(s) for s in window(grid, point).bay + grid.signature.sensor_offsets]


def extract_entry(
    result: Result, grid: Grid, point: GridPoint, key: str, compute_s: float = 0.0
) -> Entry:
    """The signature and the peaks of one run.

    The signature is the force in the pads of the K sensors when the wheel is at the positions
    ``layout.xi()`` from the impact point: recorded samples of the run (:func:`window` puts
    them there), not interpolated.
    """
    lay = grid.signature
    win = window(grid, point)
    arrays = result.arrays
    xi_run = arrays["wheel_x"] - win.x_impact
    xi = lay.xi()
    rows = win.first_sample + lay.oversample * np.arange(lay.samples)
    if rows[-1] >= len(xi_run) or not np.allclose(xi_run[rows], xi, rtol=0, atol=1e-9):
        raise LibraryBuildError(
            f"{point.label()}: the run's samples do not fall on the signature's positions "
            f"{xi[0]:.3f} … {xi[-1]:.3f} m"
        )
    columns = win.bay - 1 + lay.sensor_offsets  # sleeper numbers − 1
    signature = arrays["pad_force"][rows][:, columns].T
    inside = (xi_run >= xi[0]) & (xi_run <= xi[-1])
    peaks = result.peaks
    load = point.load_kn * 1e3
    results = {
        "peak_contact_force_kn": peaks["normal_force"] / 1e3,
        "peak_pad_force_kn": peaks["pad_force"] / 1e3,
        "dynamic_ratio": peaks["normal_force"] / load,
        "peak_contact_xi_m": peaks["normal_force_x"] - win.x_impact,
        "min_contact_force_kn": float(arrays["normal_force"][inside].min()) / 1e3,
    }
    return Entry(
        key=key,
        case_hash=result.metadata["case_hash"],
        signature_kn=(signature / 1e3).astype(np.float32),
        results=results,
        compute_s=compute_s,
        code_version=code_version(),
    )


@functools.lru_cache(maxsize=8)
def _grid_from_json(grid_json: str) -> Grid:
    return Grid.model_validate_json(grid_json)


def compute_entry(grid_json: str, point: GridPoint) -> Entry:
    """Build, run and extract one grid point (what a worker process or a Dask worker runs)."""
    grid = _grid_from_json(grid_json)
    case = build_case(grid, point)
    key = entry_key(case, grid)
    started = time.perf_counter()
    try:
        result = simulate_case(case, grid.simulator, sensor_sleepers(grid, point))
    except Exception as exc:
        raise LibraryBuildError(f"{point.label()}: the simulation failed: {exc}") from exc
    return extract_entry(result, grid, point, key, time.perf_counter() - started)


def fit_contacts(grid_json: str, point: GridPoint) -> float:
    """Make the half-space fit of one grid point's wheel (kept on disk for the runs that need
    it, :func:`simulator.solver.prepare_contacts`); returns the seconds it took."""
    from simulator.solver import prepare_contacts

    started = time.perf_counter()
    prepare_contacts(build_case(_grid_from_json(grid_json), point))
    return time.perf_counter() - started


def fit_identity(case: Case) -> str | None:
    """What one point's half-space fit depends on that differs within a grid (its wheel: the
    radius and the defects); None where the point needs no fit."""
    from simulator.contact_laws import canonical_wheel, needs_halfspace_fit

    if not needs_halfspace_fit(case.contact, case.wheel):
        return None

    return canonical_wheel(case.wheel)[0].model_dump_json()


def unit_key(grid: Grid, point: GridPoint, case: Case) -> tuple[Any, ...]:
    """Which unit of work a grid point belongs to: on the fast path, the points of one cell
    (speed, load, radius, position) whose wheels have the same contact line (a high scale or a
    long flat lengthens it) run the same window from the same state until their defects first
    come under the line, and share that prefix (:func:`simulator.fast.simulate_family`); on
    the full model every point is a unit of its own."""
    if grid.simulator.path != "fast":
        return (point,)
    from simulator.contact import contact_half_length

    cell = (point.radius_m, point.load_kn, point.speed_kmh, point.position)
    return (*cell, contact_half_length(case.contact, case.wheel))


def compute_unit(grid_json: str, points: Sequence[GridPoint]) -> list[Entry]:
    """Build, run and extract the grid points of one unit of work (:func:`unit_key`), sharing
    the common prefix of their runs: what a worker process or a Dask worker runs. Each entry
    equals :func:`compute_entry`'s of its point, bit for bit."""
    grid = _grid_from_json(grid_json)
    if grid.simulator.path != "fast" or len(points) == 1:
        return [compute_entry(grid_json, p) for p in points]
    from simulator import fast

    cases = [build_case(grid, p) for p in points]
    keys = [entry_key(c, grid) for c in cases]
    try:
        # the track's modes are read once per process (ModalTrack.cached keeps them)
        runs = fast.simulate_family(
            cases,
            cutoff_hz=grid.simulator.modal_cutoff_hz,
            contact_element_length=None,
            record_sleepers=sensor_sleepers(grid, points[0]),
        )
    except Exception as exc:
        raise LibraryBuildError(
            f"{points[0].label()} and {len(points) - 1} more of its cell: the simulation "
            f"failed: {exc}"
        ) from exc
    return [
        extract_entry(run.result, grid, p, k, run.compute_s)
        for run, p, k in zip(runs, points, keys, strict=True)
    ]
