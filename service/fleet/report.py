"""The per-train report of a pass: vehicles → axles → wheels, with every assessment field.

Vehicles come in the order they passed the station (consist order); a vehicle's axles in the
order they passed (axle 1 first unless the B end led); a wheel pair left, then right. With
``sort="severity"`` every level of the tree is ordered by its worst wheel instead: ``exceeds``
(the lowest speed limit first), then ``unknown``, ``watch``, ``ok``, and a higher estimate first.
The report shows the assessments of the pass's newest successful job, and the station's health
in the pass (:func:`service.fleet.station_health.pass_health`: every pad-load channel's state, the
pass's quality), written in that job's transaction.

Everything a report shows is a function of its :class:`ReportState`: the pass row, every job of the
pass, and how many vehicles of the pass are stored. Assessments and ``pass_vehicles`` rows are only
ever written by :func:`service.pipeline.jobs.complete`, in the transaction that marks one of the
pass's jobs ``succeeded``; nothing updates them later except ``assessments.current``, which changes
in that same kind of transaction. So a serialised report stays right for as long as the state it was
built from is what the database holds: :class:`ReportCache` keeps the serialised bodies and serves
one only while a fresh read of the state still matches. That read is :class:`StateProbe`'s: one
select, straight on a DBAPI cursor in autocommit (one round trip).
"""

from __future__ import annotations

import hashlib
import math
import threading
from collections import Counter, OrderedDict
from collections.abc import Hashable, Sequence
from dataclasses import dataclass
from typing import Any

from sqlalchemy import bindparam, func, select
from sqlalchemy.engine import Connection
from sqlalchemy.orm import Session

from service.fleet.station_health import pass_health
from service.store.db import make_engine
from service.store.models import ASSESSMENT_FIELDS, Assessment, Job, Pass, PassVehicle, Vehicle

Reader = Session | Connection
"""What the report reads through: a session, or a plain connection (cheaper per request)."""

LEVEL_RANK = {"exceeds": 0, "unknown": 1, "watch": 2, "ok": 3}

PASS_FIELDS = (
    "id station_id recorded_at direction train_id status error_code error_message sha256 "
    "size_bytes raw_format duration_s sample_rate_hz n_sensors created_at processed_at"
).split()
"""The fields of a pass in its summary (and in the list of passes)."""
JOB_FIELDS = (
    "id pass_id kind status attempts max_attempts error_code error_message created_at "
    "started_at finished_at heartbeat_at lease_expires_at"
).split()
"""The fields of a job as the API shows it."""

_passes = Pass.__table__
_jobs = Job.__table__
_assessments = Assessment.__table__
_pass_vehicles = PassVehicle.__table__
_vehicles = Vehicle.__table__
_WHEEL_COLUMNS = [*(_assessments.c[name] for name in ASSESSMENT_FIELDS), _assessments.c.wheel_id]


def pass_url(pass_id: int) -> str:
    return f"/api/v1/passes/{pass_id}"


def job_url(job_id: int) -> str:
    return f"/api/v1/jobs/{job_id}"


def pass_summary(row: Any) -> dict[str, Any]:
    """The fields of a pass without its wheels (``row``: a ``Pass`` or a row of its columns)."""
    return {name: getattr(row, name) for name in PASS_FIELDS} | {"url": pass_url(row.id)}


def job_out(job: Any) -> dict[str, Any]:
    """A job as the API shows it (``job``: a ``Job`` or a row of its columns)."""
    return {name: getattr(job, name) for name in JOB_FIELDS} | {"url": job_url(job.id)}


@dataclass(frozen=True)
class ReportState:
    """What a pass's report is built from: the pass, its jobs (oldest first), its vehicles."""

    pass_row: Any
    """The pass's columns of its summary (a SQLAlchemy ``Row``), and ``n_vehicles``."""
    jobs: tuple[Any, ...]
    """The rows of its jobs (the columns of :data:`JOB_FIELDS`), oldest first."""
    vehicles: int
    """How many ``pass_vehicles`` rows the pass has."""

    @property
    def latest_job(self) -> Any | None:
        """The newest job, whatever its status."""
        return self.jobs[-1] if self.jobs else None

    @property
    def succeeded(self) -> list[Any]:
        """The successful jobs, newest first (the first one's assessments are current)."""
        return [job for job in reversed(self.jobs) if job.status == "succeeded"]


