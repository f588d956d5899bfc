"""Scenarios of the virtual wayside station: a train and a station, as a reviewable file.

A scenario (YAML or JSON, docs/station.md) describes the train (its vehicles, their wheels and
defects, its speed) and the station (instrumented sleepers, sample rate, sensor effects, track
conditions). It is either explicit (``train.vehicles``) or a generator (``generator``: "N wagons,
heights uniform in [a, b], …, seed") that :func:`expand` turns into an explicit train.

Shipped scenarios live in ``simulator/scenarios/*.yaml``; :func:`shipped` lists them and
:func:`load_scenario` takes a shipped name or a path. Units are in the field names (edge
records, DESIGN.md). Unknown fields are errors that name the field.
"""

from __future__ import annotations

import json
import math
from datetime import UTC, datetime
from importlib import resources
from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

VehicleType = Literal["freight", "passenger", "locomotive"]
Orientation = Literal["a_end_leading", "b_end_leading"]
Side = Literal["left", "right"]
RailChoice = Literal["left", "right", "both"]


class ScenarioError(ValueError):
    """A scenario that cannot be read or is invalid; the message names the field."""


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


# --- vehicle types ---------------------------------------------------------------------------


class VehicleKind(_Model):
    """Geometry and default loads of one vehicle type (docs/station.md cites the sources)."""

    length_m: float = Field(gt=0, description="length over couplers [m]")
    bogie_centres_m: float = Field(gt=0, description="distance between the bogie centres [m]")
    axles_per_bogie: int = Field(ge=2, le=3)
    axle_spacing_m: float = Field(gt=0, description="distance between axles of a bogie [m]")
    wheel_radius_m: float = Field(gt=0, description="nominal wheel radius, new [m]")
    wheel_load_kn: float = Field(gt=0, description="default static wheel load [kN]")
    empty_wheel_load_kn: float = Field(gt=0, description="static wheel load when empty [kN]")
    loaded_wheel_load_kn: float = Field(gt=0, description="static wheel load when loaded [kN]")

    @property
    def n_axles(self) -> int:
        return 2 * self.axles_per_bogie

    def axle_positions(self) -> list[float]:
        """Distance of every axle (1…n from the A end) behind the A end's coupler face [m]."""
        out: list[float] = []
        for bogie in (-1.0, 1.0):
            centre = 0.5 * self.length_m + 0.5 * bogie * self.bogie_centres_m
            k = self.axles_per_bogie
            out.extend(centre + (j - 0.5 * (k - 1)) * self.axle_spacing_m for j in range(k))
        return out


VEHICLE_TYPES: dict[str, VehicleKind] = {
    # 4-axle gondola 12-132 (13 920 mm over couplers, base 8650 mm, tare 24 t, 23.5 t per axle)
    # on 18-100 bogies (wheelbase 1850 mm); wheel 957 mm new (GOST 10791) -> R = 0.4785 m
    "freight": VehicleKind(
        length_m=13.92,
        bogie_centres_m=8.65,
        axles_per_bogie=2,
        axle_spacing_m=1.85,
        wheel_radius_m=0.4785,
        wheel_load_kn=115.0,
        empty_wheel_load_kn=29.4,
        loaded_wheel_load_kn=115.0,
    ),
    # passenger coach of the 1520 mm network: 24.537 m over couplers, bogie centres 17.0 m,
    # KVZ-TsNII bogie wheelbase 2.4 m, tare 46-51 t plus passengers (~54 t / 8 wheels)
    "passenger": VehicleKind(
        length_m=24.537,
        bogie_centres_m=17.0,
        axles_per_bogie=2,
        axle_spacing_m=2.4,
        wheel_radius_m=0.4785,
        wheel_load_kn=66.0,
        empty_wheel_load_kn=58.0,
        loaded_wheel_load_kn=70.0,
    ),
    # M62-type Co'Co' diesel locomotive: 17.55 m, bogie wheelbase 4.2 m (axles 2.1 m apart),
    # wheels 1050 mm, axle load 19.3 t; bogie centres 8.6 m (our estimate)
    "locomotive": VehicleKind(
        length_m=17.55,
        bogie_centres_m=8.6,
        axles_per_bogie=3,
        axle_spacing_m=2.1,
        wheel_radius_m=0.525,
        wheel_load_kn=94.7,
        empty_wheel_load_kn=94.7,
        loaded_wheel_load_kn=94.7,
    ),
}


