"""The records of a recorded pass: metadata, station layout and calibration, ground truth.

These pydantic models are the schemas of the ``/pass``, ``/station``, ``/truth`` and
``/detector/...`` messages of the MCAP profile and of the same parts of the JSON form
(docs/recording-format.md). They are edge records, so units are in the field names
(``sleeper_spacing_m``, ``height_mm``); they are frozen and reject unknown fields, so that a
vendor's typo is an error that names the field rather than a silently ignored value.

Vocabulary (DESIGN.md): track ``rail`` ``left``/``right`` looking towards increasing track
position; pass ``direction`` ``increasing``/``decreasing``; wheel ``side`` ``left``/``right``
looking towards the vehicle's A end, axles numbered 1…n from the A end.
"""

from __future__ import annotations

from datetime import UTC, datetime
from itertools import pairwise
from typing import Annotated, Any, Literal

from pydantic import (
    AwareDatetime,
    BaseModel,
    ConfigDict,
    Field,
    PlainSerializer,
    SerializerFunctionWrapHandler,
    WithJsonSchema,
    field_validator,
    model_serializer,
    model_validator,
)

Rail = Literal["left", "right"]
"""Rail of the track, looking towards increasing track position."""
Side = Literal["left", "right"]
"""Side of a wheel in the vehicle's frame, looking towards the vehicle's A end."""
Direction = Literal["increasing", "decreasing"]
"""Direction of travel of the train along the track position."""
VehicleType = Literal["passenger", "freight", "locomotive", "unknown"]
"""Kind of vehicle (an unknown type takes the strictest limit)."""
Orientation = Literal["a_end_leading", "b_end_leading", "unknown"]
"""Which end of a vehicle leads in the direction of travel."""
TruthDefect = Literal["healthy", "scale", "flat"]
"""Defect types a synthetic wheel can carry (``unclassified`` is a detector verdict only)."""

RAILS: tuple[Rail, ...] = ("left", "right")

NanosecondsInt = Annotated[
    int,
    Field(ge=0, lt=2**64),
    PlainSerializer(str, return_type=str, when_used="json"),
    WithJsonSchema(
        {
            "type": "string",
            "pattern": "^[0-9]{1,20}$",
            "description": "nanoseconds since the Unix epoch (UTC), as a decimal string",
        },
        mode="validation",
    ),
]
"""Nanoseconds since the Unix epoch; a decimal string in JSON (beyond JavaScript's 2**53)."""


class _Record(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)


MAX_AXLES_PER_VEHICLE = 64
"""Most axles one vehicle of the consist may have (and ``wheelsets`` entries it may list)."""
WHEEL_RADIUS_RANGE_M = (0.2, 0.7)
"""Wheel radii a register entry may give [m] (worn freight 0.42, new locomotive 0.625)."""
MAX_AXLE_LOAD_KN = 500.0
"""Largest nominal axle load a register entry may give [kN] (heavy haul: 40 t ≈ 392 kN)."""


class Wheelset(_Record):
    """One axle of a vehicle as the vehicle register gives it (profile version 2).

    Both wheels of an axle share the radius: they are turned together (the diameter
    difference of a wheelset is held to a fraction of a millimetre).
    """

    axle: int = Field(
        ge=1, le=MAX_AXLES_PER_VEHICLE, description="axle number, 1…n from the vehicle's A end"
    )
    wheel_radius_m: float | None = Field(
        None,
        ge=WHEEL_RADIUS_RANGE_M[0],
        le=WHEEL_RADIUS_RANGE_M[1],
        description="rolling radius of the axle's wheels [m], from the vehicle register",
    )
    nominal_load_kn: float | None = Field(
        None, gt=0, le=MAX_AXLE_LOAD_KN, description="nominal axle load (both wheels) [kN]"
    )


REGISTER_FIELDS = ("nominal_load_kn", "wheel_radius_m", "wheelsets")
"""The fields of :class:`Vehicle` that profile version 2 adds (register data)."""


