"""Bring the database to the newest schema: wait until it answers, then ``alembic upgrade head``.

This is the prestart step of ``scalewatch serve``, ``scalewatch worker`` and ``scalewatch keys``
(as the full-stack-fastapi-template does it). On PostgreSQL the upgrade holds an advisory lock,
so that an API and a worker starting together do not migrate at the same time.
"""

from __future__ import annotations

import time
from pathlib import Path

from alembic import command
from alembic.config import Config
from alembic.runtime.migration import MigrationContext
from alembic.script import ScriptDirectory
from sqlalchemy import text
from sqlalchemy.engine import Connection, Engine

from service.store.db import make_engine

ROOT = Path(__file__).resolve().parents[2]
MIGRATION_LOCK = 7_310_417_112
"""PostgreSQL advisory lock key held while migrating."""


def alembic_config(url: str | None = None) -> Config:
    """The Alembic configuration of the repository (``alembic.ini``), for ``url``."""
    config = Config(str(ROOT / "alembic.ini"))
    config.set_main_option("script_location", str(ROOT / "migrations"))
    if url is not None:
        config.set_main_option("sqlalchemy.url", url.replace("%", "%%"))
    return config


def head_revision() -> str | None:
    """The newest revision of the migration scripts."""
    return ScriptDirectory.from_config(alembic_config()).get_current_head()


def current_revision(connection: Connection) -> str | None:
    """The revision the database is at (None: not migrated)."""
    return MigrationContext.configure(connection).get_current_revision()


def wait_for_database(engine: Engine, timeout_s: float) -> None:
    """Return once the database answers ``SELECT 1``; raise the last error after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            with engine.connect() as conn:
                conn.execute(text("SELECT 1"))
            return
        except Exception:
            if time.monotonic() >= deadline:
                raise
            time.sleep(0.5)


def upgrade(url: str, *, wait_s: float = 0.0) -> None:
    """Wait for the database (up to ``wait_s``) and upgrade it to the newest revision."""
    engine = make_engine(url)
    try:
        wait_for_database(engine, wait_s)
        with engine.connect() as conn:
            if conn.dialect.name == "postgresql":
                conn.execute(text("SELECT pg_advisory_lock(:k)"), {"k": MIGRATION_LOCK})
                conn.commit()
            try:
                config = alembic_config(url)
                config.attributes["connection"] = conn
                command.upgrade(config, "head")
                conn.commit()
            finally:
                if conn.dialect.name == "postgresql":
                    conn.execute(text("SELECT pg_advisory_unlock(:k)"), {"k": MIGRATION_LOCK})
                    conn.commit()
    finally:
        engine.dispose()
