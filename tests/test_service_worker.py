"""Workers over real HTTP: the embedded worker of ``serve``, ``scalewatch worker``, crashes.

The end-to-end tests assess a committed virtual-station pass with known truth
(tests/data/analysis/faults-decreasing: two freight wagons, one wheel scaled) with the detector's
assessment (``detector.assessment.assess_pass``) against the small test signature library
(tests/data/assess/library-test, named in every server's ``SCALEWATCH_LIBRARY`` by
:func:`tests.service_helpers.service_env`).
"""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Callable, Iterator
from functools import cache
from pathlib import Path
from typing import Any

import pytest

from tests.service_helpers import ROOT, Server, scalewatch, station_mcap, unique_station, wait_for

TERMINAL = ("succeeded", "failed")


@pytest.fixture(params=["sqlite", "postgresql"])
def database(request: pytest.FixtureRequest, tmp_path: Path) -> str:
    if request.param == "sqlite":
        return f"sqlite:///{tmp_path / 'data' / 'scalewatch.db'}"
    factory: Callable[[], str] = request.getfixturevalue("postgres_database")
    return factory()


def _admin_key(server: Server) -> str:
    created = scalewatch("keys", "create", "--role", "admin", env=server.env)
    assert created.returncode == 0, created.stderr
    return created.stdout.strip()


def _job(server: Server, key: str, url: str) -> dict[str, Any]:
    return server.get(url, key).json()  # type: ignore[no-any-return]


def _check_outcome(server: Server, key: str, job: dict[str, Any]) -> None:
    """The job of a small synthetic pass (tests/test_recording.make_pass: noise about 80 kN on
    three sleepers, a consist of its own) ran the assessor and succeeded: the pass processed,
    every wheel of its consist reported (each ``unknown``: no axle is seen in noise)."""
    assert job["status"] == "succeeded" and job["error_code"] is None, job
    report = server.get(f"/api/v1/passes/{job['pass_id']}", key).json()
    assert report["status"] == "processed", report


@pytest.fixture
def embedded(tmp_path: Path) -> Iterator[Server]:
    """``scalewatch serve`` on the embedded default: SQLite in the data dir, worker inside."""
    data_dir = tmp_path / "data"
    server = Server(data_dir, "", {"job_lease_s": 2})
    yield server.start()
    server.stop()


def test_serve_on_the_embedded_default_runs_the_worker(embedded: Server) -> None:
    key = _admin_key(embedded)
    answer = embedded.upload(station_mcap(unique_station(), seed=1), key)
    assert answer.status == 202
    job_url = answer.json()["job_url"]
    job = wait_for(lambda: (j := _job(embedded, key, job_url))["status"] in TERMINAL and j)
    _check_outcome(embedded, key, job)
    assert (embedded.data_dir / "scalewatch.db").exists()


def test_worker_command_takes_jobs_until_stopped(database: str, tmp_path: Path) -> None:
    server = Server(tmp_path / "data", database, {"embedded_worker": False}).start()
    worker = subprocess.Popen(
        [sys.executable, "-m", "service.cli", "worker"],
        env=server.env | {"SCALEWATCH_WORKER_POLL_S": "0.1"},
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
    )
    try:
        key = _admin_key(server)
        urls = [
            server.upload(station_mcap(unique_station(), seed=10 + i), key).json()["job_url"]
            for i in range(3)
        ]
        for url in urls:
            job = wait_for(
                lambda url=url: (j := _job(server, key, url))["status"] in TERMINAL and j
            )
            _check_outcome(server, key, job)
            assert job["attempts"] == 1
    finally:
        worker.terminate()
        output = worker.communicate(timeout=30)[0].decode()
        server.stop()
    assert worker.returncode == 0, output


# --- end to end with the assessor ----------------------------------------------------------

SCALED_PASS = ROOT / "tests" / "data" / "analysis" / "faults-decreasing"


@cache
def scaled_wheel_pass() -> tuple[bytes, tuple[int, int, str], int]:
    """A virtual-station pass (MCAP bytes) with one wheel scaled beyond its limit.

    Returns the bytes, that wheel's (vehicle, axle, side) and the number of wheels of the train,
    from the pass's committed truth: two freight wagons at 45 km/h, a 1 mm × 70 mm scale on
    vehicle 1, axle 4, right; every other wheel healthy.
    """
    truth = json.loads(SCALED_PASS.with_suffix(".json").read_text())
    scaled = [w for w in truth["wheels"] if w["defect_type"] == "scale"]
    assert len(scaled) == 1, scaled
    wheel = (scaled[0]["vehicle"], scaled[0]["axle"], scaled[0]["side"])
    return SCALED_PASS.with_suffix(".mcap").read_bytes(), wheel, len(truth["wheels"])


def _wheels(report: dict[str, Any]) -> list[dict[str, Any]]:
    return [w for v in report["vehicles"] for a in v["axles"] for w in a["wheels"]]