class Vehicle(_Record):
    """One vehicle of the consist, in the order the vehicles pass the station.

    ``nominal_load_kn``, ``wheel_radius_m`` and ``wheelsets`` (profile version 2) come from
    the vehicle register: the analysis uses the radius for the wheel's revolution and the
    matching, and checks the weighed load against the nominal one (docs/recording-format.md).
    """

    vehicle_id: str | None = Field(
        None, min_length=1, description="vehicle id: AEI tag, UIC number or the operator's id"
    )
    vehicle_type: VehicleType = Field("unknown", description="kind of vehicle")
    orientation: Orientation = Field(
        "unknown", description="which end of the vehicle leads in the direction of travel"
    )
    axles: int | None = Field(
        None, ge=1, le=MAX_AXLES_PER_VEHICLE, description="number of axles, when known"
    )
    nominal_load_kn: float | None = Field(
        None,
        gt=0,
        le=MAX_AXLES_PER_VEHICLE * MAX_AXLE_LOAD_KN,
        description="nominal total load of the vehicle (its weight) [kN], from the register",
    )
    wheel_radius_m: float | None = Field(
        None,
        ge=WHEEL_RADIUS_RANGE_M[0],
        le=WHEEL_RADIUS_RANGE_M[1],
        description="rolling radius of all its wheels [m] (a wheelset's own radius wins)",
    )
    wheelsets: tuple[Wheelset, ...] | None = Field(
        None,
        max_length=MAX_AXLES_PER_VEHICLE,
        description="register data of single axles, at most one entry per axle",
    )

    @model_serializer(mode="wrap")
    def _register_only_when_given(self, handler: SerializerFunctionWrapHandler) -> Any:
        """Register fields that are not given are left out (not written as null), so that a
        pass without register data is a version-1 record any version-1 reader takes."""
        data = handler(self)
        if isinstance(data, dict):
            for name in REGISTER_FIELDS:
                if data.get(name) is None:
                    data.pop(name, None)
        return data

    @model_validator(mode="after")
    def _wheelsets(self) -> Vehicle:
        seen: set[int] = set()
        for i, entry in enumerate(self.wheelsets or ()):
            if entry.axle in seen:
                raise ValueError(f"wheelsets[{i}]: axle {entry.axle} appears twice")
            if self.axles is not None and entry.axle > self.axles:
                raise ValueError(
                    f"wheelsets[{i}]: axle {entry.axle} of a vehicle with {self.axles} axles"
                )
            seen.add(entry.axle)
        return self

    def wheelset(self, axle: int) -> Wheelset | None:
        """The register entry of one axle (from the A end), or None."""
        for entry in self.wheelsets or ():
            if entry.axle == axle:
                return entry
        return None

    def radius_of(self, axle: int) -> float | None:
        """The recorded wheel radius of one axle [m]: its wheelset's, else the vehicle's."""
        entry = self.wheelset(axle)
        if entry is not None and entry.wheel_radius_m is not None:
            return entry.wheel_radius_m
        return self.wheel_radius_m


MAX_VEHICLES = 1000
"""Most vehicles a consist may list (a 2.5 km freight train has about 170)."""


class PassMetadata(_Record):
    """What the station knows about the pass (topic ``/pass``)."""

    station_id: str = Field(min_length=1, description="id of the wayside station")
    direction: Direction = Field(description="direction of travel along the track position")
    start_time: AwareDatetime = Field(
        description="UTC time of the first sample (RFC 3339, e.g. 2025-03-01T12:00:00.25Z)"
    )
    train_id: str | None = Field(None, min_length=1, description="train id, when known")
    consist: tuple[Vehicle, ...] | None = Field(
        None,
        max_length=MAX_VEHICLES,
        description="vehicles in the order they pass the station, when known",
    )

    @field_validator("start_time")
    @classmethod
    def _to_utc(cls, value: datetime) -> datetime:
        return value.astimezone(UTC)

    @property
    def register_field(self) -> str | None:
        """The first field of profile version 2 (register data) given, e.g.
        ``consist[0].wheel_radius_m``; None when there is none."""
        for i, vehicle in enumerate(self.consist or ()):
            for name in REGISTER_FIELDS:
                if getattr(vehicle, name) is not None:
                    return f"consist[{i}].{name}"
        return None

    @property
    def profile_version(self) -> int:
        """The lowest profile version that holds this metadata: 2 with register data, else 1."""
        return 1 if self.register_field is None else 2


class ChannelCalibration(_Record):
    """Calibration of one sensor: load [channel unit] = gain × stored sample + offset."""

    sleeper: int = Field(ge=1, description="sleeper number of the sensor")
    rail: Rail = Field(description="rail of the sensor")
    gain: float = Field(1.0, description="gain from stored sample to the channel unit")
    offset: float = Field(0.0, description="offset, in the channel unit")

    @field_validator("gain")
    @classmethod
    def _nonzero(cls, value: float) -> float:
        if value == 0:
            raise ValueError("gain must not be zero")
        return value


