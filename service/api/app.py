"""The FastAPI application: routers under ``/api/v1``, health at the root, the embedded worker.

:func:`create_app` does not touch the schema: ``scalewatch serve`` migrates before it starts the
server (service/cli/serve.py).
"""

from __future__ import annotations

from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import APIRouter, FastAPI
from fastapi.middleware.cors import CORSMiddleware

from service.api import errors
from service.api.deps import RateLimiter
from service.api.redact import install_access_log_redaction
from service.api.routes import (
    alarms,
    api_docs,
    batch,
    dashboard,
    detector_info,
    health,
    jobs,
    keys,
    metrics,
    passes,
    stations,
    vehicles,
    webhooks,
)
from service.fleet.report import ReportCache, StateProbe
from service.integrations.metrics import Metrics
from service.pipeline.worker import WorkerThread
from service.settings import Settings
from service.store.db import make_engine, make_sessionmaker

API_PREFIX = "/api/v1"

DESCRIPTION = """Scalewatch: wayside wheel-defect (metal scale) monitoring.

Stations upload recorded passes; the service keeps them, assesses every wheel and reports.
Authenticate with an API key: `Authorization: Bearer KEY` (roles `read`, `ingest`,
`maintenance`, `admin`). See docs/api.md.
"""


def create_app(settings: Settings | None = None) -> FastAPI:
    """The application for ``settings`` (default: from the environment)."""
    settings = settings or Settings()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        engine = make_engine(settings.resolved_database_url, pool_size=20, max_overflow=20)
        app.state.settings = settings
        app.state.engine = engine
        app.state.sessions = make_sessionmaker(engine)
        app.state.state_probe = StateProbe(settings.resolved_database_url)
        app.state.metrics = Metrics(app.state.sessions)
        app.state.worker = None
        settings.tmp_dir.mkdir(parents=True, exist_ok=True)
        if settings.runs_embedded_worker:
            app.state.worker = WorkerThread(settings)
            app.state.worker.start()
        try:
            yield
        finally:
            if app.state.worker is not None:
                app.state.worker.close()
            app.state.state_probe.dispose()
            engine.dispose()

    app = FastAPI(
        title="Scalewatch",
        version="1",
        description=DESCRIPTION,
        lifespan=lifespan,
        docs_url=None,  # served with the package's own assets (routes/api_docs.py)
        redoc_url=None,
    )
    app.state.key_cache = {}
    app.state.report_cache = ReportCache()
    app.state.limiter = RateLimiter()
    origins = [o.strip() for o in settings.cors_origins.split(",") if o.strip()]
    if origins:
        app.add_middleware(
            CORSMiddleware,
            allow_origins=origins,
            allow_methods=["GET", "POST", "DELETE", "HEAD", "OPTIONS"],
            allow_headers=["Authorization", "Content-Type", "Idempotency-Key", "Accept"],
            expose_headers=["Location", "ETag", "Retry-After", "Content-Disposition"],
            max_age=600,
        )
    api = APIRouter(prefix=API_PREFIX)
    for module in (
        passes,
        batch,
        jobs,
        vehicles,
        stations,
        alarms,
        webhooks,
        detector_info,
        keys,
        dashboard,
    ):
        api.include_router(module.router)
    app.include_router(api)
    app.include_router(health.router)
    app.include_router(metrics.router)
    app.include_router(dashboard.page)
    app.include_router(api_docs.router)
    dashboard.mount_static(app)
    api_docs.mount_assets(app)
    errors.install(app)
    install_access_log_redaction()
    return app