_STATE_PASS = select(
    *(_passes.c[name] for name in PASS_FIELDS),
    select(func.count())
    .select_from(_pass_vehicles)
    .where(_pass_vehicles.c.pass_id == _passes.c.id)
    .scalar_subquery()
    .label("n_vehicles"),
).where(_passes.c.id == bindparam("pass_id"))
_STATE_JOBS = (
    select(*(_jobs.c[name] for name in JOB_FIELDS))
    .where(_jobs.c.pass_id == bindparam("pass_id"))
    .order_by(_jobs.c.id)
)
"""Built once: a statement built per request costs more than running it."""


def report_state(session: Reader, pass_id: int) -> ReportState | None:
    """The state of a pass's report (two selects), None if there is no such pass."""
    row = session.execute(_STATE_PASS, {"pass_id": pass_id}).first()
    if row is None:
        return None
    job_rows = session.execute(_STATE_JOBS, {"pass_id": pass_id}).all()
    return ReportState(pass_row=row, jobs=tuple(job_rows), vehicles=int(row.n_vehicles))


_PROBE = (
    select(
        *(_passes.c[name] for name in PASS_FIELDS),
        select(func.count())
        .select_from(_pass_vehicles)
        .where(_pass_vehicles.c.pass_id == _passes.c.id)
        .scalar_subquery(),
        *(_jobs.c[name] for name in JOB_FIELDS),
    )
    .select_from(_passes.outerjoin(_jobs, _jobs.c.pass_id == _passes.c.id))
    .where(_passes.c.id == bindparam("pass_id"))
    .order_by(_jobs.c.id)
)
"""Everything :class:`ReportState` holds in one select: the pass's columns, its count of
vehicles, and one row per job, oldest first (a pass without jobs: one row, the job's columns
null)."""


class StateProbe:
    """The fingerprint of a pass's :class:`ReportState`, read as cheaply as the database allows.

    :data:`_PROBE`, compiled once for the engine's dialect, runs straight on a DBAPI cursor of
    a connection in autocommit (its own small pool): on PostgreSQL one round trip, no
    ``BEGIN`` and no ``ROLLBACK``; no SQLAlchemy result processing. The fingerprint is the
    raw rows: two reads give equal fingerprints exactly when the state is the same (every
    column of the state is in them). Reports themselves are built from :func:`report_state`.
    """

    def __init__(self, url: str, pool_size: int = 16, max_overflow: int = 4) -> None:
        self.engine = make_engine(
            url, isolation_level="AUTOCOMMIT", pool_size=pool_size, max_overflow=max_overflow
        )
        compiled = _PROBE.compile(dialect=self.engine.dialect)
        self.sql = compiled.string
        self.positional = compiled.positional

    def fingerprint(self, pass_id: int) -> Hashable | None:
        """The state's fingerprint, None if there is no pass ``pass_id``."""
        params: Any = (pass_id,) if self.positional else {"pass_id": pass_id}
        connection = self.engine.raw_connection()
        try:
            cursor = connection.cursor()
            try:
                cursor.execute(self.sql, params)
                rows = cursor.fetchall()
            finally:
                cursor.close()
        finally:
            connection.close()
        return tuple(tuple(row) for row in rows) if rows else None

    def dispose(self) -> None:
        self.engine.dispose()


def severity_key(wheel: dict[str, Any]) -> tuple[float, float, float]:
    """Smaller is more severe."""
    limit = wheel.get("speed_limit_kmh")
    height = wheel.get("height_mm")
    return (
        LEVEL_RANK.get(wheel.get("level") or "unknown", 1),
        math.inf if limit is None else float(limit),
        -(float(height) if height is not None else 0.0),
    )


