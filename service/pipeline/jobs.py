"""The job queue: a table in the database, taken with leases.

A worker *claims* a job: on PostgreSQL with ``SELECT … FOR UPDATE SKIP LOCKED`` (many workers
never wait on one another), on SQLite under its single writer; on both, the claim is an
``UPDATE`` guarded by the job's state, so two workers can never both hold it. The claim gives a
*lease* (a random token and an expiry); the worker renews it (:func:`heartbeat`) while it works.
A worker that dies (SIGKILL, power cut) stops renewing; once the lease has expired another worker
takes the job up again, up to ``max_attempts`` times, after which the job fails with
``worker_lost``.

Completing a job writes its assessments, and marks job and pass done, in one transaction that
first checks that the lease is still this worker's: a worker that lost its lease writes nothing.
The unique constraint on ``assessments (job_id, vehicle, axle, side)`` is the last guard: a job
completed twice never stores two assessments of a wheel.

A failed job keeps its error code and message (and so does its pass) until :func:`retry`.
"""

from __future__ import annotations

import secrets
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import timedelta
from typing import Any

from sqlalchemy import and_, delete, or_, select, update
from sqlalchemy.dialects import postgresql, sqlite
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session, sessionmaker

from service.fleet import alarms
from service.fleet.station_health import (
    CHANNEL_FIELDS,
    COUNTED_PASS_FIELDS,
    PASS_FIELDS,
    channel_status,
)
from service.integrations import webhooks
from service.store.db import utcnow
from service.store.models import (
    Assessment,
    ChannelHealthRow,
    Job,
    Pass,
    PassHealth,
    PassVehicle,
    Vehicle,
    Wheel,
)


@dataclass(frozen=True)
class Claim:
    """A job held by a worker: who, which, and the lease token that proves it."""

    job_id: int
    pass_id: int
    token: str
    attempt: int


def enqueue(session: Session, pass_id: int, *, max_attempts: int, kind: str = "assess") -> Job:
    """Add an assessment job for a pass (not committed); ``kind`` ``reassess`` for a later one."""
    job = Job(pass_id=pass_id, kind=kind, status="queued", max_attempts=max_attempts)
    session.add(job)
    return job


def _claimable(now: Any) -> Any:
    return or_(
        and_(Job.status == "queued", Job.run_after <= now),
        and_(
            Job.status == "running",
            Job.lease_expires_at < now,
            Job.attempts < Job.max_attempts,
        ),
    )


def _fail_lost_jobs(session: Session) -> None:
    """Fail the jobs whose worker died on their last attempt (``worker_lost``)."""
    now = utcnow()
    lost = session.scalars(
        select(Job)
        .where(
            Job.status == "running",
            Job.lease_expires_at < now,
            Job.attempts >= Job.max_attempts,
        )
        .with_for_update(skip_locked=True)
    ).all()
    for job in lost:
        message = f"the worker died or stopped renewing its lease on all {job.attempts} attempts"
        _set_failed(session, job.id, job.pass_id, "worker_lost", message)


def claim(sessions: sessionmaker[Session], owner: str, lease_s: float) -> Claim | None:
    """Take the oldest job that is queued, or whose lease expired; None if there is none."""
    with sessions() as session:
        _fail_lost_jobs(session)
        session.commit()
        for _ in range(10):
            now = utcnow()
            row = session.execute(
                select(Job.id, Job.pass_id)
                .where(_claimable(now))
                .order_by(Job.id)
                .limit(1)
                .with_for_update(skip_locked=True)
            ).first()
            if row is None:
                session.commit()
                return None
            token = secrets.token_hex(16)
            taken = session.execute(
                update(Job)
                .where(Job.id == row.id, _claimable(now))
                .values(
                    status="running",
                    lease_owner=owner,
                    lease_token=token,
                    lease_expires_at=now + timedelta(seconds=lease_s),
                    heartbeat_at=now,
                    attempts=Job.attempts + 1,
                    started_at=now,
                )
            )
            if taken.rowcount != 1:  # type: ignore[attr-defined]
                session.rollback()  # another worker was faster
                continue
            session.execute(
                update(Pass)
                .where(Pass.id == row.pass_id)
                .values(status="processing", error_code=None, error_message=None)
            )
            attempt = session.scalar(select(Job.attempts).where(Job.id == row.id)) or 1
            session.commit()
            return Claim(job_id=row.id, pass_id=row.pass_id, token=token, attempt=attempt)
    return None


def _held(claim: Claim) -> Any:
    return and_(Job.id == claim.job_id, Job.status == "running", Job.lease_token == claim.token)


