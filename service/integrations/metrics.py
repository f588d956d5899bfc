"""``/metrics``: the service in the Prometheus text format (``prometheus_client``).

Counted in the API process: passes ingested (``accepted``, ``duplicate``) and rejected, by
reason (the reader's error code, ``too_large``, ``unsupported_media_type``, …), requests refused
by the rate limit. Read from the database at each scrape, so that they hold across the API and
every worker: the queue depth (jobs queued and running), the processing time histogram of
finished jobs, alarms by level and state, webhook deliveries by status and failed attempts, and
per station: the age of its newest pass (recorded or received), and from its newest assessed pass
the pad-load channels it has and those working, and each rail's noise floor.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

from prometheus_client import CollectorRegistry, Counter
from prometheus_client.core import (
    CounterMetricFamily,
    GaugeMetricFamily,
    HistogramMetricFamily,
    Metric,
)
from sqlalchemy import case, func, select
from sqlalchemy.orm import Session, sessionmaker

from service.store.db import utcnow
from service.store.models import (
    ALARM_STATES,
    LEVELS,
    Alarm,
    Job,
    Pass,
    PassHealth,
    Station,
    WebhookDelivery,
)

PROCESSING_BUCKETS_S = (0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0, 30.0, 60.0, 120.0, 300.0)


class DatabaseCollector:
    """Metrics read from the database at each scrape."""

    def __init__(self, sessions: sessionmaker[Session]) -> None:
        self.sessions = sessions

    def describe(self) -> list[Metric]:
        return []

    def collect(self) -> Iterator[Metric]:
        with self.sessions() as session:
            yield from self._queue(session)
            yield self._processing(session)
            yield self._alarms(session)
            yield from self._webhooks(session)
            yield from self._stations(session)

    def _queue(self, session: Session) -> Iterator[Metric]:
        depth = GaugeMetricFamily(
            "scalewatch_queue_depth",
            "assessment jobs waiting or being worked on",
            labels=["status"],
        )
        counts = dict(
            session.execute(
                select(Job.status, func.count())
                .where(Job.status.in_(("queued", "running")))
                .group_by(Job.status)
            ).all()
        )
        for name in ("queued", "running"):
            depth.add_metric([name], float(counts.get(name, 0)))
        yield depth

    def _processing(self, session: Session) -> Metric:
        columns: list[Any] = [
            func.sum(case((Job.duration_s <= b, 1), else_=0)) for b in PROCESSING_BUCKETS_S
        ]
        row = session.execute(
            select(func.count(), func.sum(Job.duration_s), *columns).where(
                Job.status.in_(("succeeded", "failed")), Job.duration_s.is_not(None)
            )
        ).one()
        total, seconds = int(row[0] or 0), float(row[1] or 0.0)
        buckets = [
            (str(b), float(n or 0)) for b, n in zip(PROCESSING_BUCKETS_S, row[2:], strict=True)
        ]
        buckets.append(("+Inf", float(total)))
        family = HistogramMetricFamily(
            "scalewatch_job_processing_seconds", "processing time of finished assessment jobs"
        )
        family.add_metric([], buckets, seconds)
        return family

    def _alarms(self, session: Session) -> Metric:
        family = GaugeMetricFamily(
            "scalewatch_alarms", "alarms by current level and state", labels=["level", "state"]
        )
        counts = {
            (level, state): n
            for level, state, n in session.execute(
                select(Alarm.level, Alarm.state, func.count()).group_by(Alarm.level, Alarm.state)
            ).all()
        }
        for level in LEVELS:
            for state in ALARM_STATES:
                family.add_metric([level, state], float(counts.get((level, state), 0)))
        return family

    def _webhooks(self, session: Session) -> Iterator[Metric]:
        family = GaugeMetricFamily(
            "scalewatch_webhook_deliveries", "webhook deliveries by status", labels=["status"]
        )
        counts = dict(
            session.execute(
                select(WebhookDelivery.status, func.count()).group_by(WebhookDelivery.status)
            ).all()
        )
        for name in ("pending", "delivered", "failed"):
            family.add_metric([name], float(counts.get(name, 0)))
        yield family
        attempts = session.execute(
            select(
                func.sum(WebhookDelivery.attempts),
                func.sum(case((WebhookDelivery.status == "delivered", 1), else_=0)),
            )
        ).one()
        failed = float((attempts[0] or 0) - (attempts[1] or 0))
        counter = CounterMetricFamily(
            "scalewatch_webhook_failed_attempts",
            "webhook delivery attempts that got no 2xx (receiver down, error, timeout)",
        )
        counter.add_metric([], failed)
        yield counter

    def _stations(self, session: Session) -> Iterator[Metric]:
        now = utcnow()
        age = GaugeMetricFamily(
            "scalewatch_station_last_pass_age_seconds",
            "seconds since the station's newest pass was recorded or received",
            labels=["station"],
        )
        total = GaugeMetricFamily(
            "scalewatch_station_channels",
            "pad-load channels of the station's newest assessed pass",
            labels=["station"],
        )
        working = GaugeMetricFamily(
            "scalewatch_station_working_channels",
            "channels of the station's newest assessed pass that judged impacts (used, neither "
            "noisy nor low in response)",
            labels=["station"],
        )
        noise = GaugeMetricFamily(
            "scalewatch_station_noise_floor_newtons",
            "each rail's noise floor of the dynamic part in the station's newest assessed pass",
            labels=["station", "rail"],
        )
        received = dict(
            session.execute(
                select(Pass.station_id, func.max(Pass.created_at)).group_by(Pass.station_id)
            ).all()
        )
        for station_id, last_pass_at in session.execute(
            select(Station.id, Station.last_pass_at).order_by(Station.id)
        ).all():
            times = [t for t in (last_pass_at, received.get(station_id)) if t is not None]
            if times:
                age.add_metric([station_id], max(0.0, (now - max(times)).total_seconds()))
        newest = (
            select(PassHealth.station_id, func.max(PassHealth.recorded_at).label("at"))
            .group_by(PassHealth.station_id)
            .subquery()
        )
        seen: set[str] = set()
        for row in session.execute(
            select(
                PassHealth.station_id,
                PassHealth.channels,
                PassHealth.working_channels,
                PassHealth.noise_floor_n,
            )
            .join(
                newest,
                (newest.c.station_id == PassHealth.station_id)
                & (newest.c.at == PassHealth.recorded_at),
            )
            .order_by(PassHealth.station_id, PassHealth.pass_id.desc())
        ).all():
            if row.station_id in seen:
                continue
            seen.add(row.station_id)
            total.add_metric([row.station_id], float(row.channels))
            working.add_metric([row.station_id], float(row.working_channels))
            for rail, floor in sorted((row.noise_floor_n or {}).items()):
                if floor is not None:
                    noise.add_metric([row.station_id, rail], float(floor))
        yield from (age, total, working, noise)


class Metrics:
    """The registry of one API process and its counters."""

    def __init__(self, sessions: sessionmaker[Session]) -> None:
        self.registry = CollectorRegistry()
        self.ingested = Counter(
            "scalewatch_passes_ingested",
            "uploads stored (accepted) or answered with a pass already stored (duplicate)",
            ["result"],
            registry=self.registry,
        )
        self.rejected = Counter(
            "scalewatch_passes_rejected",
            "uploads refused, by reason (the error code)",
            ["reason"],
            registry=self.registry,
        )
        self.rate_limited = Counter(
            "scalewatch_requests_rate_limited",
            "requests refused by a key's rate limit (429)",
            registry=self.registry,
        )
        self.registry.register(DatabaseCollector(sessions))