def _worst(wheels: list[dict[str, Any]]) -> str | None:
    levels = [w["level"] for w in wheels]
    return min(levels, key=lambda level: LEVEL_RANK.get(level, 1)) if levels else None


def _strictest(wheels: list[dict[str, Any]]) -> float | None:
    limits = [w["speed_limit_kmh"] for w in wheels if w.get("speed_limit_kmh") is not None]
    return min(limits) if limits else None


def _wheels(session: Reader, job_id: int) -> list[dict[str, Any]]:
    """The assessments of a job, as the report shows them (one select, no ORM objects)."""
    query = select(*_WHEEL_COLUMNS).where(_assessments.c.job_id == job_id)
    return [dict(r) for r in session.execute(query).mappings()]


def pass_report(session: Reader, state: ReportState, sort: str = "consist") -> dict[str, Any]:
    """The report of one pass (see the module's docstring)."""
    row = state.pass_row
    job = state.latest_job
    done = state.succeeded[0].id if state.succeeded else None
    wheels = _wheels(session, done) if done is not None else []
    consist = session.scalar(select(_passes.c.consist).where(_passes.c.id == row.id))
    declared = list(consist or [])
    known = {
        pv.position: pv
        for pv in session.execute(
            select(
                _pass_vehicles.c.position,
                _pass_vehicles.c.vehicle_type,
                _pass_vehicles.c.orientation,
                _vehicles.c.external_id,
            )
            .join(_vehicles, _vehicles.c.id == _pass_vehicles.c.vehicle_id)
            .where(_pass_vehicles.c.pass_id == row.id)
        ).all()
    }
    positions = sorted(
        set(range(1, len(declared) + 1)) | set(known) | {w["vehicle"] for w in wheels}
    )
    vehicles: list[dict[str, Any]] = []
    for position in positions:
        meta = declared[position - 1] if position <= len(declared) else {}
        pv = known.get(position)
        own = [w for w in wheels if w["vehicle"] == position]
        orientation = (pv.orientation if pv else None) or meta.get("orientation") or "unknown"
        axle_numbers = sorted({w["axle"] for w in own}, reverse=orientation == "b_end_leading")
        axles = []
        for number in axle_numbers:
            pair = sorted((w for w in own if w["axle"] == number), key=lambda w: w["side"])
            if sort == "severity":
                pair.sort(key=severity_key)
            axles.append({"axle": number, "worst_level": _worst(pair), "wheels": pair})
        if sort == "severity":
            axles.sort(key=lambda a: min(severity_key(w) for w in a["wheels"]))
        ids = [w["vehicle_id"] for w in own if w.get("vehicle_id")]
        vehicles.append(
            {
                "position": position,
                "vehicle_id": (pv.external_id if pv else None)
                or (ids[0] if ids else None)
                or meta.get("vehicle_id"),
                "vehicle_type": (pv.vehicle_type if pv else None)
                or meta.get("vehicle_type")
                or "unknown",
                "orientation": orientation,
                "worst_level": _worst(own),
                "speed_limit_kmh": _strictest(own),
                "axles": axles,
                "_key": min((severity_key(w) for w in own), default=(9.0, math.inf, 0.0)),
            }
        )
    if sort == "severity":
        vehicles.sort(key=lambda v: v["_key"])
    for vehicle_report in vehicles:
        del vehicle_report["_key"]
    versions_lib = {w["library_version"] for w in wheels if w.get("library_version")}
    versions_pol = {w["policy_version"] for w in wheels if w.get("policy_version")}
    summary = {
        "wheels": len(wheels),
        "levels": dict(Counter(w["level"] for w in wheels)),
        "worst_level": _worst(wheels),
        "speed_limit_kmh": _strictest(wheels),
        "library_version": ", ".join(sorted(versions_lib)) or None,
        "policy_version": ", ".join(sorted(versions_pol)) or None,
    }
    return pass_summary(row) | {
        "consist": consist,
        "job": job_out(job) if job is not None else None,
        "summary": summary,
        "sort": sort,
        "vehicles": vehicles,
        "health": pass_health(session, row.id),
    }


