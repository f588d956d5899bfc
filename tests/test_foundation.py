"""Foundation: settings, database engines, Alembic on SQLite and PostgreSQL, compose file."""

from __future__ import annotations

import re
from datetime import UTC, datetime, timedelta, timezone
from pathlib import Path

import pytest
import yaml
from alembic import command
from alembic.autogenerate import compare_metadata
from alembic.config import Config
from alembic.runtime.migration import MigrationContext
from sqlalchemy import inspect, select, text

import service.store.models  # noqa: F401  (the tables, on Base.metadata)
from service.settings import Settings
from service.store.db import NAMING_CONVENTION, Base, make_engine

ROOT = Path(__file__).resolve().parents[1]


def _alembic(url: str) -> Config:
    config = Config(str(ROOT / "alembic.ini"))
    config.set_main_option("sqlalchemy.url", url)
    return config


def test_settings_default_to_sqlite_in_the_data_dir(
    data_dir: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("SCALEWATCH_DATA_DIR", str(data_dir))
    monkeypatch.delenv("SCALEWATCH_DATABASE_URL", raising=False)
    settings = Settings()
    assert settings.data_dir == data_dir
    assert settings.resolved_database_url == f"sqlite:///{data_dir / 'scalewatch.db'}"
    monkeypatch.setenv("SCALEWATCH_DATABASE_URL", "postgresql://u@h/db")
    assert Settings().resolved_database_url == "postgresql://u@h/db"


def test_sqlite_engine_uses_wal_foreign_keys_and_busy_timeout(sqlite_url: str) -> None:
    engine = make_engine(sqlite_url)
    with engine.connect() as conn:
        assert conn.execute(text("PRAGMA journal_mode")).scalar() == "wal"
        assert conn.execute(text("PRAGMA foreign_keys")).scalar() == 1
        assert conn.execute(text("PRAGMA busy_timeout")).scalar() == 10_000
    engine.dispose()


def test_metadata_names_every_constraint() -> None:
    assert Base.metadata.naming_convention == NAMING_CONVENTION
    assert {"pk", "fk", "uq", "ck", "ix"} <= set(NAMING_CONVENTION)


SERVICE_TABLES = {
    "stations",
    "passes",
    "pass_vehicles",
    "vehicles",
    "wheels",
    "assessments",
    "jobs",
    "api_keys",
    "idempotency_keys",
    "audit_events",
    "wheelset_events",
    "alarms",
    "alarm_events",
    "webhooks",
    "webhook_deliveries",
    "pass_health",
    "channel_health",
}


def test_migrations_upgrade_downgrade_upgrade(database_url: str) -> None:
    config = _alembic(database_url)
    engine = make_engine(database_url)
    command.upgrade(config, "head")
    with engine.connect() as conn:
        assert set(inspect(conn).get_table_names()) == SERVICE_TABLES | {"alembic_version"}
    command.downgrade(config, "base")
    with engine.connect() as conn:
        assert set(inspect(conn).get_table_names()) == {"alembic_version"}
    command.upgrade(config, "head")
    with engine.connect() as conn:
        assert "alembic_version" in inspect(conn).get_table_names()
        if engine.dialect.name == "postgresql":
            assert conn.execute(text("SHOW timezone")).scalar() == "UTC"
        diff = compare_metadata(MigrationContext.configure(conn), Base.metadata)
        assert diff == [], f"the models and the migrations differ: {diff}"
    engine.dispose()


def test_times_are_stored_and_read_back_in_utc(database_url: str) -> None:
    import service.store.models as models
    from service.store.db import make_sessionmaker

    command.upgrade(_alembic(database_url), "head")
    engine = make_engine(database_url)
    local = datetime(2025, 3, 1, 14, 30, 0, 123456, tzinfo=timezone(timedelta(hours=2)))
    with make_sessionmaker(engine)() as session:
        session.add(models.Station(id="UTC-1", created_at=local, last_pass_at=local))
        session.commit()
    with make_sessionmaker(engine)() as session:
        station = session.get(models.Station, "UTC-1")
        assert station is not None
        assert station.created_at == local and station.created_at.tzinfo == UTC
        assert station.created_at.hour == 12
        for minute, expected in ((29, ["UTC-1"]), (31, [])):
            after = datetime(2025, 3, 1, 12, minute, tzinfo=UTC)
            found = session.scalars(
                select(models.Station.id).where(models.Station.last_pass_at > after)
            ).all()
            assert list(found) == expected
    with engine.connect() as conn:
        stored = conn.execute(text("SELECT created_at FROM stations WHERE id = 'UTC-1'")).scalar()
        if engine.dialect.name == "postgresql":
            columns = {c["name"]: c for c in inspect(conn).get_columns("stations")}
            assert columns["created_at"]["type"].timezone is True
            assert stored.utcoffset() == timedelta(0)
        else:
            assert str(stored).startswith("2025-03-01 12:30:00.123456")
        conn.execute(text("DELETE FROM stations WHERE id = 'UTC-1'"))
        conn.commit()
    engine.dispose()


def test_migration_environment_uses_batch_mode() -> None:
    env = (ROOT / "migrations" / "env.py").read_text()
    assert env.count("render_as_batch=True") == 2
    assert "target_metadata = Base.metadata" in env


def test_compose_file_runs_postgres_with_a_health_check() -> None:
    compose = yaml.safe_load((ROOT / "docker-compose.yml").read_text())
    postgres = compose["services"]["postgres"]
    assert postgres["image"].startswith("postgres:")
    assert "pg_isready" in " ".join(postgres["healthcheck"]["test"])
    env = postgres["environment"]
    assert {"POSTGRES_USER", "POSTGRES_PASSWORD", "POSTGRES_DB"} <= set(env)
    assert any(v.endswith(":/var/lib/postgresql/data") for v in postgres["volumes"])


def _readme_commands() -> list[str]:
    return re.findall(r"```sh\n(.*?)\n```", (ROOT / "README.md").read_text(), re.S)


def test_ci_runs_exactly_the_readme_test_command() -> None:
    run, test = _readme_commands()[:2]
    assert "scalewatch serve --demo" in run
    assert "pytest" in test
    ci = (ROOT / ".ci" / "run").read_text().strip().splitlines()
    assert ci[-1] == test
    assert "SCALEWATCH_REQUIRE_ALL=1" in "\n".join(ci)