class StationLayout(_Record):
    """Station layout and calibration (topic ``/station``)."""

    sleeper_spacing_m: float = Field(gt=0, le=5, description="nominal sleeper spacing [m]")
    sleepers: tuple[int, ...] = Field(
        min_length=1, description="numbers of the instrumented sleepers, increasing"
    )
    calibration: tuple[ChannelCalibration, ...] = Field(
        min_length=1, description="one entry per sensor recorded in this pass"
    )

    @field_validator("sleepers")
    @classmethod
    def _increasing(cls, value: tuple[int, ...]) -> tuple[int, ...]:
        if any(s < 1 for s in value):
            raise ValueError("sleeper numbers start at 1")
        if any(b <= a for a, b in pairwise(value)):
            raise ValueError("sleeper numbers must be strictly increasing")
        return value

    @field_validator("calibration")
    @classmethod
    def _unique(cls, value: tuple[ChannelCalibration, ...]) -> tuple[ChannelCalibration, ...]:
        seen: set[tuple[int, str]] = set()
        for entry in value:
            key = (entry.sleeper, entry.rail)
            if key in seen:
                raise ValueError(f"sleeper {entry.sleeper} {entry.rail} is calibrated twice")
            seen.add(key)
        return value

    def calibration_of(self, sleeper: int, rail: str) -> ChannelCalibration | None:
        """The calibration entry of one sensor, or None."""
        for entry in self.calibration:
            if entry.sleeper == sleeper and entry.rail == rail:
                return entry
        return None


class WheelTruth(_Record):
    """What a synthetic wheel really carries."""

    vehicle: int = Field(ge=1, description="vehicle, 1 = the first to pass the station")
    axle: int = Field(ge=1, description="axle of the vehicle, 1…n from its A end")
    side: Side = Field(description="wheel side, looking towards the vehicle's A end")
    defect_type: TruthDefect = Field(description="healthy, scale or flat")
    height_mm: float = Field(0.0, ge=0, le=50, description="defect height [mm]")
    length_mm: float = Field(0.0, ge=0, le=1000, description="defect length along the tread [mm]")
    angular_position_deg: float = Field(
        0.0,
        ge=0,
        lt=360,
        description=(
            "angle [deg] in the rolling direction from the tread point in contact with the rail "
            "at the first sample to the defect centre"
        ),
    )

    @model_validator(mode="after")
    def _defect_size(self) -> WheelTruth:
        if self.defect_type == "healthy" and (self.height_mm or self.length_mm):
            raise ValueError("a healthy wheel has height_mm = length_mm = 0")
        if self.defect_type != "healthy" and not (self.height_mm > 0 and self.length_mm > 0):
            raise ValueError(f"a {self.defect_type} needs height_mm > 0 and length_mm > 0")
        return self


class GroundTruth(_Record):
    """Ground truth of a synthetic pass (topic ``/truth``): every wheel that was simulated."""

    wheels: tuple[WheelTruth, ...] = Field(description="one entry per wheel")
    speed_kmh: float | None = Field(None, gt=0, description="simulated train speed [km/h]")

    @field_validator("wheels")
    @classmethod
    def _unique(cls, value: tuple[WheelTruth, ...]) -> tuple[WheelTruth, ...]:
        seen: set[tuple[int, int, str]] = set()
        for wheel in value:
            key = (wheel.vehicle, wheel.axle, wheel.side)
            if key in seen:
                raise ValueError(f"vehicle {key[0]} axle {key[1]} {key[2]} appears twice")
            seen.add(key)
        return value


class DetectorMessage(_Record):
    """One result written back by an analysis tool (topic ``/detector/...``, low rate)."""

    topic: str = Field(
        pattern=r"^/detector/[A-Za-z0-9_.\-]+(/[A-Za-z0-9_.\-]+)*$",
        max_length=200,
        description="topic under /detector/",
    )
    log_time_ns: NanosecondsInt = Field(description="time the result refers to")
    data: dict[str, Any] = Field(description="the result, a JSON object")


class Sensor(_Record):
    """One pad-load sensor: a channel of the pass."""

    sleeper: int = Field(ge=1, description="sleeper number")
    rail: Rail = Field(description="rail, looking towards increasing track position")
    unit: str = Field("kN", description="unit of the calibrated load (N, kN, MN, lbf)")
    position_m: float = Field(description="track position of the sensor [m]")

    @property
    def topic(self) -> str:
        """The MCAP topic of this sensor's samples, ``/pad_load/<sleeper>/<rail>``."""
        return f"/pad_load/{self.sleeper}/{self.rail}"
