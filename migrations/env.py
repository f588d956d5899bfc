"""Alembic environment: the same scripts for SQLite and PostgreSQL.

Batch mode (``render_as_batch``) lets SQLite alter tables; the constraint naming convention of
``service.store.db.Base.metadata`` gives every constraint a name both back ends agree on. The URL
comes from the Alembic config (``sqlalchemy.url``, set by the service or a test) or, failing that,
from the service settings (``SCALEWATCH_DATABASE_URL`` / ``SCALEWATCH_DATA_DIR``).
"""

from __future__ import annotations

from alembic import context

import service.store.models  # noqa: F401  (registers the tables on Base.metadata)
from service.settings import Settings
from service.store.db import Base, make_engine

config = context.config
target_metadata = Base.metadata


def database_url() -> str:
    url = config.get_main_option("sqlalchemy.url")
    return url or Settings().resolved_database_url


def run_migrations_offline() -> None:
    context.configure(
        url=database_url(),
        target_metadata=target_metadata,
        literal_binds=True,
        render_as_batch=True,
    )
    with context.begin_transaction():
        context.run_migrations()


def run_migrations_online() -> None:
    connectable = config.attributes.get("connection")
    if connectable is not None:
        _run(connectable)
        return
    engine = make_engine(database_url())
    with engine.connect() as connection:
        _run(connection)
    engine.dispose()


def _run(connection: object) -> None:
    context.configure(
        connection=connection,  # type: ignore[arg-type]
        target_metadata=target_metadata,
        render_as_batch=True,
        compare_type=True,
    )
    with context.begin_transaction():
        context.run_migrations()


if context.is_offline_mode():
    run_migrations_offline()
else:
    run_migrations_online()
