"""A station's own health, from the channel health the detector found in its recent passes.

Every assessed pass stores the state of each pad-load channel (``channel_health``) and the pass's
quality (``pass_health``), written by :func:`service.pipeline.jobs.complete`. A station's status:

- ``silent``: nothing recorded or received for longer than its expected interval
  (``SCALEWATCH_STATION_EXPECTED_INTERVAL_S``); ``since`` is when that interval ran out;
- ``failing``: its newest assessed pass has too few working sensors to judge the wheels — the
  detector's own criterion: the pass could not be analysed (fewer than two working sensors on
  both rails to time the axles, or no axle found), or some wheel's revolution was not covered by
  the zone its rail's working sensors observe (``impact_min_sensors`` of them within reach);
- ``degraded``: a channel was faulty (any detector flag: dead, saturated, noisy, drifting,
  low_response, inverted) in any of its last N assessed passes
  (``SCALEWATCH_STATION_HEALTH_PASSES``): N clean passes in a row make it ``ok`` again;
- ``ok``: otherwise.

``since`` is the recording time of the oldest pass of the newest run of passes with the current
status (looked for among the last :data:`SCAN_PASSES`); ``why`` names the channels, for people
(``sleeper 4 left: dead``).
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime, timedelta
from typing import Any

from sqlalchemy import func, select
from sqlalchemy.engine import Connection
from sqlalchemy.orm import Session

from service.store.db import utcnow
from service.store.models import ChannelHealthRow, Pass, PassHealth, Station

_pass_health = PassHealth.__table__
_channel_health = ChannelHealthRow.__table__
SCAN_PASSES = 100
"""The newest assessed passes of a station its status (and its ``since``) is read from."""
PASS_FIELDS = (
    "analysed error flags notes quiet_before_m quiet_after_m covered_m wheels_not_covered "
    "noise_floor_n channels working_channels"
).split()
COUNTED_PASS_FIELDS = ("channels", "working_channels")
"""The pass fields counted from its channels when it is stored; the others are the detector's."""
CHANNEL_FIELDS = (
    "sleeper rail state flags used working noise_n offset_n drift_n_per_s relative_response "
    "saturated_fraction message"
).split()


@dataclass(frozen=True)
class _Pass:
    health: PassHealth
    channels: list[ChannelHealthRow]

    @property
    def faulty(self) -> list[ChannelHealthRow]:
        return [c for c in self.channels if c.state != "ok"]


def channel_name(sleeper: int, rail: str) -> str:
    return f"sleeper {sleeper} {rail}"


def failing_reason(health: PassHealth) -> str | None:
    """Why the station could not judge the wheels of this pass; None when it could."""
    if not health.analysed:
        return f"the pass could not be analysed: {health.error}"
    if health.wheels_not_covered:
        covered = ", ".join(
            f"{rail} rail {metres:.2f} m"
            for rail, metres in sorted((health.covered_m or {}).items())
        )
        return (
            f"{health.wheels_not_covered} wheels' revolutions not covered by working sensors "
            f"({health.working_channels} of {health.channels} channels working; observable "
            f"zone: {covered})"
        )
    return None


def last_activity(session: Session, station: Station) -> datetime | None:
    """The newest time a pass of the station was recorded or received."""
    received = session.scalar(
        select(func.max(Pass.created_at)).where(Pass.station_id == station.id)
    )
    times = [t for t in (station.last_pass_at, received) if t is not None]
    return max(times) if times else None


def _recent(session: Session, station_id: str, limit: int) -> list[_Pass]:
    rows = list(
        session.scalars(
            select(PassHealth)
            .where(PassHealth.station_id == station_id)
            .order_by(PassHealth.recorded_at.desc(), PassHealth.pass_id.desc())
            .limit(limit)
        )
    )
    channels: dict[int, list[ChannelHealthRow]] = {r.pass_id: [] for r in rows}
    if rows:
        for c in session.scalars(
            select(ChannelHealthRow)
            .where(ChannelHealthRow.pass_id.in_(list(channels)))
            .order_by(ChannelHealthRow.rail, ChannelHealthRow.sleeper)
        ):
            channels[c.pass_id].append(c)
    return [_Pass(r, channels[r.pass_id]) for r in rows]


def _status_at(passes: list[_Pass], i: int, window: int) -> str:
    if failing_reason(passes[i].health) is not None:
        return "failing"
    if any(p.faulty for p in passes[i : i + window]):
        return "degraded"
    return "ok"


def _degraded_why(passes: list[_Pass]) -> str:
    found: dict[tuple[str, int], list[ChannelHealthRow]] = {}
    for p in passes:
        for c in p.faulty:
            found.setdefault((c.rail, c.sleeper), []).append(c)
    parts = []
    for (rail, sleeper), rows in sorted(found.items(), key=lambda kv: (kv[0][1], kv[0][0])):
        states = " and ".join(rows[0].flags or [rows[0].state])
        text = f"{channel_name(sleeper, rail)}: {states}"
        if len(rows) < len(passes):
            text += f" (in {len(rows)} of the last {len(passes)} passes)"
        parts.append(text)
    return "; ".join(parts)


