"""Ingestion of an uploaded pass: duplicates, idempotent retries, validation, durable storage.

:func:`ingest` takes an upload already streamed to a temporary file (:mod:`service.store.storage`)
and decides, in this order:

1. an ``Idempotency-Key`` this key has used before: the same body replays the first answer; a
   different body is refused (:class:`IdempotencyMismatch`);
2. a file with the same sha256 is already stored: the existing pass (200), no second copy;
3. the reader rejects the file: :class:`~detector.errors.RecordingError`, nothing is stored;
4. otherwise the file is fsynced into place and the pass, its station, its job, the
   idempotency record and an audit event are committed together (202).

Two uploads of the same new file at once both validate; the unique sha256 lets one commit and
the other answer with the pass the first stored.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from sqlalchemy import select
from sqlalchemy.dialects import postgresql, sqlite
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session, sessionmaker

from detector.errors import ErrorCode, RecordingError
from detector.pass_json import read_pass_json
from detector.passes import Pass as RecordedPass
from detector.passes import datetime_from_ns
from detector.recording import read_pass
from service.pipeline import jobs
from service.settings import Settings
from service.store import storage
from service.store.db import utcnow
from service.store.models import (
    CONTROL_CHARACTER,
    STATION_ID_LENGTH,
    TRAIN_ID_LENGTH,
    VEHICLE_ID_LENGTH,
    AuditEvent,
    IdempotencyKey,
    Job,
    Pass,
    Station,
)


class IdempotencyMismatch(Exception):
    """An Idempotency-Key used again with a different body."""


@dataclass(frozen=True)
class Principal:
    """Who is calling: the API key's id and role."""

    key_id: int
    role: str
    max_upload_bytes: int | None = None
    """The key's own cap on a request body (never above the service's)."""


@dataclass
class Outcome:
    status_code: int
    pass_row: Pass
    job: Job | None
    duplicate: bool


def validate(path: Path, raw_format: str, max_duration_s: float) -> RecordedPass:
    """Read the upload with the detector's reader (RecordingError if it is not a valid pass),
    and check the identifiers the service would store (:func:`check_identifiers`)."""
    recording = read_recording(path, raw_format, max_duration_s)
    check_identifiers(recording)
    return recording


def read_recording(path: Path, raw_format: str, max_duration_s: float) -> RecordedPass:
    """A recording file in its stored format (``json``: the JSON form, else MCAP), read by the
    detector's bounded readers (RecordingError if it is not a valid pass)."""
    if raw_format == "json":
        return read_pass_json(path, max_duration_s=max_duration_s)
    return read_pass(path, max_duration_s=max_duration_s)


def check_identifiers(recording: RecordedPass) -> None:
    """Refuse a recording whose station, train or vehicle ids would not fit their columns or
    hold a control character: RecordingError ``invalid_record`` naming the field (a valid
    recording for the detector, but not one the service can keep as it is)."""
    meta = recording.metadata
    fields: list[tuple[str, str | None, int]] = [("station_id", meta.station_id, STATION_ID_LENGTH)]
    fields.append(("train_id", meta.train_id, TRAIN_ID_LENGTH))
    for i, vehicle in enumerate(meta.consist or ()):
        fields.append((f"consist[{i}].vehicle_id", vehicle.vehicle_id, VEHICLE_ID_LENGTH))
    for name, value, length in fields:
        if value is None:
            continue
        if len(value) > length:
            raise RecordingError(
                ErrorCode.INVALID_RECORD,
                f"metadata {name}: {len(value)} characters; the service keeps ids of at most "
                f"{length}",
            )
        found = CONTROL_CHARACTER.search(value)
        if found is not None:
            raise RecordingError(
                ErrorCode.INVALID_RECORD,
                f"metadata {name}: a control character (U+{ord(found.group()):04X}) at "
                f"position {found.start()}; ids are printable text",
            )


def _replay(session: Session, principal: Principal, key: str | None, sha256: str) -> Outcome | None:
    if key is None:
        return None
    record = session.scalars(
        select(IdempotencyKey).where(
            IdempotencyKey.api_key_id == principal.key_id, IdempotencyKey.key == key
        )
    ).first()
    if record is None:
        return None
    if record.request_sha256 != sha256:
        raise IdempotencyMismatch(
            f"Idempotency-Key {key!r} was used for another body (sha256 {record.request_sha256})"
        )
    pass_row = session.get(Pass, record.pass_id)
    assert pass_row is not None
    return Outcome(record.status_code, pass_row, _job_of(session, pass_row.id), False)


def _job_of(session: Session, pass_id: int) -> Job | None:
    return session.scalars(
        select(Job).where(Job.pass_id == pass_id).order_by(Job.id.desc()).limit(1)
    ).first()