def heartbeat(sessions: sessionmaker[Session], claim: Claim, lease_s: float) -> bool:
    """Renew the lease; False if the job is no longer this worker's."""
    now = utcnow()
    with sessions() as session:
        result = session.execute(
            update(Job)
            .where(_held(claim))
            .values(heartbeat_at=now, lease_expires_at=now + timedelta(seconds=lease_s))
        )
        session.commit()
        return result.rowcount == 1  # type: ignore[attr-defined]


def _set_failed(session: Session, job_id: int, pass_id: int, code: str, message: str) -> None:
    now = utcnow()
    session.execute(
        update(Job)
        .where(Job.id == job_id)
        .values(
            status="failed",
            error_code=code,
            error_message=message,
            finished_at=now,
            lease_token=None,
            lease_expires_at=None,
        )
    )
    session.execute(
        update(Pass)
        .where(Pass.id == pass_id)
        .values(status="failed", error_code=code, error_message=message, processed_at=now)
    )


def fail(
    sessions: sessionmaker[Session],
    claim: Claim,
    code: str,
    message: str,
    duration_s: float | None = None,
) -> bool:
    """Mark the job (and its pass) failed with an error; False if the lease was lost."""
    with sessions() as session:
        held = session.scalar(select(Job.id).where(_held(claim)).with_for_update())
        if held is None:
            session.rollback()
            return False
        _set_failed(session, claim.job_id, claim.pass_id, code, message)
        if duration_s is not None:
            session.execute(update(Job).where(Job.id == claim.job_id).values(duration_s=duration_s))
        session.commit()
        return True


def complete(
    sessions: sessionmaker[Session],
    claim: Claim,
    rows: Sequence[dict[str, Any]],
    duration_s: float | None = None,
    health: dict[str, Any] | None = None,
    station_window: int = 3,
) -> bool:
    """Store the assessments and mark job and pass done, atomically; False if the lease was lost.

    ``rows`` are the per-wheel dicts of the assessor (checked by :mod:`service.pipeline.assessor`);
    ``health`` the station's health in the pass (``Assessed.health``), stored as the pass's
    ``pass_health`` and ``channel_health`` rows (replacing an earlier job's) unless a newer job of
    the pass already stored its own; where that changes the station's status by its channels
    (:func:`service.fleet.station_health.channel_status` over ``station_window`` passes) it
    queues ``station.status`` deliveries. The same transaction opens, updates or reopens the
    wheels' alarms (:mod:`service.fleet.alarms`) and queues their webhook deliveries.
    """
    now = utcnow()
    with sessions() as session:
        done = session.execute(
            update(Job)
            .where(_held(claim))
            .values(
                status="succeeded",
                finished_at=now,
                duration_s=duration_s,
                error_code=None,
                error_message=None,
                lease_token=None,
                lease_expires_at=None,
            )
        )
        if done.rowcount != 1:  # type: ignore[attr-defined]
            session.rollback()
            return False
        pass_row = session.get(Pass, claim.pass_id)
        assert pass_row is not None
        try:
            readings = _store_assessments(session, pass_row, claim.job_id, rows, now)
            if health is not None:
                before = _status_word(session, pass_row.station_id, station_window)
                if _store_health(session, pass_row, claim.job_id, health, now):
                    after = channel_status(session, pass_row.station_id, station_window)
                    word = after[0] if after else "ok"
                    if word != before:
                        webhooks.enqueue_station_status(
                            session,
                            station_id=pass_row.station_id,
                            status=word,
                            previous=before,
                            why=after[1] if after else "every channel ok",
                            pass_id=pass_row.id,
                            recorded_at=pass_row.recorded_at,
                        )
            if readings:
                alarms.update_for_pass(session, pass_row, readings)
            pass_row.status = "processed"
            pass_row.error_code = pass_row.error_message = None
            pass_row.processed_at = now
            session.commit()
        except IntegrityError:
            session.rollback()
            return False
        return True


def _insert_ignore(session: Session, table: Any, values: dict[str, Any]) -> None:
    dialect = session.get_bind().dialect.name
    module = postgresql if dialect == "postgresql" else sqlite
    session.execute(module.insert(table).values(**values).on_conflict_do_nothing())