# --- wheels and vehicles ---------------------------------------------------------------------


class DefectSpec(_Model):
    """A defect on one wheel of a vehicle (vehicle frame: axle from the A end, side)."""

    axle: int = Field(ge=1, description="axle, 1…n from the vehicle's A end")
    side: Side = Field(description="wheel side, looking towards the A end")
    type: Literal["scale", "flat"] = Field(description="scale or flat")
    height_mm: float | None = Field(
        None, gt=0, le=5, description="scale height h_max [mm] (scales only)"
    )
    length_mm: float = Field(gt=0, le=300, description="defect length along the tread [mm]")
    angle_deg: float | None = Field(
        None,
        ge=0,
        lt=360,
        description="angle in the rolling direction from the tread point in contact at the "
        "first sample to the defect centre; None: drawn from the seed",
    )
    shape: Literal["fresh", "worn"] = Field("worn", description="flat shape (flats only)")

    @model_validator(mode="after")
    def _height_for_scales(self) -> DefectSpec:
        if self.type == "scale" and self.height_mm is None:
            raise ValueError("a scale needs height_mm")
        if self.type == "flat" and self.height_mm is not None:
            raise ValueError("a flat has no height_mm (its depth follows from length_mm)")
        return self


class VehicleSpec(_Model):
    """One vehicle (or ``count`` identical ones) of the consist."""

    type: VehicleType = Field(description="freight, passenger or locomotive")
    count: int = Field(1, ge=1, le=200, description="number of identical vehicles in a row")
    vehicle_id: str | None = Field(None, min_length=1, description="id (count 1 only)")
    orientation: Orientation = Field("a_end_leading", description="which end leads")
    load: Literal["default", "empty", "loaded"] = Field("default", description="load state")
    wheel_load_kn: float | None = Field(
        None, gt=15, le=200, description="static wheel load [kN]; overrides load"
    )
    left_right_load_ratio: float = Field(
        1.0, gt=0.5, lt=2, description="left/right wheel load ratio (an off-centre load)"
    )
    wheel_radius_m: float | None = Field(
        None, ge=0.40, le=0.55, description="wheel radius [m] (new 0.479, worn 0.435 for wagons)"
    )
    defects: tuple[DefectSpec, ...] = Field((), description="defective wheels; others healthy")

    @model_validator(mode="after")
    def _check(self) -> VehicleSpec:
        kind = VEHICLE_TYPES[self.type]
        for i, d in enumerate(self.defects):
            if d.axle > kind.n_axles:
                raise ValueError(
                    f"defects[{i}].axle: a {self.type} vehicle has {kind.n_axles} axles"
                )
        seen = {(d.axle, d.side) for d in self.defects}
        if len(seen) != len(self.defects):
            raise ValueError("defects: one defect per wheel (axle, side)")
        if self.vehicle_id is not None and self.count != 1:
            raise ValueError("vehicle_id needs count 1")
        return self

    def wheel_load_n(self) -> float:
        kind = VEHICLE_TYPES[self.type]
        if self.wheel_load_kn is not None:
            return self.wheel_load_kn * 1e3
        return (
            1e3
            * {
                "default": kind.wheel_load_kn,
                "empty": kind.empty_wheel_load_kn,
                "loaded": kind.loaded_wheel_load_kn,
            }[self.load]
        )


class TrainSpec(_Model):
    """An explicit train: its vehicles in the order they pass the station."""

    train_id: str | None = Field(None, min_length=1)
    vehicles: tuple[VehicleSpec, ...] = Field(min_length=1)


class Range(_Model):
    """A uniform draw in [low, high]."""

    low: float
    high: float

    @model_validator(mode="before")
    @classmethod
    def _pair(cls, value: Any) -> Any:
        if isinstance(value, list | tuple) and len(value) == 2:
            return {"low": value[0], "high": value[1]}
        if isinstance(value, int | float):
            return {"low": value, "high": value}
        return value

    @model_validator(mode="after")
    def _ordered(self) -> Range:
        if self.high < self.low:
            raise ValueError("high must not be below low")
        return self

    def draw(self, rng: np.random.Generator) -> float:
        return float(rng.uniform(self.low, self.high)) if self.high > self.low else self.low