def _duplicate(
    session: Session, principal: Principal, key: str | None, sha256: str, remote: str | None
) -> Outcome | None:
    existing = session.scalars(select(Pass).where(Pass.sha256 == sha256)).first()
    if existing is None:
        return None
    if key is not None:
        session.add(
            IdempotencyKey(
                api_key_id=principal.key_id,
                key=key,
                request_sha256=sha256,
                pass_id=existing.id,
                status_code=200,
            )
        )
    session.add(
        AuditEvent(
            api_key_id=principal.key_id,
            role=principal.role,
            action="pass.duplicate",
            pass_id=existing.id,
            remote_addr=remote,
            detail={"sha256": sha256},
        )
    )
    session.commit()
    return Outcome(200, existing, _job_of(session, existing.id), True)


def _known(
    sessions: sessionmaker[Session],
    principal: Principal,
    key: str | None,
    sha256: str,
    remote: str | None,
) -> Outcome | None:
    for _ in range(3):
        with sessions() as session:
            try:
                return _replay(session, principal, key, sha256) or _duplicate(
                    session, principal, key, sha256, remote
                )
            except IntegrityError:  # the same Idempotency-Key, concurrently: look again
                session.rollback()
    return None


def _upsert_station(session: Session, recording: RecordedPass) -> None:
    dialect = session.get_bind().dialect.name
    module = postgresql if dialect == "postgresql" else sqlite
    station_id = recording.metadata.station_id
    session.execute(
        module.insert(Station.__table__)
        .values(id=station_id, created_at=utcnow())
        .on_conflict_do_nothing()
    )
    station = session.get(Station, station_id)
    assert station is not None
    recorded_at = datetime_from_ns(recording.start_time_ns)
    if station.last_pass_at is None or station.last_pass_at <= recorded_at:
        station.last_pass_at = recorded_at
        station.layout = recording.layout.model_dump(mode="json")


def ingest(
    sessions: sessionmaker[Session],
    settings: Settings,
    spooled: storage.Spooled,
    raw_format: str,
    principal: Principal,
    idempotency_key: str | None,
    remote: str | None,
) -> Outcome:
    """Store an upload as a pass (see the module's docstring); the temporary file is consumed.

    Raises
    ------
    RecordingError
        The file is not a valid pass (nothing stored).
    IdempotencyMismatch
        The Idempotency-Key was used before for another body.
    """
    try:
        known = _known(sessions, principal, idempotency_key, spooled.sha256, remote)
        if known is not None:
            return known
        recording = validate(spooled.path, raw_format, settings.max_pass_duration_s)
        relative = storage.raw_relative_path(spooled.sha256, raw_format)
        storage.keep(spooled, settings.data_dir, relative)
        with sessions() as session:
            try:
                outcome = _store(
                    session,
                    settings,
                    spooled,
                    recording,
                    raw_format,
                    relative,
                    principal,
                    idempotency_key,
                    remote,
                )
                session.commit()
                return outcome
            except IntegrityError:
                session.rollback()
        known = _known(sessions, principal, idempotency_key, spooled.sha256, remote)
        if known is None:
            raise RuntimeError("the upload conflicted with a pass that cannot be found")
        return known
    finally:
        spooled.discard()


def _store(
    session: Session,
    settings: Settings,
    spooled: storage.Spooled,
    recording: RecordedPass,
    raw_format: str,
    relative: str,
    principal: Principal,
    idempotency_key: str | None,
    remote: str | None,
) -> Outcome:
    _upsert_station(session, recording)
    meta = recording.metadata
    pass_row = Pass(
        station_id=meta.station_id,
        recorded_at=datetime_from_ns(recording.start_time_ns),
        start_time_ns=recording.start_time_ns,
        direction=meta.direction,
        train_id=meta.train_id,
        consist=[v.model_dump(mode="json") for v in meta.consist] if meta.consist else None,
        sha256=spooled.sha256,
        size_bytes=spooled.size,
        raw_format=raw_format,
        raw_path=relative,
        duration_s=recording.duration_s,
        sample_rate_hz=recording.sample_rate_hz,
        n_sensors=recording.n_sensors,
        status="queued",
        uploaded_by=principal.key_id,
    )
    session.add(pass_row)
    session.flush()
    job = jobs.enqueue(session, pass_row.id, max_attempts=settings.job_max_attempts)
    if idempotency_key is not None:
        session.add(
            IdempotencyKey(
                api_key_id=principal.key_id,
                key=idempotency_key,
                request_sha256=spooled.sha256,
                pass_id=pass_row.id,
                status_code=202,
            )
        )
    session.add(
        AuditEvent(
            api_key_id=principal.key_id,
            role=principal.role,
            action="pass.upload",
            pass_id=pass_row.id,
            remote_addr=remote,
            detail={
                "sha256": spooled.sha256,
                "size_bytes": spooled.size,
                "format": raw_format,
                "filename": spooled.filename,
            },
        )
    )
    session.flush()
    return Outcome(202, pass_row, job, False)
