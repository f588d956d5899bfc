"""The service's subcommands: ``serve``, ``worker`` and ``keys``.

Each brings the database to the newest schema first (waiting for it up to ``db_wait_s``), so an
API, a worker and a key can each be the first to start. ``--data-dir`` overrides
``SCALEWATCH_DATA_DIR``; every other setting comes from the environment (docs/configuration.md).
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any

from service.settings import Settings

ROLES = ("read", "ingest", "maintenance", "admin")


def settings_from(args: argparse.Namespace, **overrides: Any) -> Settings:
    """The settings of the environment, with the command's options on top."""
    values = {k: v for k, v in overrides.items() if v is not None}
    if getattr(args, "data_dir", None) is not None:
        values["data_dir"] = args.data_dir
    return Settings(**values)


def prepare(settings: Settings) -> None:
    """Make the data directory and migrate the database (the prestart step)."""
    from service.store.migrate import upgrade

    settings.data_dir.mkdir(parents=True, exist_ok=True)
    upgrade(settings.resolved_database_url, wait_s=settings.db_wait_s)


def _logging(settings: Settings) -> None:
    logging.basicConfig(
        level=settings.log_level.upper(),
        stream=sys.stderr,
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
    )
    logging.getLogger("alembic").setLevel(logging.WARNING)