class GeneratorSpec(_Model):
    """A test-set generator: N wagons with drawn loads, radii and defects, from a seed."""

    seed: int = Field(0, description="seed of every draw of the generator")
    locomotives: int = Field(1, ge=0, le=4)
    wagons: int = Field(ge=1, le=150)
    wagon_type: Literal["freight", "passenger"] = "freight"
    wheel_load_kn: Range = Field(default_factory=lambda: Range(low=29.4, high=115.0))
    wheel_radius_m: Range = Field(default_factory=lambda: Range(low=0.435, high=0.479))
    orientation: Literal["random", "a_end_leading", "b_end_leading"] = "random"
    defect_fraction: float = Field(0.1, ge=0, le=1, description="fraction of defective wheels")
    flat_fraction: float = Field(0.2, ge=0, le=1, description="of the defects, flats")
    scale_height_mm: Range = Field(default_factory=lambda: Range(low=0.3, high=2.0))
    scale_length_mm: Range = Field(default_factory=lambda: Range(low=30.0, high=100.0))
    flat_length_mm: Range = Field(default_factory=lambda: Range(low=20.0, high=60.0))

    def train(self) -> TrainSpec:
        rng = np.random.default_rng(self.seed)
        vehicles: list[VehicleSpec] = [
            VehicleSpec(type="locomotive", vehicle_id=f"LOC{i + 1}")
            for i in range(self.locomotives)
        ]
        n_axles = VEHICLE_TYPES[self.wagon_type].n_axles
        for i in range(self.wagons):
            orientation: Orientation
            if self.orientation == "random":
                orientation = "a_end_leading" if rng.random() < 0.5 else "b_end_leading"
            else:
                orientation = self.orientation
            defects = []
            for axle in range(1, n_axles + 1):
                for side in ("left", "right"):
                    if rng.random() >= self.defect_fraction:
                        continue
                    if rng.random() < self.flat_fraction:
                        d = DefectSpec(
                            axle=axle,
                            side=side,
                            type="flat",
                            length_mm=self.flat_length_mm.draw(rng),
                            angle_deg=float(rng.uniform(0, 360)) % 360,
                        )
                    else:
                        d = DefectSpec(
                            axle=axle,
                            side=side,
                            type="scale",
                            height_mm=self.scale_height_mm.draw(rng),
                            length_mm=self.scale_length_mm.draw(rng),
                            angle_deg=float(rng.uniform(0, 360)) % 360,
                        )
                    defects.append(d)
            vehicles.append(
                VehicleSpec(
                    type=self.wagon_type,
                    vehicle_id=f"W{i + 1:03d}",
                    orientation=orientation,
                    wheel_load_kn=self.wheel_load_kn.draw(rng),
                    wheel_radius_m=self.wheel_radius_m.draw(rng),
                    defects=tuple(defects),
                )
            )
        return TrainSpec(vehicles=tuple(vehicles))


class SpeedSpec(_Model):
    """Speed profile: ``speed_kmh`` at the first sample, then a constant acceleration."""

    speed_kmh: float = Field(60.0, gt=1, le=200, description="speed at the first sample [km/h]")
    acceleration_m_s2: float = Field(
        0.0, ge=-1.5, le=1.5, description="constant acceleration (braking < 0) [m/s²]"
    )


# --- station ---------------------------------------------------------------------------------


class ChannelRef(_Model):
    sleeper: int = Field(ge=1, description="station sleeper number")
    rail: Literal["left", "right"]


class DeadChannel(ChannelRef):
    mode: Literal["flat", "absent"] = Field(
        "flat",
        description="'flat': the channel records only its offset and noise; 'absent': "
        "left out of the pass, as the profile asks of a failed sensor",
    )


class SaturatedChannel(ChannelRef):
    limit_kn: float = Field(gt=0, description="the channel clips at this load [kN]")


