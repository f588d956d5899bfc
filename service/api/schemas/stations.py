"""``/api/v1/stations``: a station's own health, and the health of the station in one pass."""

from __future__ import annotations

from datetime import datetime
from typing import Any, Literal

from pydantic import BaseModel, Field

from service.api.schemas.common import Side, StationHealthWord, T, examples

ChannelState = Literal["ok", "inverted", "dead", "saturated", "low_response", "drifting", "noisy"]
"""``ok``, or the channel's worst flag as the detector names it (``saturated``: clipped)."""

_CHANNEL: dict[str, Any] = {
    "sleeper": 4,
    "rail": "left",
    "state": "dead",
    "flags": ["dead"],
    "used": False,
    "working": False,
    "noise_n": 199.7,
    "offset_n": 0.0,
    "drift_n_per_s": 0.0,
    "relative_response": -0.0,
    "saturated_fraction": 0.0,
    "message": "no response to the train (relative response -0.000)",
}
_PASS: dict[str, Any] = {
    "analysed": True,
    "error": None,
    "flags": [],
    "notes": [],
    "quiet_before_m": 5.52,
    "quiet_after_m": 5.53,
    "covered_m": {"left": 5.43, "right": 5.43},
    "wheels_not_covered": 0,
    "noise_floor_n": {"left": 212.5, "right": 184.3},
    "channels": 20,
    "working_channels": 19,
}


class ChannelStateOut(BaseModel):
    """One pad-load channel in one pass, as the detector found it (docs/detector.md, "Station
    health")."""

    model_config = examples(_CHANNEL)
    sleeper: int
    rail: Side
    state: ChannelState
    flags: list[str] = Field(description="every flag the detector set (empty: ok)")
    used: bool = Field(description="its samples went into the analysis (not dead or inverted)")
    working: bool = Field(
        description="used, and neither noisy nor low in response: it judged impacts"
    )
    noise_n: float | None = Field(description="noise floor: σ of its white noise [N]")
    offset_n: float | None = Field(description="fitted offset at the pass start [N]")
    drift_n_per_s: float | None = Field(description="fitted drift of the offset [N/s]")
    relative_response: float | None = Field(description="response relative to the median channel")
    saturated_fraction: float | None = Field(description="fraction of samples clipped")
    message: str | None = Field(description="what was found, for people")


class PassQuality(BaseModel):
    """The pass's quality as the detector saw it."""

    model_config = examples(_PASS)
    analysed: bool = Field(description="false: the pass could not be taken apart (error says why)")
    error: str | None
    flags: list[str] = Field(description="the detector's pass flags (short_quiet_recording)")
    notes: list[str] = Field(description="anything uncertain about the whole pass, for people")
    quiet_before_m: float | None = Field(description="quiet rail recorded before the train [m]")
    quiet_after_m: float | None = Field(description="quiet rail recorded after the train [m]")
    covered_m: dict[str, float] | None = Field(
        description="by rail: the observable zone its working sensors cover [m]"
    )
    wheels_not_covered: int = Field(
        description="wheels whose revolution that zone did not cover (not judged)"
    )
    noise_floor_n: dict[str, float] | None = Field(
        description="by rail: the floor of the dynamic part impacts are judged against [N]"
    )
    channels: int
    working_channels: int


class PassHealthOut(PassQuality):
    """The station's health in one pass: its quality and every channel's state."""

    model_config = examples({**_PASS, "channel_states": [_CHANNEL]})
    channel_states: list[ChannelStateOut]


class ChannelLatest(ChannelStateOut):
    pass_id: int
    recorded_at: datetime


class ChannelReading(BaseModel):
    pass_id: int
    recorded_at: datetime
    state: ChannelState
    flags: list[str]
    noise_n: float | None
    relative_response: float | None


class ChannelHistory(BaseModel):
    """A channel: its latest state and its states over the recent passes (newest first)."""

    sleeper: int
    rail: Side
    name: str = Field(description="sleeper 4 left")
    latest: ChannelLatest
    history: list[ChannelReading]


class PassHealthBrief(PassQuality):
    pass_id: int
    recorded_at: datetime
    faulty: list[str] = Field(description="the channels with a flag in this pass")


class StationHealthOut(BaseModel):
    """A station's status over its recent passes, each channel's latest state and history."""

    model_config = examples(
        {
            "station_id": "LT-SIM-001",
            "name": None,
            "status": "degraded",
            "since": T,
            "why": "sleeper 4 left: dead; sleeper 7 right: saturated",
            "last_pass_at": T,
            "expected_interval_s": 86400.0,
            "window_passes": 3,
            "channels": [],
            "passes": [],
        }
    )
    station_id: str
    name: str | None
    status: StationHealthWord = Field(
        description="ok, degraded (a channel faulty in the last window_passes passes), failing "
        "(too few working sensors to judge the wheels), silent (nothing for longer than "
        "expected_interval_s)"
    )
    since: datetime = Field(description="since when the status holds")
    why: str = Field(description="for people: the channels named (sleeper 4 left: dead)")
    last_pass_at: datetime | None = Field(description="the newest pass recorded or received")
    expected_interval_s: float
    window_passes: int
    channels: list[ChannelHistory]
    passes: list[PassHealthBrief] = Field(description="the recent assessed passes, newest first")
