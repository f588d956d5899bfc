"""Helpers of the maintenance and integrator tests: servers, uploads, and stored assessments.

The assessments are stored through the service's own storage path
(:func:`service.pipeline.jobs.complete`, as the worker does), with rows in the shape of the
assessor's contract (``assess_pass``): the service is tested, not an assessment. Everything else
goes over real HTTP to ``scalewatch serve``.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import uuid
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

from sqlalchemy import select, update
from sqlalchemy.orm import Session, sessionmaker

from detector.records import Vehicle as ConsistVehicle
from service.pipeline import jobs
from service.store.db import make_engine, make_sessionmaker, utcnow
from service.store.models import ASSESSMENT_FIELDS, Job
from tests.service_helpers import Response, Server, role_keys, station_pass
from tests.test_recording import mcap_bytes

ROLES = ("read", "ingest", "maintenance", "admin")


@dataclass
class Fleet:
    """A ``scalewatch serve`` (no embedded worker), a key of every role, its database."""

    server: Server
    keys: dict[str, str]
    kind: str
    sessions: sessionmaker[Session]

    def get(self, path: str, role: str = "read", **kwargs: Any) -> Response:
        return self.server.get(path, self.keys[role], **kwargs)

    def post(self, path: str, body: Any = None, role: str = "maintenance") -> Response:
        data = json.dumps(body).encode() if body is not None else None
        headers = {"Content-Type": "application/json"} if body is not None else {}
        return self.server.request("POST", path, data, key=self.keys[role], headers=headers)

    def upload_pass(
        self,
        station: str,
        vehicles: Sequence[tuple[str | None, str]],
        start: datetime,
        seed: int | None = None,
    ) -> dict[str, Any]:
        """Upload a small valid pass whose consist is ``vehicles`` ((id, type), …)."""
        p = station_pass(station, seed=seed or uuid.uuid4().int % 100_000, start=start)
        consist = tuple(
            ConsistVehicle(vehicle_id=vid, vehicle_type=vt, orientation="a_end_leading", axles=2)
            for vid, vt in vehicles
        )
        p = dataclasses.replace(p, metadata=p.metadata.model_copy(update={"consist": consist}))
        answer = self.server.upload(mcap_bytes(p), self.keys["ingest"])
        assert answer.status == 202, answer.body
        return answer.json()  # type: ignore[no-any-return]

    def store(self, job_id: int, rows: Sequence[dict[str, Any]]) -> bool:
        """Take the lease of this job and complete it with ``rows`` (the worker's path)."""
        return jobs.complete(self.sessions, take(self.sessions, job_id), rows, 0.01)

    def record(
        self,
        station: str,
        vehicles: Sequence[tuple[str | None, str]],
        start: datetime,
        rows: Sequence[dict[str, Any]],
    ) -> dict[str, Any]:
        """Upload a pass and store its assessment: the pass as uploaded."""
        accepted = self.upload_pass(station, vehicles, start)
        assert self.store(accepted["job_id"], rows)
        return accepted


def take(sessions: sessionmaker[Session], job_id: int) -> jobs.Claim:
    """Hold a given queued job as a worker would after claiming it."""
    token = uuid.uuid4().hex
    now = utcnow()
    with sessions() as session:
        taken = session.execute(
            update(Job)
            .where(Job.id == job_id, Job.status == "queued")
            .values(
                status="running",
                lease_owner="test",
                lease_token=token,
                lease_expires_at=now + timedelta(seconds=120),
                heartbeat_at=now,
                attempts=Job.attempts + 1,
                started_at=now,
            )
        )
        assert taken.rowcount == 1, f"job {job_id} is not queued"  # type: ignore[attr-defined]
        pass_id = session.scalar(select(Job.pass_id).where(Job.id == job_id))
        session.commit()
    assert pass_id is not None
    return jobs.Claim(job_id=job_id, pass_id=pass_id, token=token, attempt=1)


def wheel(
    axle: int,
    side: str,
    level: str = "ok",
    height_mm: float | None = 0.0,
    *,
    vehicle: int = 1,
    vehicle_id: str | None = None,
    speed_limit_kmh: float | None = None,
    defect: str | None = None,
) -> dict[str, Any]:
    """One wheel's row in the shape of ``assess_pass``'s contract."""
    base = dict.fromkeys(ASSESSMENT_FIELDS)
    interval = None if height_mm is None else [max(height_mm - 0.05, 0.0), height_mm + 0.05]
    return base | {
        "vehicle": vehicle,
        "vehicle_id": vehicle_id,
        "axle": axle,
        "side": side,
        "defect": defect or ("healthy" if level == "ok" else "scale"),
        "height_mm": height_mm,
        "height_interval_mm": interval,
        "p_exceeds": {"0.5": 1.0 if level == "exceeds" else 0.0},
        "level": level,
        "speed_limit_kmh": speed_limit_kmh,
        "rule": "table" if speed_limit_kmh is not None else None,
        "policy_version": "default@test",
        "library_version": "lib-test",
        "residual": 0.05,
        "static_load_kn": 60.0,
        "speed_kmh": 60.0,
        "peak_pad_force_kn": 70.0,
        "impact_force_kn": 90.0,
        "dynamic_ratio": 1.5,
        "reason": None if level != "unknown" else "unclassified impact",
        "signature": [0.1, 0.5, 1.0],
        "best_match": [0.1, 0.5, 0.9],
    }


def parse_csv(response: Response) -> list[dict[str, str]]:
    assert response.status == 200, response.body
    assert response.headers["content-type"].startswith("text/csv"), response.headers
    return list(csv.DictReader(io.StringIO(response.body.decode())))


def start_fleet(kind: str, root: Path, database_url: str, **settings: object) -> Fleet:
    data_dir = root / "data"
    if kind == "sqlite":
        database_url = f"sqlite:///{data_dir / 'scalewatch.db'}"
    server = Server(
        data_dir,
        database_url,
        settings={
            "embedded_worker": False,
            "worker_poll_s": 0.1,
            "webhook_retry_base_s": 0.3,
            "webhook_timeout_s": 2,
            # the tests' receivers listen on the loopback: the operator's allow-list admits it
            "webhook_allow_http": True,
            "webhook_allow": "127.0.0.1",
            "max_upload_bytes": 8_000_000,  # a virtual-station pass as JSON (/assess)
            "max_pass_duration_s": 10,
            "cors_origins": "https://dash.example.org",
            **settings,
        },
    )
    server.start()
    keys = role_keys(server, ("read", "ingest", "maintenance"))
    engine = make_engine(server.env["SCALEWATCH_DATABASE_URL"])
    return Fleet(server, keys, kind, make_sessionmaker(engine))


def now() -> datetime:
    return datetime.now(UTC)
