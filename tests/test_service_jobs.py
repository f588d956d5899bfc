"""The job queue on SQLite and PostgreSQL: claims, leases, crashes, idempotent completion.

These tests drive :mod:`service.pipeline.jobs` directly on a migrated database (a fresh one per
test). The rows handed to ``complete`` are plain data in the shape of the assessor's contract (the
queue stores them; it does not assess), so that storage idempotency is checked without the detector.
"""

from __future__ import annotations

import threading
import time
import uuid
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
from sqlalchemy import func, select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session, sessionmaker

from service.pipeline import jobs
from service.store.db import make_engine, make_sessionmaker, utcnow
from service.store.migrate import upgrade
from service.store.models import ASSESSMENT_FIELDS, Assessment, Job, Pass, Station, Vehicle, Wheel


@pytest.fixture(params=["sqlite", "postgresql"])
def sessions(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[sessionmaker[Session]]:
    if request.param == "sqlite":
        url = f"sqlite:///{tmp_path / 'jobs.db'}"
    else:
        factory: Callable[[], str] = request.getfixturevalue("postgres_database")
        url = factory()
    upgrade(url)
    engine = make_engine(url)
    yield make_sessionmaker(engine)
    engine.dispose()


def new_pass(sessions: sessionmaker[Session], *, max_attempts: int = 3) -> tuple[int, int]:
    """A stored pass with a queued job: (pass id, job id)."""
    with sessions() as session:
        if session.get(Station, "Q-1") is None:
            session.add(Station(id="Q-1"))
            session.flush()
        row = Pass(
            station_id="Q-1",
            recorded_at=utcnow(),
            start_time_ns=0,
            direction="increasing",
            consist=[{"vehicle_id": "UIC-1", "vehicle_type": "freight", "orientation": "unknown"}],
            sha256=uuid.uuid4().hex * 2,
            size_bytes=1,
            raw_format="mcap",
            raw_path="raw/x.mcap",
            duration_s=1.0,
            sample_rate_hz=10_000.0,
            n_sensors=2,
        )
        session.add(row)
        session.flush()
        job = jobs.enqueue(session, row.id, max_attempts=max_attempts)
        session.commit()
        return row.id, job.id


def wheel_rows() -> list[dict[str, Any]]:
    """Two wheels in the shape of ``assess_pass``'s rows."""
    base = dict.fromkeys(ASSESSMENT_FIELDS)
    return [
        base
        | {
            "vehicle": 1,
            "vehicle_id": "UIC-1",
            "axle": 1,
            "side": side,
            "defect": "healthy",
            "level": "ok",
        }
        for side in ("left", "right")
    ]


def count(sessions: sessionmaker[Session], model: Any, **where: Any) -> int:
    with sessions() as session:
        query = select(func.count()).select_from(model).filter_by(**where)
        return int(session.scalar(query) or 0)


def test_a_claimed_job_is_taken_up_again_when_its_lease_expires(
    sessions: sessionmaker[Session],
) -> None:
    pass_id, job_id = new_pass(sessions)
    first = jobs.claim(sessions, "worker-a", lease_s=0.5)
    assert first is not None and (first.job_id, first.attempt) == (job_id, 1)
    assert jobs.claim(sessions, "worker-b", lease_s=0.5) is None  # held
    with sessions() as session:
        assert session.get(Pass, pass_id).status == "processing"  # type: ignore[union-attr]
    time.sleep(0.6)  # worker-a died: no heartbeat
    second = jobs.claim(sessions, "worker-b", lease_s=30)
    assert second is not None and (second.job_id, second.attempt) == (job_id, 2)
    assert second.token != first.token
    assert not jobs.heartbeat(sessions, first, 30)
    assert not jobs.complete(sessions, first, wheel_rows())
    assert not jobs.fail(sessions, first, "x", "y")
    assert jobs.heartbeat(sessions, second, 30)
    assert jobs.complete(sessions, second, wheel_rows())
    assert not jobs.complete(sessions, second, wheel_rows())  # completed twice: no effect
    assert count(sessions, Assessment, job_id=job_id) == 2
    with sessions() as session:
        job = session.get(Job, job_id)
        row = session.get(Pass, pass_id)
        assert job is not None and row is not None
        assert job.status == "succeeded" and job.lease_token is None
        assert row.status == "processed" and row.processed_at is not None


def test_a_heartbeat_keeps_the_lease(sessions: sessionmaker[Session]) -> None:
    new_pass(sessions)
    held = jobs.claim(sessions, "worker-a", lease_s=0.4)
    assert held is not None
    for _ in range(4):
        time.sleep(0.2)
        assert jobs.heartbeat(sessions, held, 0.4)
    assert jobs.claim(sessions, "worker-b", lease_s=0.4) is None


def test_a_job_whose_worker_always_dies_fails_as_worker_lost(
    sessions: sessionmaker[Session],
) -> None:
    pass_id, job_id = new_pass(sessions, max_attempts=2)
    for _ in range(2):
        assert jobs.claim(sessions, "w", lease_s=0.1) is not None
        time.sleep(0.15)
    assert jobs.claim(sessions, "w", lease_s=0.1) is None
    with sessions() as session:
        job = session.get(Job, job_id)
        row = session.get(Pass, pass_id)
        assert job is not None and row is not None
        assert (job.status, job.error_code, job.attempts) == ("failed", "worker_lost", 2)
        assert (row.status, row.error_code) == ("failed", "worker_lost")


def test_a_failed_job_keeps_its_error_until_retried(sessions: sessionmaker[Session]) -> None:
    pass_id, job_id = new_pass(sessions)
    held = jobs.claim(sessions, "w", lease_s=30)
    assert held is not None
    assert jobs.fail(sessions, held, "assessor_error", "ValueError: no axle")
    with sessions() as session:
        job = session.get(Job, job_id)
        assert job is not None
        assert (job.status, job.error_code, job.error_message) == (
            "failed",
            "assessor_error",
            "ValueError: no axle",
        )
        assert session.get(Pass, pass_id).error_code == "assessor_error"  # type: ignore[union-attr]
        jobs.retry(session, job)
        session.commit()
        with pytest.raises(ValueError, match="only a failed job"):
            jobs.retry(session, job)
    again = jobs.claim(sessions, "w", lease_s=30)
    assert again is not None and again.job_id == job_id and again.attempt == 1


def test_many_workers_take_each_job_exactly_once(sessions: sessionmaker[Session]) -> None:
    expected = sorted(new_pass(sessions)[1] for _ in range(12))
    taken: list[int] = []
    lock = threading.Lock()

    def work(name: str) -> None:
        while (held := jobs.claim(sessions, name, lease_s=30)) is not None:
            with lock:
                taken.append(held.job_id)

    threads = [threading.Thread(target=work, args=(f"w{i}",)) for i in range(6)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert sorted(taken) == expected


def test_a_vehicle_with_an_id_keeps_its_wheels_across_passes(
    sessions: sessionmaker[Session],
) -> None:
    for _ in range(2):
        new_pass(sessions)
        held = jobs.claim(sessions, "w", lease_s=30)
        assert held is not None and jobs.complete(sessions, held, wheel_rows())
    assert count(sessions, Vehicle, external_id="UIC-1") == 1
    assert count(sessions, Wheel) == 2
    assert count(sessions, Assessment) == 4


def test_the_database_refuses_two_assessments_of_a_wheel_by_one_job(
    sessions: sessionmaker[Session],
) -> None:
    new_pass(sessions)
    held = jobs.claim(sessions, "w", lease_s=30)
    assert held is not None and jobs.complete(sessions, held, wheel_rows())
    with sessions() as session:
        first = session.scalars(select(Assessment)).first()
        assert first is not None
        copy = {name: getattr(first, name) for name in ASSESSMENT_FIELDS}
        session.add(
            Assessment(pass_id=first.pass_id, job_id=first.job_id, wheel_id=first.wheel_id, **copy)
        )
        with pytest.raises(IntegrityError):
            session.commit()
