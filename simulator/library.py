"""The signature library: simulated pad-load signatures over a grid of wheels, speeds and loads.

A *grid* (a reviewable YAML file, ``simulator/grids/*.yaml``) names the model (overrides of the
case, nested like ``scalewatch simulate --print-params``) and the axes it varies: speed, static
wheel load, wheel radius, impact position in the bay, and the defects (healthy, scales by height
and length, flats by length). Each grid point is one short run (:func:`build_case`): from static
equilibrium a lead-in before the signature window, one strike of the defect at the chosen place
in the impact bay, then the ring-down. Each entry keeps its parameters, the pad-load signature at
the K instrumented sleepers around the impact (position-normalised: a fixed number of samples over
a fixed window of wheel position relative to the impact point), the peak contact force, the peak
pad force and the dynamic ratio.

The library is one directory (docs/library.md)::

    PATH/manifest.json   schema, versions, model hash, grid, layout, build time and host, checksum
    PATH/library.npz     the arrays (signatures float16 in kN, parameters, peaks)
    PATH/parts/          while building: one small file per finished entry (removed at the end)

:func:`build_library` runs the missing entries in parallel (local processes or a Dask cluster),
writes each finished entry atomically, and gathers them into the library; a stopped build (even

The library's parts: the grid and each point's case (simulator.library_grid), one entry run and
extracted (simulator.library_entry), the store of entries and libraries, loading included
(simulator.library_store), and the build (simulator.library_build); this module re-exports
their public names.
"""

from __future__ import annotations

from simulator.library_build import (
    BuildReport,
    Unit,
    build_library,
    default_workers,
)
from simulator.library_entry import (
    compute_entry,
    compute_unit,
    extract_entry,
    sensor_sleepers,
    simulate_case,
    unit_key,
)
from simulator.library_grid import (
    GRIDS_DIR,
    KINDS,
    VARIED_FIELDS,
    FlatAxes,
    Grid,
    GridError,
    GridPoint,
    LibraryBuildError,
    LibraryError,
    LibraryFormatError,
    LibraryMismatchError,
    ScaleAxes,
    SignatureLayout,
    SimulatorChoice,
    Span,
    Values,
    Window,
    build_case,
    grid_path,
    load_grid,
    model_dict,
    model_hash,
    template_case,
    window,
)
from simulator.library_store import (
    ARRAYS,
    DEFAULT_LIBRARY,
    LOCK,
    MANIFEST,
    PARAM_COLUMNS,
    PARTS,
    RESULT_COLUMNS,
    SCHEMA,
    SCHEMA_VERSION,
    Entry,
    Library,
    check_model_hash,
    default_library_path,
    entry_key,
    finalise,
    find_library,
    load_default_library,
    load_library,
    read_manifest,
    read_part,
    write_part,
)

__all__ = [
    "ARRAYS",
    "DEFAULT_LIBRARY",
    "GRIDS_DIR",
    "KINDS",
    "LOCK",
    "MANIFEST",
    "PARAM_COLUMNS",
    "PARTS",
    "RESULT_COLUMNS",
    "SCHEMA",
    "SCHEMA_VERSION",
    "VARIED_FIELDS",
    "BuildReport",
    "Entry",
    "FlatAxes",
    "Grid",
    "GridError",
    "GridPoint",
    "Library",
    "LibraryBuildError",
    "LibraryError",
    "LibraryFormatError",
    "LibraryMismatchError",
    "ScaleAxes",
    "SignatureLayout",
    "SimulatorChoice",
    "Span",
    "Unit",
    "Values",
    "Window",
    "build_case",
    "build_library",
    "check_model_hash",
    "compute_entry",
    "compute_unit",
    "default_library_path",
    "default_workers",
    "entry_key",
    "extract_entry",
    "finalise",
    "find_library",
    "grid_path",
    "load_default_library",
    "load_grid",
    "load_library",
    "model_dict",
    "model_hash",
    "read_manifest",
    "read_part",
    "sensor_sleepers",
    "simulate_case",
    "template_case",
    "unit_key",
    "window",
    "write_part",
]