def _vehicle_for(
    session: Session, pass_row: Pass, position: int, external_id: str | None, now: Any
) -> int:
    existing = session.scalars(
        select(PassVehicle).where(
            PassVehicle.pass_id == pass_row.id, PassVehicle.position == position
        )
    ).first()
    if existing is not None:
        return existing.vehicle_id
    consist = pass_row.consist or []
    declared = consist[position - 1] if 0 < position <= len(consist) else {}
    external_id = external_id or declared.get("vehicle_id")
    vehicle_type = declared.get("vehicle_type") or "unknown"
    if external_id:
        _insert_ignore(
            session,
            Vehicle.__table__,
            {"external_id": external_id, "vehicle_type": vehicle_type, "created_at": now},
        )
        vehicle = session.scalars(select(Vehicle).where(Vehicle.external_id == external_id)).one()
        if vehicle_type != "unknown":
            vehicle.vehicle_type = vehicle_type
    else:
        vehicle = Vehicle(external_id=None, vehicle_type=vehicle_type, created_at=now)
        session.add(vehicle)
        session.flush()
    if vehicle.last_seen_at is None or vehicle.last_seen_at < pass_row.recorded_at:
        vehicle.last_seen_at = pass_row.recorded_at
    session.add(
        PassVehicle(
            pass_id=pass_row.id,
            position=position,
            vehicle_id=vehicle.id,
            vehicle_type=vehicle_type,
            orientation=declared.get("orientation") or "unknown",
            axles=declared.get("axles"),
        )
    )
    session.flush()
    return vehicle.id


def _wheel_for(session: Session, vehicle_id: int, axle: int, side: str) -> int:
    _insert_ignore(session, Wheel.__table__, {"vehicle_id": vehicle_id, "axle": axle, "side": side})
    wheel_id = session.scalar(
        select(Wheel.id).where(
            Wheel.vehicle_id == vehicle_id, Wheel.axle == axle, Wheel.side == side
        )
    )
    assert wheel_id is not None
    return wheel_id


def _store_assessments(
    session: Session, pass_row: Pass, job_id: int, rows: Sequence[dict[str, Any]], now: Any
) -> list[tuple[int, dict[str, Any]]]:
    """Store a job's rows as the pass's current assessments (earlier jobs' rows are kept, no
    longer current); the ``(wheel_id, row)`` readings for the alarms, empty if a newer job of the
    pass already stored its own."""
    newer = session.scalar(
        select(Assessment.id)
        .where(Assessment.pass_id == pass_row.id, Assessment.job_id > job_id)
        .limit(1)
    )
    current = newer is None
    if current:
        session.execute(
            update(Assessment)
            .where(Assessment.pass_id == pass_row.id, Assessment.job_id < job_id)
            .values(current=False)
        )
    readings: list[tuple[int, dict[str, Any]]] = []
    vehicles: dict[int, int] = {}
    for row in rows:
        position = int(row["vehicle"])
        if position not in vehicles:
            vehicles[position] = _vehicle_for(
                session, pass_row, position, row.get("vehicle_id"), now
            )
        wheel_id = _wheel_for(session, vehicles[position], int(row["axle"]), str(row["side"]))
        session.add(
            Assessment(
                pass_id=pass_row.id,
                job_id=job_id,
                wheel_id=wheel_id,
                created_at=now,
                current=current,
                **row,
            )
        )
        readings.append((wheel_id, row))
    session.flush()
    return readings if current else []


PASS_HEALTH_FIELDS = [name for name in PASS_FIELDS if name not in COUNTED_PASS_FIELDS]


def _status_word(session: Session, station_id: str, window: int) -> str:
    found = channel_status(session, station_id, window)
    return found[0] if found else "ok"


def _store_health(
    session: Session, pass_row: Pass, job_id: int, health: dict[str, Any], now: Any
) -> bool:
    """The pass's health as this job found it, unless a newer job's is stored already (False)."""
    stored = session.scalars(select(PassHealth).where(PassHealth.pass_id == pass_row.id)).first()
    if stored is not None:
        if stored.job_id > job_id:
            return False
        session.delete(stored)
        session.execute(delete(ChannelHealthRow).where(ChannelHealthRow.pass_id == pass_row.id))
        session.flush()
    channels = list(health.get("channels") or [])
    session.add(
        PassHealth(
            pass_id=pass_row.id,
            job_id=job_id,
            station_id=pass_row.station_id,
            recorded_at=pass_row.recorded_at,
            channels=len(channels),
            working_channels=sum(1 for c in channels if c.get("working")),
            created_at=now,
            **{name: health.get(name) for name in PASS_HEALTH_FIELDS},
        )
    )
    for channel in channels:
        session.add(
            ChannelHealthRow(pass_id=pass_row.id, **{k: channel.get(k) for k in CHANNEL_FIELDS})
        )
    session.flush()
    return True


def retry(session: Session, job: Job) -> None:
    """Queue a failed job again (its pass too), clearing the error; not committed."""
    if job.status != "failed":
        raise ValueError(f"job {job.id} is {job.status}; only a failed job can be retried")
    job.status = "queued"
    job.attempts = 0
    job.error_code = job.error_message = None
    job.run_after = utcnow()
    job.finished_at = None
    pass_row = session.get(Pass, job.pass_id)
    if pass_row is not None:
        pass_row.status = "queued"
        pass_row.error_code = pass_row.error_message = None
        pass_row.processed_at = None
