"""The signature library's grid: the grid file, its points, and the case of each point.

The library's errors (:class:`LibraryError` and its kinds), the grid (:class:`Grid`, read from a
reviewable YAML file by :func:`load_grid`: the model, the axes it varies, the signature layout)
and its points (:class:`GridPoint`); the case of one point (:func:`build_case`) with its run's
window (:func:`window`), and the grid's model and its hash (:func:`model_dict`,
:func:`model_hash`). Part of :mod:`simulator.library` (docs/library.md), which re-exports these
names.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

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
from simulator.results import canonical_case_json

KINDS = ("healthy", "scale", "flat")
"""Defect kinds, in the order of their codes in the ``kind`` array (0, 1, 2)."""

GRIDS_DIR = Path(__file__).resolve().parent / "grids"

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