def _data_dir_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--data-dir", type=Path, default=None, help="data directory (SCALEWATCH_DATA_DIR)"
    )


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Register ``serve``, ``worker`` and ``keys`` on the ``scalewatch`` parser."""
    serve = sub.add_parser(
        "serve",
        help="run the HTTP API (and, on SQLite, the worker)",
        description="Migrate the database and serve the HTTP API under uvicorn. On the "
        "embedded default (SQLite in the data directory) the worker runs in the same process.",
    )
    serve.add_argument("--host", default=None, help="listen address (SCALEWATCH_HOST)")
    serve.add_argument("--port", type=int, default=None, help="port (SCALEWATCH_PORT)")
    serve.add_argument(
        "--workers",
        type=int,
        default=None,
        help="API processes sharing the port (SCALEWATCH_WORKERS; default 1)",
    )
    _data_dir_option(serve)
    serve.add_argument(
        "--demo", action="store_true", help="on first start, ingest the shipped demo scenarios"
    )
    serve.set_defaults(handler=_serve)

    worker = sub.add_parser(
        "worker",
        help="run a worker that processes the queued passes",
        description="Take assessment jobs from the database until stopped (SIGTERM, Ctrl-C).",
    )
    _data_dir_option(worker)
    worker.add_argument("--once", action="store_true", help="process what is queued, then exit")
    worker.add_argument(
        "--healthcheck",
        action="store_true",
        help="exit 0 if the running worker's heartbeat file (SCALEWATCH_WORKER_HEARTBEAT_FILE) "
        "was touched lately, else 1 (a container's health check)",
    )
    worker.set_defaults(handler=_worker)

    keys = sub.add_parser("keys", help="manage API keys", description="Manage API keys.")
    keys_sub = keys.add_subparsers(dest="keys_command", required=True, metavar="ACTION")
    create = keys_sub.add_parser(
        "create", help="create a key; prints the key alone on stdout (shown only once)"
    )
    create.add_argument("--role", required=True, choices=ROLES, help="what the key may do")
    create.add_argument("--name", default=None, help="a label (who or what holds it)")
    _data_dir_option(create)
    create.set_defaults(handler=_keys_create)
    listing = keys_sub.add_parser("list", help="list keys (id, role, prefix, name)")
    _data_dir_option(listing)
    listing.set_defaults(handler=_keys_list)


def _serve(args: argparse.Namespace) -> int:
    import uvicorn

    from service.api.app import create_app

    settings = settings_from(args, host=args.host, port=args.port, workers=args.workers)
    _logging(settings)
    prepare(settings)
    from service.store.storage import clean_partials

    removed = clean_partials(settings.tmp_dir)  # no upload is in flight before uvicorn starts
    if removed:
        logging.getLogger("scalewatch.api").info("removed %d partial uploads", removed)
    if args.demo:
        from service.cli.demo import DemoUnavailable, seed

        try:
            print(seed(settings), file=sys.stderr)
        except DemoUnavailable as exc:
            print(f"scalewatch serve: --demo: {exc}", file=sys.stderr)
    options: dict[str, Any] = {
        "host": settings.host,
        "port": settings.port,
        "log_level": settings.log_level.lower(),
        "server_header": False,
    }
    if settings.workers == 1:
        uvicorn.run(create_app(settings), **options)
        return 0
    # Several processes: uvicorn starts each from the factory, which reads the settings from
    # the environment; the command's own options go there first.
    os.environ["SCALEWATCH_DATA_DIR"] = str(settings.data_dir)
    uvicorn.run("service.api.app:create_app", factory=True, workers=settings.workers, **options)
    return 0


HEARTBEAT_STALE_S = 60.0
"""A worker whose heartbeat is older than this (or its job lease, if longer) is not healthy: its
loop touches the file at least every ``worker_poll_s`` when idle, after every job, and every
third of the lease while a job runs."""


def _worker_healthcheck(settings: Settings) -> int:
    path = settings.worker_heartbeat_file
    if path is None:
        print(
            "scalewatch worker: --healthcheck needs SCALEWATCH_WORKER_HEARTBEAT_FILE",
            file=sys.stderr,
        )
        return 2
    try:
        age = time.time() - path.stat().st_mtime
    except OSError as exc:
        print(
            f"scalewatch worker: unhealthy: no heartbeat at {path} ({exc.strerror})",
            file=sys.stderr,
        )
        return 1
    limit = max(HEARTBEAT_STALE_S, settings.job_lease_s)
    if age > limit:
        print(
            f"scalewatch worker: unhealthy: last heartbeat {age:.0f} s ago (> {limit:.0f} s)",
            file=sys.stderr,
        )
        return 1
    print(f"scalewatch worker: healthy (heartbeat {age:.1f} s ago)")
    return 0


def _worker(args: argparse.Namespace) -> int:
    from service.pipeline.worker import Worker

    settings = settings_from(args)
    if args.healthcheck:
        return _worker_healthcheck(settings)
    _logging(settings)
    prepare(settings)
    worker = Worker(settings)
    try:
        if args.once:
            count = worker.drain()
            logging.getLogger("scalewatch.worker").info("processed %d jobs", count)
            return 0
        stop = threading.Event()

        def _stop(_signum: int, _frame: Any) -> None:
            stop.set()
            worker.wake.set()

        signal.signal(signal.SIGTERM, _stop)
        signal.signal(signal.SIGINT, _stop)
        worker.run(stop)
    finally:
        worker.close()
    return 0


def _key_store(args: argparse.Namespace) -> Settings | None:
    """The settings of a ``keys`` command, or None (said on stderr) where it would silently make
    a new database: on the default settings (no ``--data-dir``, no ``SCALEWATCH_DATA_DIR`` or
    ``SCALEWATCH_DATABASE_URL``) with no database in ``./data`` yet, the command most likely
    runs in another directory than the service, whose keys it would never see."""
    settings = settings_from(args)
    named = args.data_dir is not None or any(
        name in os.environ for name in ("SCALEWATCH_DATA_DIR", "SCALEWATCH_DATABASE_URL")
    )
    where = settings.resolved_database_url
    if (
        not named
        and where.startswith("sqlite")
        and not (settings.data_dir / "scalewatch.db").exists()
    ):
        print(
            f"scalewatch keys: no Scalewatch database in {settings.data_dir.resolve()} (the "
            "default data directory, ./data): run this where `scalewatch serve` runs, or name the "
            "service's data directory (--data-dir DIR or SCALEWATCH_DATA_DIR) or database "
            "(SCALEWATCH_DATABASE_URL)",
            file=sys.stderr,
        )
        return None
    return settings


def _said_where(settings: Settings) -> str:
    from sqlalchemy.engine import make_url

    url = make_url(settings.resolved_database_url).render_as_string(hide_password=True)
    return f"database {url} (data directory {settings.data_dir.resolve()})"


def _keys_create(args: argparse.Namespace) -> int:
    from service.api.auth import create_key
    from service.store.db import make_engine, make_sessionmaker

    settings = _key_store(args)
    if settings is None:
        return 2
    prepare(settings)
    engine = make_engine(settings.resolved_database_url)
    try:
        with make_sessionmaker(engine)() as session:
            _, key = create_key(session, args.role, args.name)
    finally:
        engine.dispose()
    print(f"scalewatch keys: a {args.role} key stored in {_said_where(settings)}", file=sys.stderr)
    print(key)
    return 0


def _keys_list(args: argparse.Namespace) -> int:
    from sqlalchemy import select

    from service.store.db import make_engine, make_sessionmaker
    from service.store.models import ApiKey

    settings = _key_store(args)
    if settings is None:
        return 2
    prepare(settings)
    print(f"scalewatch keys: the keys of {_said_where(settings)}", file=sys.stderr)
    engine = make_engine(settings.resolved_database_url)
    try:
        with make_sessionmaker(engine)() as session:
            for row in session.scalars(select(ApiKey).order_by(ApiKey.id)):
                state = "revoked" if row.revoked_at else "active"
                print(f"{row.id}\t{row.role}\t{row.prefix}…\t{state}\t{row.name or ''}")
    finally:
        engine.dispose()
    return 0
