"""Service settings from the environment (``SCALEWATCH_*``), documented in docs/configuration.md."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING
from urllib.parse import urlsplit

from pydantic import Field, field_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

if TYPE_CHECKING:
    from service.integrations.webhook_targets import TargetPolicy


class Settings(BaseSettings):
    """Every setting of the service. Every field can be set as ``SCALEWATCH_<NAME>``."""

    model_config = SettingsConfigDict(env_prefix="SCALEWATCH_", extra="ignore")

    data_dir: Path = Field(
        Path("data"), description="directory for the SQLite database and the raw recordings"
    )
    database_url: str | None = Field(
        None,
        description="SQLAlchemy URL; empty: SQLite at <data_dir>/scalewatch.db. "
        "PostgreSQL: postgresql+psycopg://user:password@host:5432/dbname",
    )
    host: str = Field("127.0.0.1", description="address `scalewatch serve` listens on")
    port: int = Field(8000, ge=0, le=65535, description="port `scalewatch serve` listens on")
    workers: int = Field(
        1,
        ge=1,
        le=64,
        description="API processes `scalewatch serve` runs on its port (uvicorn workers)",
    )
    max_upload_bytes: int = Field(
        512 * 1024 * 1024, gt=0, description="largest request body POST /passes accepts [bytes]"
    )
    max_batch_bytes: int = Field(
        1024 * 1024 * 1024,
        gt=0,
        description="largest total size of the files of one archive POST /passes/batch "
        "accepts, uncompressed [bytes] (error archive_too_large, 413)",
    )
    max_pass_duration_s: float = Field(
        900.0, gt=0, description="longest recorded pass accepted [s] (error too_long)"
    )
    embedded_worker: bool | None = Field(
        None,
        description="run the job worker inside `scalewatch serve`; empty: yes on SQLite, "
        "no on PostgreSQL (run `scalewatch worker` there)",
    )
    worker_poll_s: float = Field(
        0.25, gt=0, description="how often an idle worker looks for jobs (one indexed select)"
    )
    worker_heartbeat_file: Path | None = Field(
        None,
        description="a file `scalewatch worker` touches at every turn of its loop (idle or "
        "after a job), for `scalewatch worker --healthcheck` (a container's health check); "
        "empty: none",
    )
    job_lease_s: float = Field(
        60.0,
        gt=0,
        description="how long a worker holds a job without a heartbeat before another may "
        "take it up [s]; a worker renews it every third of this",
    )
    job_max_attempts: int = Field(
        3, ge=1, description="attempts of a job whose worker died before it fails (worker_lost)"
    )
    db_wait_s: float = Field(
        30.0, ge=0, description="how long serve and worker wait for the database at start [s]"
    )
    log_level: str = Field("info", description="log level of serve and worker")
    webhook_timeout_s: float = Field(
        5.0, gt=0, description="how long a webhook receiver has to answer one delivery [s]"
    )
    webhook_retry_base_s: float = Field(
        10.0,
        gt=0,
        description="back-off of webhook retries: this, then twice, four times… as long [s]",
    )
    webhook_max_attempts: int = Field(
        8, ge=1, description="attempts of a webhook delivery before it is marked failed"
    )
    webhook_allow_http: bool = Field(
        False, description="let webhooks use plain http (else https only)"
    )
    webhook_allow: str = Field(
        "",
        description="the operator's own webhook receivers that are not on the public internet, "
        "comma-separated: host names, addresses or CIDR networks (e.g. "
        "10.2.0.0/16,hooks.corp.example); empty: public addresses only",
    )
    cors_origins: str = Field(
        "",
        description="origins allowed to call the API from a browser, comma-separated "
        "(e.g. https://dash.example.org); * for any; empty: no CORS",
    )
    rate_limit_per_minute: int = Field(
        0, ge=0, description="requests a minute per API key (0: no limit); a key may have its own"
    )
    metrics_public: bool = Field(
        False, description="serve /metrics without an API key (else a read key is needed)"
    )
    station_health_passes: int = Field(
        3,
        ge=1,
        le=100,
        description="a station is degraded while a channel was faulty in any of its last this "
        "many assessed passes",
    )
    station_expected_interval_s: float = Field(
        86400.0,
        gt=0,
        description="a station is silent when nothing was recorded or received from it for "
        "longer than this [s]",
    )
    public_url: str = Field(
        "",
        description="the service's address as its clients reach it (e.g. "
        "https://scalewatch.example.org, or with a path behind a proxy); the `next` links of "
        "pages start with it; empty: the links are relative (/api/v1/…). Never taken from the "
        "request's Host header",
    )

    @field_validator("public_url")
    @classmethod
    def _public_url_is_a_base(cls, value: str) -> str:
        value = value.strip().rstrip("/")
        if not value:
            return ""
        parts = urlsplit(value)
        if parts.scheme not in ("http", "https") or not parts.netloc:
            raise ValueError(f"{value!r}: an http(s) URL such as https://scalewatch.example.org")
        if parts.query or parts.fragment or "@" in parts.netloc:
            raise ValueError(f"{value!r}: a base URL has no query, fragment or credentials")
        return value

    @field_validator("webhook_allow")
    @classmethod
    def _webhook_allow_parses(cls, value: str) -> str:
        from service.integrations.webhook_targets import TargetPolicy

        TargetPolicy.parse(value)
        return value

    @property
    def webhook_policy(self) -> TargetPolicy:
        """Where webhooks may be sent (:mod:`service.integrations.webhook_targets`)."""
        from service.integrations.webhook_targets import TargetPolicy

        return TargetPolicy.parse(self.webhook_allow, allow_http=self.webhook_allow_http)

    @property
    def resolved_database_url(self) -> str:
        """The database URL actually used."""
        if self.database_url:
            return self.database_url
        return f"sqlite:///{(self.data_dir / 'scalewatch.db').resolve()}"

    @property
    def is_sqlite(self) -> bool:
        """Whether the database is the embedded SQLite default (or another SQLite file)."""
        return self.resolved_database_url.startswith("sqlite")

    @property
    def runs_embedded_worker(self) -> bool:
        """Whether ``scalewatch serve`` runs the worker in its own process."""
        if self.embedded_worker is None:
            return self.is_sqlite
        return self.embedded_worker

    @property
    def raw_dir(self) -> Path:
        """Where the raw recordings are kept (content-addressed by sha256)."""
        return self.data_dir / "raw"

    @property
    def tmp_dir(self) -> Path:
        """Where uploads are streamed before they are validated (same file system as raw_dir)."""
        return self.data_dir / "tmp"
