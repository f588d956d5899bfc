"""Service settings from the environment (``SCALEWATCH_*``), documented in docs/configuration.md."""

from __future__ import annotations

from pathlib import Path

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict


class Settings(BaseSettings):
    """Where the service keeps its data. Every field can be set as ``SCALEWATCH_<NAME>``."""

    model_config = SettingsConfigDict(env_prefix="SCALEWATCH_", extra="ignore")

    data_dir: Path = Field(
        Path("data"), description="directory for the SQLite database and the raw recordings"
    )
    database_url: str | None = Field(
        None,
        description="SQLAlchemy URL; empty: SQLite at <data_dir>/scalewatch.db. "
        "PostgreSQL: postgresql+psycopg://user:password@host:5432/dbname",
    )

    @property
    def resolved_database_url(self) -> str:
        """The database URL actually used."""
        if self.database_url:
            return self.database_url
        return f"sqlite:///{(self.data_dir / 'scalewatch.db').resolve()}"
