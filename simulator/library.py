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
by SIGKILL) restarts where it stopped. :func:`load_library` reads a library for matching and
refuses one built for another model (:class:`LibraryMismatchError`).
"""

from __future__ import annotations

import contextlib
import fcntl
import functools
import hashlib
import json
import math
import os
import platform
import shutil
import socket
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import IO, Any, Literal

import numpy as np
import yaml
from numpy.typing import NDArray
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    PrivateAttr,
    ValidationError,
    field_validator,
    model_validator,
)

from simulator.params import (
    Case,
    Defect,
    FlatDefect,
    ScaleDefect,
    TrackParams,
    impact_placement,
)
from simulator.results import Result, canonical_case_json, case_hash, code_version

SCHEMA = "scalewatch-library"
SCHEMA_VERSION = 1
MANIFEST = "manifest.json"
ARRAYS = "library.npz"
PARTS = "parts"
LOCK = ".build.lock"
KINDS = ("healthy", "scale", "flat")
"""Defect kinds, in the order of their codes in the ``kind`` array (0, 1, 2)."""

GRIDS_DIR = Path(__file__).resolve().parent / "grids"
DEFAULT_LIBRARY = Path(__file__).resolve().parent / "data" / "library-default"
"""Where the shipped default library lives (package data)."""

VARIED_FIELDS: tuple[tuple[str, ...], ...] = (
    ("speed",),
    ("wheel_start",),
    ("vehicle", "static_wheel_load"),
    ("wheel", "r_w"),
    ("wheel", "defects"),
    ("solver", "duration"),
    ("solver", "output_rate"),
)
"""Case fields that the library sets for every grid point; everything else is the model."""

PARAM_COLUMNS: dict[str, tuple[str, str]] = {
    "height_mm": ("mm", "scale height h_max (0 for healthy wheels and flats)"),
    "length_mm": ("mm", "defect length L (0 for healthy wheels)"),
    "speed_kmh": ("km/h", "vehicle speed"),
    "load_kn": ("kN", "static wheel load"),
    "radius_m": ("m", "nominal wheel radius R_W"),
    "position": ("bay", "impact point in the impact bay: 0 over its first sleeper, 0.5 mid-bay"),
}
RESULT_COLUMNS: dict[str, tuple[str, str]] = {
    "peak_contact_force_kn": ("kN", "largest contact force F_N of the run (exact, every step)"),
    "peak_pad_force_kn": ("kN", "largest force in any rail pad of the run (exact, every step)"),
    "dynamic_ratio": ("-", "peak contact force / static wheel load"),
    "peak_contact_xi_m": ("m", "wheel position at the peak contact force, from the impact point"),
    "min_contact_force_kn": (
        "kN",
        "smallest recorded contact force inside the signature window (0: the wheel lost contact)",
    ),
}

FloatArray = NDArray[np.float64]


class LibraryError(Exception):
    """A library or a grid that cannot be used; the message says why."""


class GridError(LibraryError):
    """A grid file that is invalid (names the field and the reason)."""


class LibraryFormatError(LibraryError):
    """A library directory that is missing, incomplete or of an unknown schema."""


class LibraryMismatchError(LibraryError):
    """A library built for another model than the one expected (the station's)."""


class LibraryBuildError(LibraryError):
    """A build that cannot go on (another build holds the directory, an entry failed)."""


# --------------------------------------------------------------------------------------------
# Grids


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Span(_Model):
    """An inclusive arithmetic range of values: start, start + step, …, stop."""

    start: float
    stop: float
    step: float = Field(gt=0)

    def values(self) -> tuple[float, ...]:
        n = round((self.stop - self.start) / self.step)
        if n < 0 or abs(self.start + n * self.step - self.stop) > 1e-9 * max(1.0, abs(self.stop)):
            raise ValueError(
                f"stop {self.stop} is not start {self.start} plus a whole number of steps "
                f"{self.step}"
            )
        return tuple(round(self.start + i * self.step, 10) for i in range(n + 1))


Values = list[float] | Span


def _values(spec: Values) -> tuple[float, ...]:
    return spec.values() if isinstance(spec, Span) else tuple(float(v) for v in spec)


class ScaleAxes(_Model):
    """The scales of a grid: every height with every length."""

    height_mm: Values
    length_mm: Values


class FlatAxes(_Model):
    """The flats of a grid: every length, of one shape."""

    length_mm: Values
    shape: Literal["worn", "fresh"] = "worn"


class SignatureLayout(_Model):
    """Window, sensors and sampling of the signatures (docs/library.md: why these defaults)."""

    sensors_before: int = Field(
        4, ge=0, description="instrumented sleepers before the impact bay's first sleeper"
    )
    sensors_after: int = Field(
        5, ge=1, description="instrumented sleepers after it (the impact bay's second sleeper, …)"
    )
    xi_start_m: float = Field(
        -0.25, lt=0, description="window start: wheel position from the impact point [m]"
    )
    xi_end_m: float = Field(1.25, gt=0, description="window end, from the impact point [m]")
    samples: int = Field(301, ge=8, description="samples of each signature over the window")
    oversample: int = Field(
        4, ge=1, description="recorded samples per signature sample (for the peak pad force)"
    )
    lead_in_m: float = Field(
        0.55, ge=0, description="run before the window starts, at least this distance [m]"
    )
    lead_in_s: float = Field(
        0.04, ge=0, description="… and at least this time [s] (the start transient decays)"
    )
    impact_bay: int | None = Field(
        None, ge=1, description="bay of the impact (between sleepers k and k+1); None: middle"
    )
    dtype: Literal["float16", "float32"] = Field(
        "float16", description="storage precision of the signatures"
    )

    @property
    def sensors(self) -> int:
        """K, the number of instrumented sleepers."""
        return self.sensors_before + 1 + self.sensors_after

    @property
    def sensor_offsets(self) -> NDArray[np.int64]:
        """Sleeper numbers of the sensors relative to the impact bay's first sleeper."""
        return np.arange(-self.sensors_before, self.sensors_after + 1)

    def xi(self) -> FloatArray:
        """Wheel positions of the samples, relative to the impact point [m]."""
        return np.linspace(self.xi_start_m, self.xi_end_m, self.samples)


class SimulatorChoice(_Model):
    """Which simulator runs the entries (part of the model hash)."""

    path: Literal["fast", "full"] = Field(
        "fast",
        description="'fast': simulator.fast (modal track, 1 mm contact elements); 'full': "
        "simulator.solver (needed for support gaps)",
    )
    modal_cutoff_hz: float = Field(
        3000.0, gt=0, description="fast path: highest track mode kept [Hz]"
    )


class Grid(_Model):
    """A grid of library runs: the model, the axes it varies, the signature layout."""

    name: str = Field(min_length=1)
    description: str = ""
    model: dict[str, Any] = Field(
        default_factory=dict,
        description="overrides of the case (nested like `scalewatch simulate --print-params`); "
        "part of the model hash",
    )
    track_classes: dict[str, dict[str, Any]] = Field(
        default_factory=dict,
        description="named sets of further model overrides (track stiffness classes); a build "
        "picks one (`--track-class`) and makes a library of its own model hash",
    )
    speed_kmh: Values
    load_kn: Values
    radius_m: Values
    position: Values = Field(description="impact positions as fractions of the bay, 0 … < 1")
    healthy: bool = True
    scale: ScaleAxes | None = None
    flat: FlatAxes | None = None
    signature: SignatureLayout = Field(default_factory=SignatureLayout)
    simulator: SimulatorChoice = Field(default_factory=SimulatorChoice)
    _cache: dict[str, Any] = PrivateAttr(default_factory=dict)

    @field_validator("position")
    @classmethod
    def _positions_in_bay(cls, v: Values) -> Values:
        for p in _values(v):
            if not 0.0 <= p < 1.0:
                raise ValueError(f"position {p} must lie in [0, 1) (a fraction of the bay)")
        return v

    @model_validator(mode="after")
    def _axes(self) -> Grid:
        for name in ("speed_kmh", "load_kn", "radius_m", "position"):
            vals = _values(getattr(self, name))
            if not vals:
                raise ValueError(f"{name}: needs at least one value")
            if len(set(vals)) != len(vals):
                raise ValueError(f"{name}: repeated values")
            if name != "position" and min(vals) <= 0:
                raise ValueError(f"{name}: values must be positive")
        for kind in ("scale", "flat"):
            axes = getattr(self, kind)
            if axes is None:
                continue
            for name in type(axes).model_fields:
                if name == "shape":
                    continue
                vals = _values(getattr(axes, name))
                if not vals or min(vals) <= 0:
                    raise ValueError(f"{kind}.{name}: needs positive values")
        if not (self.healthy or self.scale or self.flat):
            raise ValueError("the grid has no wheels: set healthy, scale or flat")
        for path in VARIED_FIELDS:
            node: Any = self.model
            for part in path:
                node = node.get(part) if isinstance(node, dict) else None
            if node is not None:
                raise ValueError(
                    f"model.{'.'.join(path)} is set by the grid for every point; remove it"
                )
        return self

    def with_track_class(self, name: str | None) -> Grid:
        """The grid with the model overrides of track class ``name`` merged in."""
        if name is None:
            return self
        if name not in self.track_classes:
            known = ", ".join(sorted(self.track_classes)) or "none"
            raise GridError(f"track class '{name}' is not in grid {self.name} (classes: {known})")
        model = _deep_merge(self.model, self.track_classes[name], "model.")
        data = self.model_dump(mode="json")
        data.update(name=f"{self.name}-{name}", model=model, track_classes={})
        return Grid.model_validate(data)

    def points(self) -> list[GridPoint]:
        """Every grid point, in the library's order (healthy, scales, flats; then radius, load,
        speed, position; then length and height)."""
        radii, loads = _values(self.radius_m), _values(self.load_kn)
        speeds, positions = _values(self.speed_kmh), _values(self.position)
        defects: list[tuple[str, float, float]] = []
        if self.healthy:
            defects.append(("healthy", 0.0, 0.0))
        if self.scale is not None:
            for length in _values(self.scale.length_mm):
                for height in _values(self.scale.height_mm):
                    defects.append(("scale", height, length))
        if self.flat is not None:
            for length in _values(self.flat.length_mm):
                defects.append(("flat", 0.0, length))
        return [
            GridPoint(kind, h, ln, v, w, r, p)
            for kind in KINDS
            for r in radii
            for w in loads
            for v in speeds
            for p in positions
            for k, h, ln in defects
            if k == kind
        ]

    def first_point(self) -> GridPoint:
        """The grid's first point (without listing them all)."""
        kind = "healthy" if self.healthy else "scale" if self.scale is not None else "flat"
        height = _values(self.scale.height_mm)[0] if kind == "scale" and self.scale else 0.0
        length = {
            "healthy": 0.0,
            "scale": _values(self.scale.length_mm)[0] if self.scale else 0.0,
            "flat": _values(self.flat.length_mm)[0] if self.flat else 0.0,
        }[kind]
        return GridPoint(
            kind,
            height,
            length,
            _values(self.speed_kmh)[0],
            _values(self.load_kn)[0],
            _values(self.radius_m)[0],
            _values(self.position)[0],
        )


@dataclass(frozen=True)
class GridPoint:
    """One run of the grid (edge units, as in the grid file)."""

    kind: str
    height_mm: float
    length_mm: float
    speed_kmh: float
    load_kn: float
    radius_m: float
    position: float

    def label(self) -> str:
        what = {
            "healthy": "healthy",
            "scale": f"scale {self.height_mm:g} mm × {self.length_mm:g} mm",
            "flat": f"flat {self.length_mm:g} mm",
        }[self.kind]
        return (
            f"{what}, {self.speed_kmh:g} km/h, {self.load_kn:g} kN, R_W {self.radius_m:g} m, "
            f"position {self.position:g}"
        )


def _deep_merge(base: dict[str, Any], override: dict[str, Any], where: str) -> dict[str, Any]:
    out = dict(base)
    for key, value in override.items():
        if isinstance(value, dict) and isinstance(base.get(key), dict):
            out[key] = _deep_merge(base[key], value, f"{where}{key}.")
        else:
            out[key] = value
    return out


def grid_path(name_or_path: str | Path) -> Path:
    """A grid file: a path, or the name of a shipped grid (``default``, ``full``)."""
    path = Path(name_or_path)
    if path.exists():
        return path
    shipped = GRIDS_DIR / f"{name_or_path}.yaml"
    if shipped.exists():
        return shipped
    names = ", ".join(sorted(p.stem for p in GRIDS_DIR.glob("*.yaml")))
    raise GridError(f"no grid file {name_or_path} (shipped grids: {names})")


def load_grid(name_or_path: str | Path, track_class: str | None = None) -> Grid:
    """Read and check a grid file (a path or a shipped grid's name)."""
    path = grid_path(name_or_path)
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise GridError(f"cannot read grid {path}: {exc}") from exc
    if not isinstance(data, dict):
        raise GridError(f"grid {path} must hold a mapping")
    try:
        grid = Grid.model_validate(data)
    except ValidationError as exc:
        raise GridError(f"grid {path}: {_validation_message(exc)}") from exc
    grid = grid.with_track_class(track_class)
    template_case(grid)  # the model overrides must make a valid case
    return grid


def _validation_message(exc: ValidationError) -> str:
    err = exc.errors()[0]
    where = ".".join(str(x) for x in err["loc"]) or "grid"
    return f"'{where}': {err['msg']}"


# --------------------------------------------------------------------------------------------
# Cases


def _model_dict(grid: Grid) -> dict[str, Any]:
    """The case parameters of the grid's model (defaults with the overrides), cached."""
    cached = grid._cache.get("model")
    if cached is None:
        cached = _check_overrides(_base_case(grid).model_dump(mode="json"), grid.model, "model.")
        grid._cache["model"] = cached
        grid._cache["track"] = TrackParams.model_validate(cached["track"])
    return cached


def _base_case(grid: Grid) -> Case:
    """The defaults the grid's model overrides: Appendix A, with the fast path's contact line
    (1 mm elements) when the fast path runs the entries."""
    case = Case()
    if grid.simulator.path == "fast":
        from simulator.fast import fast_contact

        case = fast_contact(case)
    return case


def _track(grid: Grid) -> TrackParams:
    _model_dict(grid)
    track: TrackParams = grid._cache["track"]
    return track


def _check_overrides(base: dict[str, Any], override: dict[str, Any], where: str) -> dict[str, Any]:
    out = dict(base)
    for key, value in override.items():
        if key not in base:
            raise GridError(f"{where}{key}: unknown parameter")
        if isinstance(value, dict) and isinstance(base[key], dict):
            out[key] = _check_overrides(base[key], value, f"{where}{key}.")
        else:
            out[key] = value
    return out


@dataclass(frozen=True)
class Window:
    """Where and when the run of one grid point strikes, how long it runs, how it records."""

    bay: int  # impact bay (between sleepers bay and bay + 1)
    x_impact: float  # track position of the impact point [m]
    t_impact: float  # time the defect's centre reaches it [s]
    dt: float  # time step [s], at most the model's solver.dt
    record_every: int  # steps between recorded samples
    first_sample: int  # recorded sample at the signature's first position
    duration: float  # simulated time [s]
    steps: int  # time steps

    @property
    def output_rate(self) -> float:
        return 1.0 / (self.record_every * self.dt)


def window(grid: Grid, point: GridPoint) -> Window:
    """The run's window: a lead-in from static equilibrium, the signature window, one strike.

    The signature's samples are ``dx`` apart in wheel position; the time step is the largest not
    above the model's ``solver.dt`` that makes ``dx`` a whole number ``oversample·k`` of steps,
    and the run records every ``k`` steps, so that every signature sample is a recorded sample
    (no interpolation). The wheel starts a whole number of samples, at least
    ``max(lead_in_m, lead_in_s·V)``, before the window's start; the defect's centre reaches the
    impact point at ``t_impact``; the run ends on the window's last sample (docs/library.md).
    """
    model = _model_dict(grid)
    track = _track(grid)
    lay = grid.signature
    bay = lay.impact_bay or track.n_sleepers // 2
    speed = point.speed_kmh / 3.6
    dx = (lay.xi_end_m - lay.xi_start_m) / (lay.samples - 1)
    dt_max = float(model["solver"]["dt"])
    every = max(1, math.ceil(dx / (lay.oversample * speed * dt_max) - 1e-9))
    per_sample = lay.oversample * every
    dt = dx / (speed * per_sample)
    lead = max(lay.lead_in_m, lay.lead_in_s * speed)
    lead_samples = max(1, math.ceil(lead / dx - 1e-9))
    before = lead_samples * dx - lay.xi_start_m
    steps = (lead_samples + lay.samples - 1) * per_sample + 1
    x_impact = track.sleeper_position(bay) + point.position * track.l_sl
    return Window(
        bay=bay,
        x_impact=x_impact,
        t_impact=before / speed,
        dt=dt,
        record_every=every,
        first_sample=lead_samples * lay.oversample,
        duration=steps * dt,
        steps=steps,
    )


def build_case(grid: Grid, point: GridPoint) -> Case:
    """The case of one grid point: the grid's model with this point's wheel, load and speed.

    One strike of the defect falls in the window: the defect's centre reaches the impact point
    (``position`` of the impact bay) at ``t_impact`` (:func:`simulator.params.impact_placement`),
    and the wheel's circumference is longer than the run, so it strikes only once.
    """
    model = _model_dict(grid)
    win = window(grid, point)
    lay = grid.signature
    track = _track(grid)
    speed = point.speed_kmh / 3.6
    r_w = point.radius_m
    start, angle = impact_placement(
        speed=speed, r_w=r_w, track=track, bay=win.bay, fraction=point.position, time=win.t_impact
    )
    length = point.length_mm * 1e-3
    circumference = 2 * math.pi * r_w
    reach = length / 2 + math.sqrt(2 * r_w * max(point.height_mm, 0.5) * 1e-3) + 0.02
    travelled = speed * win.t_impact
    if travelled > circumference - reach or lay.xi_end_m > circumference - reach:
        raise GridError(
            f"{point.label()}: the run covers {travelled:.2f} m before and {lay.xi_end_m:.2f} m "
            f"after the impact, but the defect comes round every {circumference:.2f} m; "
            "shorten signature.lead_in_* or signature.xi_*"
        )
    defects: tuple[Defect, ...]
    if point.kind == "scale":
        defects = (ScaleDefect(height=point.height_mm * 1e-3, length=length, angle=angle),)
    elif point.kind == "flat":
        shape = grid.flat.shape if grid.flat is not None else "worn"
        defects = (FlatDefect(length=length, shape=shape, angle=angle),)
    else:
        defects = ()
    data = json.loads(json.dumps(model))
    data["speed"] = speed
    data["wheel_start"] = start
    data["vehicle"]["static_wheel_load"] = point.load_kn * 1e3
    data["wheel"]["r_w"] = r_w
    data["wheel"]["defects"] = [d.model_dump() for d in defects]
    data["solver"]["duration"] = win.duration
    data["solver"]["dt"] = win.dt
    data["solver"]["output_rate"] = win.output_rate
    lo = win.bay - lay.sensors_before
    hi = win.bay + 1 + lay.sensors_after
    if lo < 1 or hi > track.n_sleepers:
        raise GridError(
            f"the sensors (sleepers {lo} … {hi}) do not fit on the {track.n_sleepers}-sleeper "
            "track: add sleepers (model.track.n_sleepers) or move signature.impact_bay"
        )
    try:
        return Case.model_validate(data)
    except ValidationError as exc:
        raise GridError(f"{point.label()}: {_validation_message(exc)}") from exc


def template_case(grid: Grid) -> Case:
    """The case of the grid's first point (checks that the model overrides make a valid case)."""
    return build_case(grid, grid.first_point())


def model_dict(grid: Grid) -> dict[str, Any]:
    """The grid's model: every case parameter except those the grid sets for each point."""
    case = json.loads(canonical_case_json(template_case(grid)))
    for path in VARIED_FIELDS:
        node = case
        for part in path[:-1]:
            node = node[part]
        node.pop(path[-1], None)
    # each point runs at the largest step ≤ solver.dt that fits its speed (window()): the model
    # holds that bound
    case["solver"]["dt"] = float(_model_dict(grid)["solver"]["dt"])
    case["simulator"] = grid.simulator.model_dump(mode="json")
    return case


def model_hash(grid: Grid) -> str:
    """SHA-256 of the grid's model (:func:`model_dict`, canonical JSON): the identity a station
    is configured with. Two grids over the same model have the same hash whatever their axes."""
    text = json.dumps(model_dict(grid), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def entry_key(case: Case, grid: Grid) -> str:
    """Identity of a library entry: its case, the simulator that runs it, the signature layout
    and the library schema."""
    text = json.dumps(
        {
            "schema": SCHEMA_VERSION,
            "case_hash": case_hash(canonical_case_json(case)),
            "simulator": grid.simulator.model_dump(mode="json"),
            "layout": grid.signature.model_dump(mode="json"),
        },
        sort_keys=True,
    )
    return hashlib.sha256(text.encode()).hexdigest()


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


@dataclass
class Entry:
    """One computed library entry (full precision; the library stores it reduced)."""

    key: str
    case_hash: str
    signature_kn: NDArray[np.float32]  # (K, samples)
    results: dict[str, float]  # RESULT_COLUMNS
    compute_s: float
    code_version: str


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


# --------------------------------------------------------------------------------------------
# Parts: one file per finished entry


def _fsync_dir(path: Path) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _atomic_write(path: Path, write: Callable[[IO[bytes]], None]) -> None:
    """Write ``path`` through a temporary file in the same directory, fsync, os.replace."""
    tmp = path.with_name(f".tmp-{path.name}-{os.getpid()}-{threading.get_ident()}")
    try:
        with tmp.open("wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
    _fsync_dir(path.parent)


def write_part(parts: Path, entry: Entry) -> Path:
    """Store one finished entry atomically as ``parts/<key>.npz``."""
    meta = {
        "key": entry.key,
        "case_hash": entry.case_hash,
        "code_version": entry.code_version,
        "compute_s": entry.compute_s,
        "results": entry.results,
    }
    path = parts / f"{entry.key}.npz"

    def write(fh: IO[bytes]) -> None:
        np.savez(
            fh, allow_pickle=False, meta=np.array(json.dumps(meta)), signature_kn=entry.signature_kn
        )

    _atomic_write(path, write)
    return path


def read_part(parts: Path, key: str, layout: SignatureLayout) -> Entry | None:
    """The entry stored for ``key``, or None if there is none or it is not a complete, valid
    entry of this code version and layout (such a file is removed)."""
    path = parts / f"{key}.npz"
    if not path.exists():
        return None
    try:
        with np.load(path, allow_pickle=False) as data:
            meta = json.loads(str(data["meta"]))
            signature = np.asarray(data["signature_kn"], dtype=np.float32)
        ok = (
            meta["key"] == key
            and meta["code_version"] == code_version()
            and signature.shape == (layout.sensors, layout.samples)
            and bool(np.all(np.isfinite(signature)))
            and set(meta["results"]) == set(RESULT_COLUMNS)
        )
        if ok:
            return Entry(
                key=key,
                case_hash=meta["case_hash"],
                signature_kn=signature,
                results={k: float(v) for k, v in meta["results"].items()},
                compute_s=float(meta["compute_s"]),
                code_version=meta["code_version"],
            )
    except Exception:  # a damaged file of any kind: recompute it
        pass
    with contextlib.suppress(FileNotFoundError):
        path.unlink()
    return None


# --------------------------------------------------------------------------------------------
# Runners


def _watch_parent(parent: int) -> None:
    """In a worker process: exit when the build that started it is gone (even by SIGKILL)."""

    def watch() -> None:
        while True:
            if os.getppid() != parent:
                os._exit(1)
            time.sleep(0.5)

    threading.Thread(target=watch, daemon=True).start()


Unit = Sequence[GridPoint]


def _run_local(grid_json: str, units: Sequence[Unit], workers: int) -> Iterator[list[Entry]]:
    if workers == 1:
        for unit in units:
            yield compute_unit(grid_json, unit)
        return
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait

    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(
        max_workers=workers, mp_context=ctx, initializer=_watch_parent, initargs=(os.getpid(),)
    ) as pool:
        todo = iter(units)
        running: set[Future[list[Entry]]] = set()
        try:
            while True:
                while len(running) < 2 * workers:
                    nxt = next(todo, None)
                    if nxt is None:
                        break
                    running.add(pool.submit(compute_unit, grid_json, list(nxt)))
                if not running:
                    return
                done, running = wait(running, return_when=FIRST_COMPLETED)
                for fut in done:
                    yield fut.result()
        finally:
            for fut in running:
                fut.cancel()


def _run_dask(grid_json: str, units: Sequence[Unit], address: str) -> Iterator[list[Entry]]:
    try:
        from dask.distributed import Client, as_completed
    except ImportError as exc:  # pragma: no cover - depends on the installation
        raise LibraryBuildError(
            "--scheduler needs dask.distributed: pip install -e '.[cluster]'"
        ) from exc
    try:
        client = Client(address, timeout=30)
    except (OSError, TimeoutError) as exc:
        raise LibraryBuildError(f"cannot reach the Dask scheduler at {address}: {exc}") from exc
    with client:
        futures = client.map(
            compute_unit,
            [grid_json] * len(units),
            [list(u) for u in units],
            pure=False,
            key=[f"library-unit-{i}-{os.getpid()}-{time.time_ns()}" for i in range(len(units))],
        )
        try:
            for fut in as_completed(futures):
                entries = fut.result()
                fut.release()
                yield entries
        finally:
            client.cancel(futures)


# --------------------------------------------------------------------------------------------
# Build


@dataclass
class BuildReport:
    """What a build did."""

    path: Path
    entries: int
    computed: int
    reused: int
    wall_time_s: float
    steps: int  # time steps of the computed entries
    size_bytes: int = 0
    extra: dict[str, Any] = field(default_factory=dict)


@contextlib.contextmanager
def _build_lock(out: Path) -> Iterator[None]:
    with (out / LOCK).open("w") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError as exc:
            raise LibraryBuildError(f"another build is writing {out}") from exc
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def default_workers() -> int:
    """All cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def build_library(
    grid: Grid,
    out: str | Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    points: Sequence[GridPoint] | None = None,
    progress: bool = True,
    keep_parts: bool = False,
    share_prefix: bool = True,
) -> BuildReport:
    """Build the library of ``grid`` in directory ``out``, resuming a stopped build.

    Every grid point (or ``points``, a subset) whose entry is not yet in ``out/parts`` is run,
    on ``workers`` local processes (default: all cores) or on the Dask cluster at ``scheduler``
    (``tcp://host:port``); each finished entry is written atomically to ``out/parts`` by this
    process. Then the parts are gathered into ``out/library.npz`` and ``out/manifest.json``
    (written last), and ``out/parts`` is removed unless ``keep_parts``. The points of one
    cell that share a contact line run as one unit, sharing the prefix of their runs
    (:func:`unit_key`); ``share_prefix=False`` runs every point alone (the same entries; for
    benchmarks).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    parts = out / PARTS
    parts.mkdir(exist_ok=True)
    started = time.perf_counter()
    pts = list(grid.points() if points is None else points)
    if not pts:
        raise LibraryBuildError("no grid points to build")
    grid_json = grid.model_dump_json()
    with _build_lock(out):
        for tmp in parts.glob(".tmp-*"):
            tmp.unlink(missing_ok=True)
        keys, unit_of = [], {}
        for p in pts:
            case = build_case(grid, p)
            keys.append(entry_key(case, grid))
            unit_of[p] = unit_key(grid, p, case) if share_prefix else (p,)
        if len(set(keys)) != len(keys):
            raise GridError(f"grid {grid.name}: two points give the same case")
        _parts_from_finished_library(out, grid, set(keys))
        todo = [
            (p, k)
            for p, k in zip(pts, keys, strict=True)
            if read_part(parts, k, grid.signature) is None
        ]
        # the units of work (the missing points of a cell that share a prefix), the longest
        # first: the pool's tail is short and the ETA honest sooner
        grouped: dict[tuple[Any, ...], list[GridPoint]] = {}
        for p, _ in todo:
            grouped.setdefault(unit_of[p], []).append(p)
        units = sorted(grouped.values(), key=lambda u: -sum(window(grid, p).steps for p in u))
        workers = workers or default_workers()
        from tqdm import tqdm

        bar = tqdm(
            total=len(pts),
            initial=len(pts) - len(todo),
            unit="entry",
            desc=f"library {grid.name}",
            disable=not progress,
            file=sys.stderr,
            smoothing=0.05,
            dynamic_ncols=True,
        )
        todo_points = [p for p, _ in todo]
        runner = (
            _run_dask(grid_json, units, scheduler)
            if scheduler
            else _run_local(grid_json, units, workers)
        )
        with bar:
            for entries in runner:
                for entry in entries:
                    write_part(parts, entry)
                    bar.update(1)
        computed = len(todo)
        steps = sum(window(grid, p).steps for p in todo_points)
        where = scheduler or f"local, {workers} process{'es' if workers > 1 else ''}"
        size = finalise(grid, out, pts, keys, built_with=where)
        if not keep_parts:
            shutil.rmtree(parts, ignore_errors=True)
    return BuildReport(
        path=out,
        entries=len(pts),
        computed=computed,
        reused=len(pts) - computed,
        wall_time_s=time.perf_counter() - started,
        steps=steps,
        size_bytes=size,
    )


def _parts_from_finished_library(out: Path, grid: Grid, wanted: set[str]) -> int:
    """Turn the entries of a finished library already in ``out`` (same code version and
    layout) that the build wants back into parts, so that re-running a build, or one of a
    grown grid, computes only what is new. Returns how many."""
    if not (out / MANIFEST).exists():
        return 0
    try:
        old = load_library(out)
    except LibraryError:
        return 0
    lay = grid.signature
    if old.code_version != code_version() or old.signatures.shape[1:] != (
        lay.sensors,
        lay.samples,
    ):
        return 0
    parts = out / PARTS
    count = 0
    for i, key in enumerate(old.arrays["entry_key"]):
        key = str(key)
        if key not in wanted or (parts / f"{key}.npz").exists():
            continue
        entry = Entry(
            key=key,
            case_hash=str(old.arrays["case_hash"][i]),
            signature_kn=old.signatures[i].astype(np.float32),
            results={name: float(old.arrays[name][i]) for name in RESULT_COLUMNS},
            compute_s=0.0,
            code_version=old.code_version,
        )
        write_part(parts, entry)
        count += 1
    return count


def _file_sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


def finalise(
    grid: Grid,
    out: Path,
    points: Sequence[GridPoint],
    keys: Sequence[str],
    built_with: str = "",
) -> int:
    """Gather the parts of ``points`` into the library files; returns their size [bytes]."""
    lay = grid.signature
    n = len(points)
    dtype = np.dtype(lay.dtype)
    signatures = np.empty((n, lay.sensors, lay.samples), dtype=dtype)
    results = {name: np.empty(n, dtype=np.float32) for name in RESULT_COLUMNS}
    hashes = np.empty(n, dtype="<U64")
    compute_s = 0.0
    for i, key in enumerate(keys):
        entry = read_part(out / PARTS, key, lay)
        if entry is None:
            raise LibraryBuildError(f"entry {points[i].label()} is missing from {out / PARTS}")
        signatures[i] = entry.signature_kn.astype(dtype)
        for name in RESULT_COLUMNS:
            results[name][i] = entry.results[name]
        hashes[i] = entry.case_hash
        compute_s += entry.compute_s
    arrays: dict[str, np.ndarray] = {
        "signature_kn": signatures,
        "xi_m": lay.xi(),
        "sensor_offset": lay.sensor_offsets.astype(np.int16),
        "kind": np.array([KINDS.index(p.kind) for p in points], dtype=np.uint8),
    }
    for name in PARAM_COLUMNS:
        arrays[name] = np.array([getattr(p, name) for p in points], dtype=np.float64)
    arrays.update(results)
    arrays["case_hash"] = hashes
    arrays["entry_key"] = np.array(keys, dtype="<U64")

    def write_arrays(fh: IO[bytes]) -> None:
        np.savez_compressed(fh, allow_pickle=False, **arrays)

    _atomic_write(out / ARRAYS, write_arrays)
    track = _track(grid)
    manifest = {
        "schema": SCHEMA,
        "schema_version": SCHEMA_VERSION,
        "name": grid.name,
        "description": grid.description,
        "entries": n,
        "complete": n == len(grid.points()),
        "model_hash": model_hash(grid),
        "code_version": code_version(),
        "built": {
            "at": datetime.now(UTC).isoformat(timespec="seconds"),
            "with": built_with,
            "host": socket.gethostname(),
            "platform": platform.platform(),
            "python": platform.python_version(),
            "numpy": np.__version__,
            "cpus": os.cpu_count(),
            "entry_compute_s": round(compute_s, 3),
        },
        "grid": grid.model_dump(mode="json"),
        "model": model_dict(grid),
        "layout": {
            **lay.model_dump(mode="json"),
            "sensors": lay.sensors,
            "sleeper_spacing_m": track.l_sl,
            "normalisation": "position: samples at fixed wheel positions xi_m from the impact "
            "point (the defect's centre at the bottom of the wheel)",
            "sensor_x_m": "(sensor_offset - position) * sleeper_spacing_m, from the impact point",
        },
        "kinds": list(KINDS),
        "arrays": _array_descriptions(arrays),
        "precision": {
            "signature_kn": (
                "float16: relative rounding error at most 2^-11 (0.049 %) of each value"
                if lay.dtype == "float16"
                else "float32"
            ),
            "resampling": "none: each sample is the pad force at the time step the wheel is at "
            "xi_m (the step is chosen per speed so that one falls there)",
        },
        "arrays_file": ARRAYS,
        "arrays_sha256": _file_sha256(out / ARRAYS),
    }
    text = json.dumps(manifest, indent=2) + "\n"

    def write_manifest(fh: IO[bytes]) -> None:
        fh.write(text.encode())

    _atomic_write(out / MANIFEST, write_manifest)
    return (out / ARRAYS).stat().st_size + (out / MANIFEST).stat().st_size


def _array_descriptions(arrays: dict[str, np.ndarray]) -> dict[str, dict[str, Any]]:
    described: dict[str, tuple[str, str]] = {
        "signature_kn": (
            "kN",
            "pad force at each sensor (entries × sensors × samples), compression +",
        ),
        "xi_m": ("m", "wheel position of each sample from the impact point"),
        "sensor_offset": (
            "sleepers",
            "sensor sleeper relative to the impact bay's first sleeper (0) — bay k lies between "
            "sleepers k and k + 1",
        ),
        "kind": ("-", "defect kind: index into the manifest's kinds"),
        **PARAM_COLUMNS,
        **RESULT_COLUMNS,
        "case_hash": ("-", "SHA-256 of the entry's case (simulator.results.case_hash)"),
        "entry_key": ("-", "identity of the entry: case hash, layout, schema version"),
    }
    return {
        name: {
            "unit": described[name][0],
            "description": described[name][1],
            "dtype": str(a.dtype),
            "shape": list(a.shape),
        }
        for name, a in arrays.items()
    }


# --------------------------------------------------------------------------------------------
# Loading


@dataclass
class Library:
    """A loaded signature library: its manifest and arrays (``arrays[name]``)."""

    path: Path
    manifest: dict[str, Any]
    arrays: dict[str, np.ndarray]

    def __len__(self) -> int:
        return int(self.manifest["entries"])

    @property
    def model_hash(self) -> str:
        return str(self.manifest["model_hash"])

    @property
    def code_version(self) -> str:
        return str(self.manifest["code_version"])

    @property
    def name(self) -> str:
        return str(self.manifest["name"])

    @property
    def signatures(self) -> np.ndarray:
        """(entries, sensors, samples) pad forces [kN], stored precision."""
        return self.arrays["signature_kn"]

    @property
    def xi(self) -> np.ndarray:
        return self.arrays["xi_m"]

    def kinds(self) -> np.ndarray:
        """The kind of every entry as a string."""
        return np.array(self.manifest["kinds"])[self.arrays["kind"]]

    def grid(self) -> Grid:
        return Grid.model_validate(self.manifest["grid"])

    def select(self, kind: str | None = None, **values: float) -> NDArray[np.int64]:
        """Indices of the entries of ``kind`` whose parameter columns equal ``values``
        (``height_mm=1.0, speed_kmh=60``, …)."""
        mask = np.ones(len(self), dtype=bool)
        if kind is not None:
            if kind not in self.manifest["kinds"]:
                raise KeyError(f"unknown kind '{kind}' (kinds: {self.manifest['kinds']})")
            mask &= self.arrays["kind"] == self.manifest["kinds"].index(kind)
        for name, value in values.items():
            if name not in PARAM_COLUMNS:
                raise KeyError(f"unknown parameter '{name}' (parameters: {list(PARAM_COLUMNS)})")
            mask &= np.isclose(self.arrays[name], value, rtol=1e-9, atol=1e-9)
        return np.flatnonzero(mask)

    def entry(self, i: int) -> dict[str, Any]:
        """Entry ``i``: its kind, parameters and peaks (edge units) and its signature [kN]."""
        a = self.arrays
        out: dict[str, Any] = {"kind": self.manifest["kinds"][int(a["kind"][i])]}
        for name in (*PARAM_COLUMNS, *RESULT_COLUMNS):
            out[name] = float(a[name][i])
        out["case_hash"] = str(a["case_hash"][i])
        out["signature_kn"] = a["signature_kn"][i].astype(np.float32)
        return out

    def point(self, i: int) -> GridPoint:
        e = self.entry(i)
        return GridPoint(**{k: e[k] for k in ("kind", *PARAM_COLUMNS)})


def _manifest_path(path: Path) -> Path:
    return path if path.name == MANIFEST else path / MANIFEST


def read_manifest(path: str | Path) -> dict[str, Any]:
    """The manifest of the library at ``path`` (its directory or its manifest.json)."""
    mpath = _manifest_path(Path(path))
    try:
        manifest = json.loads(mpath.read_text())
    except FileNotFoundError as exc:
        raise LibraryFormatError(
            f"{mpath.parent} is not a finished library (no {MANIFEST}; an interrupted build "
            "resumes with the same `scalewatch library build` command)"
        ) from exc
    except (OSError, json.JSONDecodeError) as exc:
        raise LibraryFormatError(f"cannot read {mpath}: {exc}") from exc
    if not isinstance(manifest, dict) or manifest.get("schema") != SCHEMA:
        raise LibraryFormatError(f"{mpath} is not a {SCHEMA} manifest")
    version = manifest.get("schema_version")
    if version != SCHEMA_VERSION:
        raise LibraryFormatError(
            f"{mpath}: schema version {version}, this code reads version {SCHEMA_VERSION}"
        )
    return manifest


def check_model_hash(manifest: dict[str, Any], expected: str | None, where: str | Path) -> None:
    """Raise :class:`LibraryMismatchError` when the library's model hash is not ``expected``."""
    if expected is None or manifest["model_hash"] == expected:
        return
    raise LibraryMismatchError(
        f"library {where} ({manifest['name']}) was built for model {manifest['model_hash'][:16]}…, "
        f"but model {expected[:16]}… is expected: a library from another track or vehicle model "
        "is not mixed in; build one for this model (scalewatch library build --grid …) or "
        "configure the station with the library of its model"
    )


def load_library(path: str | Path, expected_model_hash: str | None = None) -> Library:
    """Read the library at ``path`` (directory or manifest.json) for matching.

    ``expected_model_hash``: the model hash the caller is configured for (a station's); a
    library of another model raises :class:`LibraryMismatchError`. The arrays file must match
    the manifest's checksum (a half-replaced library is refused).
    """
    mpath = _manifest_path(Path(path))
    manifest = read_manifest(mpath)
    check_model_hash(manifest, expected_model_hash, mpath.parent)
    apath = mpath.parent / manifest["arrays_file"]
    try:
        blob = apath.read_bytes()
    except OSError as exc:
        raise LibraryFormatError(f"cannot read {apath}: {exc}") from exc
    if hashlib.sha256(blob).hexdigest() != manifest["arrays_sha256"]:
        raise LibraryFormatError(f"{apath} does not match its manifest (checksum differs)")
    import io

    with np.load(io.BytesIO(blob), allow_pickle=False) as data:
        arrays = {name: data[name] for name in data.files}
    missing = set(manifest["arrays"]) - set(arrays)
    if missing:
        raise LibraryFormatError(f"{apath} lacks arrays {sorted(missing)}")
    return Library(path=mpath.parent, manifest=manifest, arrays=arrays)


def default_library_path() -> Path:
    """The shipped default library (package data)."""
    return DEFAULT_LIBRARY


def load_default_library(expected_model_hash: str | None = None) -> Library:
    """The shipped default library, refused if its model hash is not the expected one."""
    if not (DEFAULT_LIBRARY / MANIFEST).exists():
        raise LibraryFormatError(
            f"the default library is not installed at {DEFAULT_LIBRARY}; build it with "
            f"`scalewatch library build --grid default --out {DEFAULT_LIBRARY}`"
        )
    return load_library(DEFAULT_LIBRARY, expected_model_hash)


def find_library(model_hash_: str, directories: Iterable[str | Path]) -> Path:
    """The first library among ``directories`` (each a library, or a folder of libraries)
    whose model hash is ``model_hash_``; several libraries, one per station or track class,
    can coexist side by side."""
    seen: list[str] = []
    for d in directories:
        d = Path(d)
        candidates = (
            [d] if (d / MANIFEST).exists() else sorted(p.parent for p in d.glob(f"*/{MANIFEST}"))
        )
        for cand in candidates:
            try:
                manifest = read_manifest(cand)
            except LibraryFormatError:
                continue
            if manifest["model_hash"] == model_hash_:
                return cand
            seen.append(f"{cand} ({manifest['model_hash'][:12]}…)")
    raise LibraryMismatchError(
        f"no library for model {model_hash_[:16]}…; found: {', '.join(seen) or 'none'}"
    )
