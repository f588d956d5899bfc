"""Shared fixtures: data directory, SQLite and PostgreSQL databases, simulations run once.

PostgreSQL: ``SCALEWATCH_TEST_POSTGRES_URL`` names a server (an admin connection, e.g.
``postgresql://postgres@127.0.0.1:5432/postgres``); each test session creates its own database
there and drops it at the end. Without it, PostgreSQL tests skip with the reason. With
``SCALEWATCH_REQUIRE_ALL=1`` (CI), every skip is a failure.
"""

from __future__ import annotations

import os
import uuid
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from simulator.params import Case, paper_case
from simulator.results import Result

REQUIRE_ALL = os.environ.get("SCALEWATCH_REQUIRE_ALL") == "1"
POSTGRES_ENV = "SCALEWATCH_TEST_POSTGRES_URL"


def _forbid_skip(report: pytest.TestReport | pytest.CollectReport) -> None:
    """Under ``SCALEWATCH_REQUIRE_ALL=1`` a skipped report becomes a failure, with its reason."""
    if REQUIRE_ALL and report.skipped:
        reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else report.longrepr
        report.outcome = "failed"
        report.longrepr = f"skipped, but SCALEWATCH_REQUIRE_ALL=1 forbids skips: {reason}"


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo[None]) -> Iterator[None]:
    """A test skipped while it runs (``pytest.skip``, a skipping fixture)."""
    outcome = yield
    _forbid_skip(outcome.get_result())


@pytest.hookimpl(hookwrapper=True)
def pytest_make_collect_report(collector: pytest.Collector) -> Iterator[None]:
    """A module skipped while it is collected (a module-level ``pytest.importorskip`` or
    ``pytest.skip(allow_module_level=True)``): without this it would stay a skip."""
    outcome = yield
    _forbid_skip(outcome.get_result())


@pytest.fixture
def data_dir(tmp_path: Path) -> Path:
    """An empty data directory."""
    path = tmp_path / "data"
    path.mkdir()
    return path


@pytest.fixture
def sqlite_url(tmp_path: Path) -> str:
    """URL of a fresh SQLite database file."""
    return f"sqlite:///{tmp_path / 'scalewatch.db'}"


@pytest.fixture(scope="session")
def postgres_server_url() -> str:
    url = os.environ.get(POSTGRES_ENV)
    if not url:
        pytest.skip(f"no PostgreSQL server: set {POSTGRES_ENV} (CI starts one)")
    return url


@pytest.fixture(scope="session")
def postgres_database(postgres_server_url: str) -> Iterator[Callable[[], str]]:
    """A factory of databases created for this test session (each dropped at its end)."""
    from sqlalchemy import text
    from sqlalchemy.engine import make_url

    from service.store.db import make_engine

    admin = make_engine(postgres_server_url, isolation_level="AUTOCOMMIT")
    names: list[str] = []

    def create() -> str:
        name = f"scalewatch_test_{uuid.uuid4().hex[:12]}"
        try:
            with admin.connect() as conn:
                conn.execute(text(f'CREATE DATABASE "{name}"'))
        except Exception as exc:
            pytest.skip(f"PostgreSQL at {POSTGRES_ENV} is not usable: {exc}")
        names.append(name)
        url = make_url(postgres_server_url).set(database=name)
        return url.render_as_string(hide_password=False)

    yield create
    with admin.connect() as conn:
        for name in names:
            conn.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
    admin.dispose()


@pytest.fixture(scope="session")
def postgres_url(postgres_database: Callable[[], str]) -> str:
    """URL of a database created for this test session on the PostgreSQL server."""
    return postgres_database()


@pytest.fixture(params=["sqlite", "postgresql"])
def database_url(request: pytest.FixtureRequest, tmp_path: Path) -> str:
    """Each database test runs on SQLite and on PostgreSQL."""
    if request.param == "sqlite":
        return f"sqlite:///{tmp_path / 'scalewatch.db'}"
    return str(request.getfixturevalue("postgres_url"))


def impact_window(**kwargs: object) -> Case:
    """One scale impact of the paper's case (2 mm, 100 mm, 100 kN) at t = 0.04 s, mid-bay."""
    options: dict[str, object] = {"impact_time": 0.04, "duration": 0.065}
    options.update(kwargs)
    return paper_case(**options)  # type: ignore[arg-type]


@pytest.fixture(scope="session")
def impact_result() -> Result:
    """The paper's scale impact at 40 km/h, Δt = 5·10⁻⁶ s (run once per session)."""
    from simulator.solver import simulate

    return simulate(impact_window())


@pytest.fixture(scope="session")
def impact_result_coarse() -> Result:
    """The same impact at Δt = 10⁻⁵ s."""
    from simulator.solver import simulate

    return simulate(impact_window(dt=1e-5))


@pytest.fixture(scope="session", params=["sqlite", "postgresql"])
def fleet(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Iterator:
    """A ``scalewatch serve`` per database, shared by the maintenance and integrator tests
    (tests/fleet_helpers.py); no embedded worker: tests store assessments themselves."""
    from tests.fleet_helpers import start_fleet

    root = tmp_path_factory.mktemp(f"fleet-{request.param}")
    url = "" if request.param == "sqlite" else request.getfixturevalue("postgres_database")()
    service = start_fleet(request.param, root, url)
    yield service
    service.server.stop()
    service.sessions.kw["bind"].dispose()