def assessment_history(session: Reader, state: ReportState) -> list[dict[str, Any]]:
    """Every successful assessment of a pass, newest first: its job, versions and wheels."""
    out = []
    for job in state.succeeded:
        rows = session.execute(
            select(*_WHEEL_COLUMNS, _assessments.c.current)
            .where(_assessments.c.job_id == job.id)
            .order_by(_assessments.c.vehicle, _assessments.c.axle, _assessments.c.side)
        ).mappings()
        wheels = [dict(r) for r in rows]
        current = bool(wheels and wheels[0]["current"])
        for w in wheels:
            del w["current"]
        out.append(
            {
                "job_id": job.id,
                "kind": job.kind,
                "finished_at": job.finished_at,
                "current": current,
                "library_version": ", ".join(
                    sorted({w["library_version"] for w in wheels if w["library_version"]})
                )
                or None,
                "policy_version": ", ".join(
                    sorted({w["policy_version"] for w in wheels if w["policy_version"]})
                )
                or None,
                "levels": dict(Counter(w["level"] for w in wheels)),
                "wheels": wheels,
            }
        )
    return out


def etag_of(body: bytes) -> str:
    """A strong entity tag of a body: a hash of its bytes."""
    return '"' + hashlib.blake2b(body, digest_size=16).hexdigest() + '"'


def etag_matches(if_none_match: str | None, etag: str) -> bool:
    """Whether an ``If-None-Match`` header names ``etag`` (weak comparison, ``*`` matches)."""
    if not if_none_match:
        return False
    tags = [tag.strip() for tag in if_none_match.split(",")]
    return "*" in tags or any(tag.removeprefix("W/") == etag for tag in tags)


@dataclass(frozen=True)
class CachedReport:
    fingerprint: Hashable
    body: bytes
    media_type: str
    etag: str
    headers: tuple[tuple[str, str], ...] = ()


class ReportCache:
    """Serialised reports of one API process, least recently used out past ``max_bytes``.

    An entry is keyed by the pass and the representation (sort, history, JSON or CSV) and
    carries the fingerprint (:class:`StateProbe`) of the state it was built from; :meth:`get`
    returns it only for the same fingerprint. Every request reads the state afresh, so a change
    made by any process (a worker completing a job, a retry, a reassessment) is seen by the next
    request: nothing has to be invalidated.
    """

    def __init__(self, max_bytes: int = 64 * 1024 * 1024) -> None:
        self.max_bytes = max_bytes
        self.size = 0
        self.lock = threading.Lock()
        self.entries: OrderedDict[tuple[int, Hashable], CachedReport] = OrderedDict()
        self.hits = self.misses = 0

    def get(self, pass_id: int, variant: Hashable, fingerprint: Hashable) -> CachedReport | None:
        key = (pass_id, variant)
        with self.lock:
            entry = self.entries.get(key)
            if entry is None or entry.fingerprint != fingerprint:
                self.misses += 1
                return None
            self.entries.move_to_end(key)
            self.hits += 1
            return entry

    def put(
        self,
        pass_id: int,
        variant: Hashable,
        fingerprint: Hashable,
        body: bytes,
        media_type: str,
        headers: Sequence[tuple[str, str]] = (),
    ) -> CachedReport:
        entry = CachedReport(fingerprint, body, media_type, etag_of(body), tuple(headers))
        if len(body) > self.max_bytes // 4:
            return entry  # too large to keep: built for this request only
        key = (pass_id, variant)
        with self.lock:
            old = self.entries.pop(key, None)
            if old is not None:
                self.size -= len(old.body)
            self.entries[key] = entry
            self.size += len(body)
            while self.size > self.max_bytes and self.entries:
                _, dropped = self.entries.popitem(last=False)
                self.size -= len(dropped.body)
        return entry
