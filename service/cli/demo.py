"""``scalewatch serve --demo``: on first start (no pass stored yet), ingest the shipped demo passes.

The demo passes (``service/demo_data/*.mcap``, package data) are small virtual-station passes
of the shipped scenarios' kind, each train with one scaled wheel: a loaded freight train
(1.2 mm scale), a passenger train behind a locomotive (0.7 mm scale) and two freight wagons
(1 mm scale), at station ``LT-SIM-001`` on 2025-03-01. Synthesising them with the station
(``scalewatch synth``) takes minutes, so they ship ready-made.

They go through the normal upload path (:func:`service.pipeline.ingest.ingest`: validation, durable
storage, a queued assessment job each), uploaded by an ``ingest`` key named ``demo``; the worker
(embedded in ``serve`` on SQLite, else ``scalewatch worker``) assesses them, so that the trains,
their alarms and speed restrictions appear within a minute of the first start. On a database
that already holds a pass, nothing is done.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from sqlalchemy import func, select

from service.settings import Settings

DEMO_KEY_NAME = "demo"


class DemoUnavailable(Exception):
    """The demo cannot be seeded (nothing to seed from, or already seeded)."""


def demo_passes() -> list[Path]:
    """The shipped demo passes, in upload order."""
    folder = Path(str(resources.files("service") / "demo_data"))
    return sorted(folder.glob("*.mcap"))


def seed(settings: Settings) -> str:
    """Ingest the demo passes once (empty database); a line saying what was done."""
    from service.api.auth import create_key
    from service.pipeline.ingest import Principal, ingest
    from service.store import storage
    from service.store.db import make_engine, make_sessionmaker
    from service.store.models import Pass

    paths = demo_passes()
    if not paths:
        raise DemoUnavailable("no demo passes are installed (service/demo_data/*.mcap)")
    engine = make_engine(settings.resolved_database_url)
    try:
        sessions = make_sessionmaker(engine)
        with sessions() as session:
            if session.scalar(select(func.count()).select_from(Pass)):
                raise DemoUnavailable("the database already holds passes; no demo data added")
            key_row, _ = create_key(session, "ingest", DEMO_KEY_NAME)
            principal = Principal(key_id=key_row.id, role=key_row.role)
        accepted = 0
        for path in paths:
            with path.open("rb") as source:
                spooled = storage.spool_stream(
                    source, settings.tmp_dir, settings.max_upload_bytes, path.name
                )
            outcome = ingest(sessions, settings, spooled, "mcap", principal, None, None)
            accepted += not outcome.duplicate
    finally:
        engine.dispose()
    return (
        f"scalewatch serve: --demo: {accepted} demo passes queued for assessment "
        f"({', '.join(p.stem for p in paths)})"
    )