class SensorSpec(_Model):
    """Sensor effects: white noise, per-channel gain error, offset and its drift."""

    noise_kn: float = Field(0.2, ge=0, description="standard deviation of white noise [kN]")
    gain_error: float = Field(
        0.01, ge=0, le=0.5, description="standard deviation of the per-channel gain error [-]"
    )
    offset_kn: float = Field(0.3, ge=0, description="standard deviation of the offset [kN]")
    drift_kn_per_s: float = Field(
        0.1, ge=0, description="standard deviation of the offset's drift rate [kN/s]"
    )
    dead: tuple[DeadChannel, ...] = ()
    saturated: tuple[SaturatedChannel, ...] = ()


class RoughnessSpec(_Model):
    level: Literal["low", "high"] = Field("low", description="German track spectrum level")
    seed: int | None = Field(None, description="seed; None: from the scenario seed")
    wavelength_min_m: float = Field(0.05, gt=0)
    wavelength_max_m: float = Field(20.0, gt=0)


class VoidedSleeper(_Model):
    sleeper: int = Field(description="station sleeper number (may lie just outside the zone)")
    rail: RailChoice = "both"
    ballast_factor: float = Field(0.01, gt=0, le=1, description="factor on k_s34 and c_s34")


class DippedWeldSpec(_Model):
    position_m: float = Field(description="station track position of the dip's centre [m]")
    rail: RailChoice = "both"
    depth_mm: float = Field(0.5, gt=0, le=5)
    length_m: float = Field(0.4, gt=0, le=2)


class TrackSpec(_Model):
    roughness: RoughnessSpec | None = None
    voided_sleepers: tuple[VoidedSleeper, ...] = ()
    dipped_welds: tuple[DippedWeldSpec, ...] = ()


class StationSpec(_Model):
    """The instrumented zone: K sleepers on both rails, sampling, sensors, track conditions."""

    station_id: str = Field("LT-SIM-001", min_length=1)
    sleepers: int = Field(10, ge=2, le=40, description="instrumented sleepers K")
    sleeper_spacing_m: float = Field(0.5435, gt=0.4, lt=1.0, description="sleeper spacing [m]")
    sample_rate_hz: float = Field(10_000.0, ge=1000, le=100_000)
    direction: Literal["increasing", "decreasing"] = "increasing"
    start_time: datetime = Field(
        default_factory=lambda: datetime(2025, 3, 1, 12, 0, tzinfo=UTC),
        description="UTC time of the first sample",
    )
    lead_in_bays: float = Field(
        10.0, ge=2, le=60, description="bays between the first axle and the zone at the start"
    )
    sensors: SensorSpec = Field(default_factory=SensorSpec)
    track: TrackSpec = Field(default_factory=TrackSpec)

    @model_validator(mode="after")
    def _channels(self) -> StationSpec:
        for group, items in (("dead", self.sensors.dead), ("saturated", self.sensors.saturated)):
            for i, ch in enumerate(items):
                if ch.sleeper > self.sleepers:
                    raise ValueError(
                        f"sensors.{group}[{i}].sleeper: the station has sleepers 1…{self.sleepers}"
                    )
        for i, v in enumerate(self.track.voided_sleepers):
            if not -3 <= v.sleeper <= self.sleepers + 3:
                raise ValueError(
                    f"track.voided_sleepers[{i}].sleeper: within 3 sleepers of the zone "
                    f"(-3…{self.sleepers + 3})"
                )
        if self.start_time.tzinfo is None:
            raise ValueError("start_time needs a time zone (e.g. Z)")
        return self

    @property
    def zone_length_m(self) -> float:
        return (self.sleepers - 1) * self.sleeper_spacing_m


class NumericsSpec(_Model):
    """How the station runs the simulator (docs/station.md: the defaults' accuracy)."""

    dt_s: float = Field(2e-5, gt=0, le=1e-4, description="time step [s]")
    contact_elements: int = Field(100, ge=10, le=2000, description="contact elements")
    element_length_max_mm: float = Field(1.0, gt=0, description="largest contact element [mm]")
    round_tread_merge: int = Field(
        6,
        ge=1,
        le=20,
        description="contact elements integrated as one where the wheel is round under the whole "
        "line and the rail smooth (docs/model.md §8; 1: never)",
    )
    margin_bays: float = Field(
        3.0, ge=1, le=20, description="bays of dynamic run before and after the zone"
    )
    couple_gap_m: float = Field(
        5.5,
        ge=0,
        le=30,
        description="bogies whose nearest axles are closer than this run coupled in one case",
    )
    workers: int | None = Field(None, ge=1, le=64, description="processes; None: CPU count")


