"""The worker: takes assessment jobs from the database and runs the detector on them.

``scalewatch worker`` runs one in its own process (several may run, on several machines that share
the database and the data directory); ``scalewatch serve`` runs one in a thread on the embedded
default (SQLite). Each job: read the pass's raw file, assess it (:mod:`service.pipeline.assessor`)
while a heartbeat thread renews the lease, then store the result or the error
(:mod:`service.pipeline.jobs`).
"""

from __future__ import annotations

import logging
import os
import socket
import threading
import time
from pathlib import Path

from detector.errors import RecordingError
from detector.passes import Pass as RecordedPass
from service.integrations import webhooks
from service.pipeline import jobs
from service.pipeline.assessor import Assessed, AssessmentFailed, assess_with_health, warm_up
from service.pipeline.ingest import read_recording
from service.settings import Settings
from service.store.db import make_engine, make_sessionmaker
from service.store.models import Pass

log = logging.getLogger("scalewatch.worker")


def load_recording(data_dir: Path, pass_row: Pass, max_duration_s: float) -> RecordedPass:
    """Read a stored pass back from its raw file (RecordingError, or OSError if it is gone)."""
    return read_recording(data_dir / pass_row.raw_path, pass_row.raw_format, max_duration_s)


class Worker:
    """Takes jobs one at a time; ``run`` loops until ``stop`` is set."""

    def __init__(self, settings: Settings, name: str | None = None) -> None:
        self.settings = settings
        self.engine = make_engine(settings.resolved_database_url)
        self.sessions = make_sessionmaker(self.engine)
        self.name = name or f"{socket.gethostname()}:{os.getpid()}:{threading.get_ident()}"
        self.wake = threading.Event()

    def close(self) -> None:
        self.engine.dispose()

    def run_once(self) -> bool:
        """Claim and process one job; False if there was none."""
        claim = jobs.claim(self.sessions, self.name, self.settings.job_lease_s)
        if claim is None:
            return False
        log.info("job %d (pass %d): attempt %d", claim.job_id, claim.pass_id, claim.attempt)
        self._process(claim)
        return True

    def drain(self) -> int:
        """Process jobs until none is ready, then send the webhook deliveries that are due;
        the number of jobs processed."""
        count = 0
        while self.run_once():
            count += 1
        self.deliver_once()
        return count

    def deliver_once(self) -> int:
        """Send the webhook deliveries that are due (:mod:`service.integrations.webhooks`)."""
        s = self.settings
        return webhooks.deliver_due(
            self.sessions,
            timeout_s=s.webhook_timeout_s,
            retry_base_s=s.webhook_retry_base_s,
            max_attempts=s.webhook_max_attempts,
            policy=s.webhook_policy,
        )

    def deliver(self, stop: threading.Event) -> None:
        """Send webhook deliveries until ``stop`` is set (its own thread: a receiver that is
        down or slow never holds up the jobs)."""
        while not stop.is_set():
            try:
                sent = self.deliver_once()
            except Exception:
                log.exception("worker: cannot send webhook deliveries")
                sent = 0
            if not sent:
                stop.wait(min(self.settings.worker_poll_s, 1.0))

    def run(self, stop: threading.Event) -> None:
        """Process jobs until ``stop`` is set; when idle, wait ``worker_poll_s`` or a wake-up.
        Webhook deliveries go out from a second thread meanwhile."""
        sender = threading.Thread(
            target=self.deliver, args=(stop,), name="scalewatch-webhooks", daemon=True
        )
        sender.start()
        took = warm_up()
        if took is not None:
            log.info("worker %s ready (detector and library loaded in %.1f s)", self.name, took)
        try:
            self._jobs(stop)
        finally:
            stop.set()
            sender.join(timeout=self.settings.webhook_timeout_s + 5)

    def _jobs(self, stop: threading.Event) -> None:
        while not stop.is_set():
            try:
                busy = self.run_once()
            except Exception:
                log.exception("worker: cannot take a job (database unreachable?)")
                busy = False
            else:
                self._beat()
            if not busy:
                self.wake.wait(self.settings.worker_poll_s)
                self.wake.clear()

    def _beat(self) -> None:
        """Touch the heartbeat file (``worker_heartbeat_file``): the loop turned and the
        database answered."""
        path = self.settings.worker_heartbeat_file
        if path is not None:
            try:
                path.touch()
            except OSError:
                log.warning("worker: cannot touch the heartbeat file %s", path, exc_info=True)

    def _process(self, claim: jobs.Claim) -> None:
        lease_s = self.settings.job_lease_s
        lost = threading.Event()
        done = threading.Event()

        def beat() -> None:
            while not done.wait(lease_s / 3):
                try:
                    if not jobs.heartbeat(self.sessions, claim, lease_s):
                        lost.set()
                        return
                    self._beat()  # a long job keeps the worker healthy while its lease holds
                except Exception:
                    log.warning("job %d: heartbeat failed", claim.job_id, exc_info=True)

        heart = threading.Thread(target=beat, name=f"heartbeat-{claim.job_id}", daemon=True)
        heart.start()
        started = time.monotonic()
        try:
            code, message, assessed = self._assess(claim)
        finally:
            done.set()
            heart.join()
        if lost.is_set():
            log.warning("job %d: lease lost to another worker; result dropped", claim.job_id)
            return
        if assessed is not None:
            stored = jobs.complete(
                self.sessions,
                claim,
                assessed.rows,
                time.monotonic() - started,
                health=assessed.health,
                station_window=self.settings.station_health_passes,
            )
            log.info(
                "job %d: %s, %d wheels in %.2f s",
                claim.job_id,
                "done" if stored else "already done elsewhere",
                len(assessed.rows),
                time.monotonic() - started,
            )
        else:
            assert code is not None and message is not None
            jobs.fail(self.sessions, claim, code, message, time.monotonic() - started)
            log.warning("job %d failed: %s: %s", claim.job_id, code, message)

    def _assess(self, claim: jobs.Claim) -> tuple[str | None, str | None, Assessed | None]:
        with self.sessions() as session:
            pass_row = session.get(Pass, claim.pass_id)
        if pass_row is None:
            return "pass_missing", f"pass {claim.pass_id} no longer exists", None
        try:
            recording = load_recording(
                self.settings.data_dir, pass_row, self.settings.max_pass_duration_s
            )
        except FileNotFoundError:
            return "raw_missing", f"the raw file {pass_row.raw_path} is missing", None
        except OSError as exc:
            return "raw_unreadable", f"the raw file {pass_row.raw_path}: {exc.strerror}", None
        except RecordingError as exc:
            return exc.code.value, exc.message, None
        try:
            return None, None, assess_with_health(recording)
        except AssessmentFailed as exc:
            return exc.code, exc.message, None


class WorkerThread:
    """A worker in a thread of the API process (the embedded default)."""

    def __init__(self, settings: Settings) -> None:
        self.worker = Worker(settings)
        self.stop = threading.Event()
        self.thread = threading.Thread(
            target=self.worker.run, args=(self.stop,), name="scalewatch-worker", daemon=True
        )

    def start(self) -> None:
        self.thread.start()

    def notify(self) -> None:
        """Wake the worker now (a job was queued)."""
        self.worker.wake.set()

    def close(self) -> None:
        self.stop.set()
        self.worker.wake.set()
        self.thread.join(timeout=30)
        self.worker.close()