def _pass_out(p: _Pass) -> dict[str, Any]:
    return {
        "pass_id": p.health.pass_id,
        "recorded_at": p.health.recorded_at,
        **{name: getattr(p.health, name) for name in PASS_FIELDS},
        "faulty": [channel_name(c.sleeper, c.rail) for c in p.faulty],
    }


def pass_health(session: Session | Connection, pass_id: int) -> dict[str, Any] | None:
    """The station's health in one pass (the pass's quality and every channel's state), or None
    when the pass has none stored (not assessed yet). Core selects: a session or a connection."""
    health = (
        session.execute(
            select(*(_pass_health.c[name] for name in PASS_FIELDS)).where(
                _pass_health.c.pass_id == pass_id
            )
        )
        .mappings()
        .first()
    )
    if health is None:
        return None
    channels = session.execute(
        select(*(_channel_health.c[name] for name in CHANNEL_FIELDS))
        .where(_channel_health.c.pass_id == pass_id)
        .order_by(_channel_health.c.rail, _channel_health.c.sleeper)
    ).mappings()
    return {**health, "channel_states": [dict(c) for c in channels]}


def _why(status: str, passes: list[_Pass], window: int) -> str:
    """Why the station has ``status`` by its newest ``passes`` (newest first, at least one)."""
    if status == "failing":
        return failing_reason(passes[0].health) or ""
    if status == "degraded":
        return _degraded_why(passes[:window])
    n = min(window, len(passes))
    return f"every channel ok in the last {n} pass{'' if n == 1 else 'es'}"


def channel_status(session: Session, station_id: str, window: int) -> tuple[str, str] | None:
    """``("failing", why)`` or ``("degraded", why)`` by the channels of the station's last
    ``window`` assessed passes (the module's rules, without ``silent``); None when they were
    fine or there are none."""
    passes = _recent(session, station_id, window)
    if not passes:
        return None
    status = _status_at(passes, 0, window)
    return None if status == "ok" else (status, _why(status, passes, window))


def station_status(
    session: Session,
    station: Station,
    *,
    window: int,
    expected_interval_s: float,
    now: datetime | None = None,
    passes: list[_Pass] | None = None,
    last: datetime | None = None,
) -> dict[str, Any]:
    """``status``, ``since`` and ``why`` of a station (the module's rules); ``passes`` and
    ``last`` (:func:`last_activity`) when the caller has them already."""
    now = now or utcnow()
    passes = passes if passes is not None else _recent(session, station.id, SCAN_PASSES)
    last = last if last is not None else last_activity(session, station)
    interval = timedelta(seconds=expected_interval_s)
    if last is None or now - last > interval:
        since = (last or station.created_at) + interval
        said = f"its last pass at {last.isoformat()}" if last else "no pass"
        return {
            "status": "silent",
            "since": since,
            "why": f"{said}: nothing for longer than its expected interval of "
            f"{expected_interval_s:g} s",
        }
    if not passes:
        return {"status": "ok", "since": station.created_at, "why": "no pass assessed yet"}
    status = _status_at(passes, 0, window)
    run = 0
    while run + 1 < len(passes) and _status_at(passes, run + 1, window) == status:
        run += 1
    since = passes[run].health.recorded_at
    return {"status": status, "since": since, "why": _why(status, passes, window)}


def station_health(
    session: Session,
    station: Station,
    *,
    window: int,
    expected_interval_s: float,
    history: int,
    now: datetime | None = None,
) -> dict[str, Any]:
    """The answer of ``GET /stations/{id}/health``: the status, each channel's latest state and
    its history over the last ``history`` assessed passes, and those passes' quality."""
    passes = _recent(session, station.id, max(SCAN_PASSES, history))
    last = last_activity(session, station)
    status = station_status(
        session,
        station,
        window=window,
        expected_interval_s=expected_interval_s,
        now=now,
        passes=passes,
        last=last,
    )
    shown = passes[:history]
    channels: dict[tuple[str, int], dict[str, Any]] = {}
    for p in shown:  # newest first: a channel's first sighting is its latest state
        for c in p.channels:
            entry = channels.get((c.rail, c.sleeper))
            if entry is None:
                entry = channels[(c.rail, c.sleeper)] = {
                    "sleeper": c.sleeper,
                    "rail": c.rail,
                    "name": channel_name(c.sleeper, c.rail),
                    "latest": {
                        "pass_id": p.health.pass_id,
                        "recorded_at": p.health.recorded_at,
                        **{name: getattr(c, name) for name in CHANNEL_FIELDS},
                    },
                    "history": [],
                }
            entry["history"].append(
                {
                    "pass_id": p.health.pass_id,
                    "recorded_at": p.health.recorded_at,
                    "state": c.state,
                    "flags": c.flags,
                    "noise_n": c.noise_n,
                    "relative_response": c.relative_response,
                }
            )
    return {
        "station_id": station.id,
        "name": station.name,
        **status,
        "last_pass_at": last,
        "expected_interval_s": expected_interval_s,
        "window_passes": window,
        "channels": sorted(channels.values(), key=lambda c: (c["sleeper"], c["rail"])),
        "passes": [_pass_out(p) for p in shown],
    }