class Scenario(_Model):
    """A train over a station (docs/station.md)."""

    name: str = Field("scenario", min_length=1)
    description: str = ""
    seed: int = Field(0, description="seed of the sensor noise and of drawn defect angles")
    speed: SpeedSpec = Field(default_factory=SpeedSpec)
    station: StationSpec = Field(default_factory=StationSpec)
    train: TrainSpec | None = None
    generator: GeneratorSpec | None = None
    numerics: NumericsSpec = Field(default_factory=NumericsSpec)

    @model_validator(mode="after")
    def _one_train(self) -> Scenario:
        if (self.train is None) == (self.generator is None):
            raise ValueError("give exactly one of train and generator")
        return self

    def expanded_train(self) -> TrainSpec:
        """The explicit train (the generator's draws for a generator scenario)."""
        if self.train is not None:
            return self.train
        assert self.generator is not None
        return self.generator.train()


# --- files -----------------------------------------------------------------------------------


def _error_message(exc: ValidationError) -> str:
    err = exc.errors()[0]
    where = ".".join(str(x) for x in err["loc"]) or "scenario"
    msg = str(err["msg"]).removeprefix("Value error, ")
    return f"invalid field '{where}': {msg}"


def parse_scenario(data: Any, source: str = "scenario") -> Scenario:
    """Validate a scenario mapping; :class:`ScenarioError` names the first bad field."""
    if not isinstance(data, dict):
        raise ScenarioError(f"{source}: a scenario is a mapping of fields")
    try:
        return Scenario.model_validate(data)
    except ValidationError as exc:
        raise ScenarioError(f"{source}: {_error_message(exc)}") from exc


def _scenario_dir() -> Any:
    return resources.files("simulator").joinpath("scenarios")


def shipped() -> dict[str, str]:
    """Shipped scenario names and their one-line descriptions."""
    out = {}
    for entry in sorted(_scenario_dir().iterdir(), key=lambda p: p.name):
        if entry.name.endswith((".yaml", ".yml", ".json")):
            data = yaml.safe_load(entry.read_text()) or {}
            lines = str(data.get("description", "")).strip().splitlines()
            out[entry.name.rsplit(".", 1)[0]] = lines[0] if lines else ""
    return out


def load_scenario(name_or_path: str | Path, *, seed: int | None = None) -> Scenario:
    """A shipped scenario by name, or a YAML/JSON file; ``seed`` overrides its seed(s)."""
    text: str | None = None
    source = str(name_or_path)
    path = Path(name_or_path)
    if path.suffix in (".yaml", ".yml", ".json") or path.exists():
        try:
            text = path.read_text()
        except OSError as exc:
            raise ScenarioError(f"cannot read {path}: {exc.strerror}") from exc
        is_json = path.suffix == ".json"
    else:
        for suffix in (".yaml", ".yml", ".json"):
            entry = _scenario_dir().joinpath(f"{name_or_path}{suffix}")
            if entry.is_file():
                text, is_json = entry.read_text(), suffix == ".json"
                break
        if text is None:
            names = ", ".join(shipped())
            raise ScenarioError(f"no scenario '{name_or_path}' (shipped: {names}; or give a path)")
    try:
        data = json.loads(text) if is_json else yaml.safe_load(text)
    except (json.JSONDecodeError, yaml.YAMLError) as exc:
        raise ScenarioError(
            f"{source} is not valid {'JSON' if is_json else 'YAML'}: {exc}"
        ) from exc
    if seed is not None and isinstance(data, dict):
        data = {**data, "seed": seed}
        if isinstance(data.get("generator"), dict):
            data["generator"] = {**data["generator"], "seed": seed}
    return parse_scenario(data, source)


def flat_depth_m(length_m: float, radius_m: float, shape: str) -> float:
    """Depth of a flat: worn L²/(16R) (Newton & Clark 1979), fresh R(1 − cos β), sin β = L/2R."""
    if shape == "worn":
        return length_m**2 / (16 * radius_m)
    return radius_m * (1 - math.cos(math.asin(length_m / (2 * radius_m))))