def test_upload_processed_report_has_the_scaled_wheel_at_exceeds(
    database: str, tmp_path: Path
) -> None:
    data, (vehicle, axle, side), n_wheels = scaled_wheel_pass()
    server = Server(tmp_path / "data", database, {"embedded_worker": True}).start()
    try:
        key = _admin_key(server)
        answer = server.upload(data, key)
        assert answer.status == 202
        url = answer.json()["url"]
        report = wait_for(
            lambda: (r := server.get(url, key).json())["status"] in ("processed", "failed") and r,
            timeout=120,
        )
        assert report["status"] == "processed", report
        wheels = _wheels(report)
        assert len(wheels) == n_wheels
        flagged = [w for w in wheels if w["level"] == "exceeds"]
        assert [(w["vehicle"], w["axle"], w["side"]) for w in flagged] == [(vehicle, axle, side)]
        assert flagged[0]["speed_limit_kmh"] is not None and flagged[0]["rule"]
        assert report["summary"]["worst_level"] == "exceeds"
        severity = server.get(f"{url}?sort=severity", key).json()
        assert _wheels(severity)[0]["level"] == "exceeds"
    finally:
        server.stop()


def test_a_worker_killed_mid_job_completes_it_after_restart(database: str, tmp_path: Path) -> None:
    data, _, n_wheels = scaled_wheel_pass()
    server = Server(
        tmp_path / "data", database, {"embedded_worker": False, "job_lease_s": 2}
    ).start()
    env = server.env | {"SCALEWATCH_WORKER_POLL_S": "0.05"}

    def start_worker() -> subprocess.Popen[bytes]:
        return subprocess.Popen([sys.executable, "-m", "service.cli", "worker"], env=env, cwd=ROOT)

    try:
        key = _admin_key(server)
        answer = server.upload(data, key)
        job_url = answer.json()["job_url"]
        worker = start_worker()
        wait_for(lambda: _job(server, key, job_url)["status"] == "running", step=0.01)
        worker.kill()  # SIGKILL, mid-job
        worker.wait()
        assert _job(server, key, job_url)["status"] == "running"
        worker = start_worker()
        try:
            job = wait_for(
                lambda: (j := _job(server, key, job_url))["status"] in TERMINAL and j, timeout=120
            )
        finally:
            worker.terminate()
            worker.wait(timeout=30)
        assert job["status"] == "succeeded" and job["attempts"] == 2, job
        report = server.get(answer.json()["url"], key).json()
        wheels = _wheels(report)
        assert len(wheels) == n_wheels
        assert len({(w["vehicle"], w["axle"], w["side"]) for w in wheels}) == n_wheels
    finally:
        server.stop()


def test_serve_killed_mid_job_completes_it_after_restart(tmp_path: Path) -> None:
    """The embedded default: the API process (and its worker thread) killed, then restarted."""
    data, _, n_wheels = scaled_wheel_pass()
    data_dir = tmp_path / "data"
    server = Server(data_dir, "", {"job_lease_s": 2}).start()
    key = _admin_key(server)
    answer = server.upload(data, key)
    job_url = answer.json()["job_url"]
    wait_for(lambda: _job(server, key, job_url)["status"] == "running", step=0.01)
    server.kill()
    server.start()
    try:
        job = wait_for(
            lambda: (j := _job(server, key, job_url))["status"] in TERMINAL and j, timeout=120
        )
        assert job["status"] == "succeeded" and job["attempts"] == 2, job
        assert len(_wheels(server.get(answer.json()["url"], key).json())) == n_wheels
    finally:
        server.stop()


def test_serve_demo_ingests_the_demo_passes_once_and_they_are_assessed(tmp_path: Path) -> None:
    """``serve --demo`` on an empty data dir: the shipped passes go through the upload path and
    the embedded worker; each train has its scaled wheel at ``exceeds``. A restart adds none."""
    from service.cli.demo import demo_passes

    server = Server(tmp_path / "data", "", args=("--demo",)).start()
    try:
        key = _admin_key(server)
        n = len(demo_passes())
        assert n >= 2

        def processed() -> list[dict[str, Any]] | None:
            items = server.get("/api/v1/passes?limit=50", key).json()["items"]
            done = [p for p in items if p["status"] in ("processed", "failed")]
            return items if len(items) == n and len(done) == n else None

        items = wait_for(processed, timeout=180, step=0.5)
        for item in items:
            report = server.get(f"/api/v1/passes/{item['id']}", key).json()
            assert report["status"] == "processed", report
            flagged = [w for w in _wheels(report) if w["level"] == "exceeds"]
            assert len(flagged) == 1 and flagged[0]["speed_limit_kmh"] is not None, report
        alarms = server.get("/api/v1/alarms", key).json()["items"]
        assert alarms, "no alarm opened by the demo's scaled wheels"
        server.stop()
        server.start()
        assert len(server.get("/api/v1/passes?limit=50", key).json()["items"]) == n
    finally:
        server.stop()
    assert "demo passes queued" in server.log_text()


def test_warm_up_loads_the_library_before_the_first_job() -> None:
    """A worker loads the detector, its library and the policy when it starts (assessor.warm_up),
    so that the first pass it takes costs no more than the next."""
    import detector.assessment as assessment
    from service.pipeline.assessor import warm_up

    took = warm_up()
    assert took is not None and took >= 0.0
    loaded = (
        assessment._default_estimator.cache_info().currsize
        + assessment._estimator_for.cache_info().currsize
    )
    assert loaded >= 1


def test_warm_up_of_a_missing_library_is_logged_not_fatal(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    from service.pipeline.assessor import warm_up

    monkeypatch.setenv("SCALEWATCH_LIBRARY", str(tmp_path / "no-such-library"))
    assert warm_up() is None
    assert "could not be loaded ahead of the first job" in caplog.text
