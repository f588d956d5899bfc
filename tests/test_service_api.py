"""The HTTP API over real HTTP: a ``scalewatch serve`` subprocess on SQLite and on PostgreSQL.

One server per database for the whole session (``service``); each test uses its own station id
or its own files, so tests do not see each other's passes. The worker does not run inside these
servers (``SCALEWATCH_EMBEDDED_WORKER=false``): a test that needs jobs processed runs
``scalewatch worker --once``. ``test_service_worker.py`` covers the embedded worker and crashes.
"""

from __future__ import annotations

import json
import math
import threading
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

import pytest

from detector.recording import pass_to_json
from tests.service_helpers import (
    Response,
    Server,
    database_for,
    multipart,
    role_keys,
    scalewatch,
    station_mcap,
    station_pass,
    unique_station,
)
from tests.test_recording import T0, VendorFile
from tests.test_recording_errors import _pass_record, _station

MAX_UPLOAD = 2_000_000
MAX_DURATION_S = 0.5
ROLES = ("read", "ingest", "maintenance", "admin")


@dataclass
class Service:
    server: Server
    keys: dict[str, str]
    kind: str

    @property
    def data_dir(self) -> Path:
        return self.server.data_dir

    def stored_files(self) -> list[Path]:
        return sorted(p for p in (self.data_dir / "raw").rglob("*") if p.is_file())

    def temp_files(self) -> list[Path]:
        tmp = self.data_dir / "tmp"
        return sorted(tmp.iterdir()) if tmp.exists() else []

    def total_passes(self, **filters: str) -> int:
        query = "&".join(f"{k}={v}" for k, v in filters.items())
        answer = self.server.get(f"/api/v1/passes?{query}", self.keys["read"])
        assert answer.status == 200, answer.body
        return int(answer.json()["total"])

    def upload(self, data: bytes, role: str = "ingest", **kwargs: Any) -> Response:
        return self.server.upload(data, self.keys[role], **kwargs)

    def worker_once(self) -> None:
        proc = scalewatch("worker", "--once", env=self.server.env)
        assert proc.returncode == 0, proc.stderr


@pytest.fixture(scope="session", params=["sqlite", "postgresql"])
def service(
    request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[Service]:
    root = tmp_path_factory.mktemp(f"service-{request.param}")
    data_dir = root / "data"
    url = database_for(request, data_dir)
    server = Server(
        data_dir,
        url,
        settings={
            "embedded_worker": False,
            "max_upload_bytes": MAX_UPLOAD,
            "max_pass_duration_s": MAX_DURATION_S,
            "job_lease_s": 5,
        },
    )
    server.start()
    keys = role_keys(server, ("read", "ingest", "maintenance"))
    yield Service(server, keys, request.param)
    server.stop()


# --- uploads ------------------------------------------------------------------------------


def test_upload_is_durable_before_202_and_reported(service: Service) -> None:
    station = unique_station()
    data = station_mcap(station, seed=1)
    answer = service.upload(data)
    assert answer.status == 202, answer.body
    body = answer.json()
    assert body["status"] == "queued" and body["duplicate"] is False
    assert body["url"] == f"/api/v1/passes/{body['id']}"
    assert answer.headers["location"] == body["url"]
    assert body["job_url"] == f"/api/v1/jobs/{body['job_id']}"
    assert len(body["sha256"]) == 64
    stored = [p for p in service.stored_files() if p.name.startswith(body["sha256"])]
    assert len(stored) == 1 and stored[0].read_bytes() == data

    report = service.server.get(body["url"], service.keys["read"]).json()
    assert report["station_id"] == station
    assert report["recorded_at"] == "2025-03-01T12:00:01Z"
    assert report["direction"] == "decreasing" and report["train_id"] == "IC 123"
    assert report["status"] == "queued" and report["job"]["status"] == "queued"
    assert report["raw_format"] == "mcap" and report["size_bytes"] == len(data)
    assert [v["vehicle_type"] for v in report["vehicles"]] == ["locomotive", "passenger"]
    assert report["vehicles"][1]["vehicle_id"] == "505200700012"

    job = service.server.get(body["job_url"], service.keys["read"]).json()
    assert job["pass_id"] == body["id"] and job["status"] == "queued"
    raw = service.server.get(f"{body['url']}/raw", service.keys["read"])
    assert raw.status == 200 and raw.body == data
    assert raw.headers["content-type"] == "application/vnd.mcap"
    assert raw.headers["etag"] == f'"{body["sha256"]}"'


def test_multipart_and_json_forms(service: Service) -> None:
    station = unique_station()
    data = station_mcap(station, seed=2)
    form, content_type = multipart(data)
    answer = service.upload(form, content_type=content_type)
    assert answer.status == 202, answer.body
    raw = service.server.get(f"{answer.json()['url']}/raw", service.keys["read"])
    assert raw.body == data

    document = pass_to_json(station_pass(station, seed=3)).encode()
    answer = service.upload(document, content_type="application/json")
    assert answer.status == 202, answer.body
    report = service.server.get(answer.json()["url"], service.keys["read"]).json()
    assert report["raw_format"] == "json" and report["station_id"] == station
    raw = service.server.get(f"{answer.json()['url']}/raw", service.keys["read"])
    assert raw.body == document and raw.headers["content-type"] == "application/json"

    form, content_type = multipart(pass_to_json(station_pass(station, seed=4)).encode(), "p.json")
    answer = service.upload(form, content_type=content_type)
    assert answer.status == 202, answer.body
    assert service.total_passes(station=station) == 3


def test_the_same_file_again_returns_the_existing_pass(service: Service) -> None:
    station = unique_station()
    data = station_mcap(station, seed=5)
    first = service.upload(data)
    assert first.status == 202
    files = service.stored_files()
    again = service.upload(data)
    assert again.status == 200, again.body
    assert again.json()["id"] == first.json()["id"] and again.json()["duplicate"] is True
    form, content_type = multipart(data)
    assert service.upload(form, content_type=content_type).json()["id"] == first.json()["id"]
    assert service.stored_files() == files
    assert service.total_passes(station=station) == 1


def test_idempotency_key_replays_the_first_answer(service: Service) -> None:
    station = unique_station()
    a, b = station_mcap(station, seed=6), station_mcap(station, seed=7)
    key = {"Idempotency-Key": f"upload-{station}"}
    first = service.upload(a, headers=key)
    assert first.status == 202
    retry = service.upload(a, headers=key)
    assert retry.status == 202 and retry.json()["id"] == first.json()["id"]
    other = service.upload(b, headers=key)
    assert other.status == 422 and other.code == "idempotency_key_reused"
    assert service.total_passes(station=station) == 1
    # the same key from another API key is another request
    admin = service.upload(b, role="admin", headers=key)
    assert admin.status == 202 and admin.json()["id"] != first.json()["id"]
    assert service.total_passes(station=station) == 2


def test_concurrent_uploads_of_the_same_file_store_one_pass(service: Service) -> None:
    station = unique_station()
    data = station_mcap(station, seed=8)
    with ThreadPoolExecutor(6) as pool:
        answers = list(pool.map(lambda _: service.upload(data), range(6)))
    assert sorted(a.status for a in answers) == [200] * 5 + [202]
    assert len({a.json()["id"] for a in answers}) == 1
    assert service.total_passes(station=station) == 1


def test_twenty_concurrent_uploads_give_twenty_passes(service: Service) -> None:
    station = unique_station()
    files = [station_mcap(station, seed=100 + i) for i in range(20)]
    barrier = threading.Barrier(20)

    def send(data: bytes) -> Response:
        barrier.wait()
        return service.upload(data)

    with ThreadPoolExecutor(20) as pool:
        answers = list(pool.map(send, files))
    assert [a.status for a in answers] == [202] * 20, [a.body for a in answers]
    assert len({a.json()["id"] for a in answers}) == 20
    assert service.total_passes(station=station) == 20
    listed = service.server.get(
        f"/api/v1/passes?station={station}&limit=100", service.keys["read"]
    ).json()
    assert {p["sha256"] for p in listed["items"]} == {a.json()["sha256"] for a in answers}


# --- refused uploads ----------------------------------------------------------------------

MCAP = "application/vnd.mcap"


def _non_finite() -> bytes:
    vendor = VendorFile()
    samples = vendor.default_samples()
    samples[2, 10] = math.nan
    vendor.samples = samples
    return vendor.build()


def _json_form(**changes: Any) -> bytes:
    document = json.loads(pass_to_json(station_pass("LT-BAD", seed=9)))
    document.update(changes)
    return json.dumps(document).encode()


BAD_FILES: dict[str, tuple[str, Any, str]] = {
    "not_mcap": ("not_mcap", lambda: b"hello, this is not a recording", MCAP),
    "empty_body": ("not_mcap", lambda: b"", MCAP),
    "truncated": ("truncated", lambda: VendorFile().build()[:3000], MCAP),
    "corrupt": ("corrupt", lambda: VendorFile().build() + b"\x00", MCAP),
    "unknown_profile": ("unknown_profile", lambda: VendorFile(profile="ros2").build(), MCAP),
    "unknown_version": ("unknown_version", lambda: VendorFile(version="3").build(), MCAP),
    "unsupported_encoding": (
        "unsupported_encoding",
        lambda: VendorFile(message_encodings={"/pad_load/2/left": "cdr"}).build(),
        MCAP,
    ),
    "invalid_record": (
        "invalid_record",
        lambda: VendorFile(records={"/pass": _pass_record(direction="north")}).build(),
        MCAP,
    ),
    "missing_channel": ("missing_channel", lambda: VendorFile(preview=False).build(), MCAP),
    "duplicate_channel": (
        "duplicate_channel",
        lambda: VendorFile(duplicate_topic="/pad_load/2/right").build(),
        MCAP,
    ),
    "inconsistent_channels": (
        "inconsistent_channels",
        lambda: VendorFile(counts={"/pad_load/2/left": 800}).build(),
        MCAP,
    ),
    "bad_timestamps": (
        "bad_timestamps",
        lambda: VendorFile(block_times={"/pad_load/2/right": {1: T0 + 60_000_000}}).build(),
        MCAP,
    ),
    "non_finite": ("non_finite", _non_finite, MCAP),
    "unknown_unit": (
        "unknown_unit",
        lambda: VendorFile(channel_meta={"/pad_load/1/right": {"unit": "kg"}}).build(),
        MCAP,
    ),
    "empty_pass": ("empty_pass", lambda: VendorFile(sensors=[]).build(), MCAP),
    "too_long": ("too_long", lambda: VendorFile(n=6_000).build(), MCAP),
    "layout_mismatch": (
        "layout_mismatch",
        lambda: VendorFile(records={"/station": _station(sleepers=[1, 2])}).build(),
        MCAP,
    ),
    "json_not_json": ("not_json", lambda: b"{this is not json", "application/json"),
    "json_unknown_profile": (
        "unknown_profile",
        lambda: _json_form(profile="other"),
        "application/json",
    ),
    "json_invalid_record": (
        "invalid_record",
        lambda: _json_form(layout={"sleeper_spacing_m": -1}),
        "application/json",
    ),
    "multipart_truncated": (
        "truncated",
        lambda: VendorFile().build()[:2000],
        "multipart",
    ),
    "multipart_without_file": ("bad_upload", lambda: b"", "multipart-empty"),
}


@pytest.mark.parametrize("case", list(BAD_FILES), ids=list(BAD_FILES))
def test_bad_file_is_422_with_its_code_and_nothing_is_stored(service: Service, case: str) -> None:
    code, make, content_type = BAD_FILES[case]
    data = make()
    if content_type == "multipart":
        data, content_type = multipart(data)
    elif content_type == "multipart-empty":
        data, content_type = multipart(b"x", field_name="other", filename="")
        data = data.replace(b'; filename=""', b"")
    before = (service.total_passes(), service.stored_files())
    answer = service.upload(data, content_type=content_type)
    assert answer.status == 422, answer.body
    detail = answer.json()["detail"]
    assert detail["code"] == code, detail
    assert detail["message"]
    assert (service.total_passes(), service.stored_files()) == before
    assert service.temp_files() == []


def test_oversize_body_is_413_and_nothing_is_stored(service: Service) -> None:
    before = (service.total_passes(), service.stored_files())
    big = b"\x89MCAP0\r\n" + b"\x00" * MAX_UPLOAD
    answer = service.upload(big)
    assert answer.status == 413 and answer.code == "too_large"

    def chunks() -> Iterator[bytes]:  # no Content-Length: the cap holds while streaming
        for _ in range(MAX_UPLOAD // 65_536 + 2):
            yield b"\x00" * 65_536

    answer = service.server.request(
        "POST",
        "/api/v1/passes",
        chunks(),
        key=service.keys["ingest"],
        headers={"Content-Type": MCAP},
    )
    assert answer.status == 413 and answer.code == "too_large"
    assert (service.total_passes(), service.stored_files()) == before
    assert service.temp_files() == []


def test_unsupported_content_type_is_415(service: Service) -> None:
    answer = service.upload(b"a,b\n1,2\n", content_type="text/csv")
    assert answer.status == 415 and answer.code == "unsupported_media_type"


# --- listing and reports ------------------------------------------------------------------


def test_list_filters_by_station_time_and_status_and_pages(service: Service) -> None:
    station = unique_station()
    t0 = datetime(2025, 6, 1, tzinfo=UTC)
    for i in range(5):
        data = station_mcap(station, seed=200 + i, start=t0 + timedelta(hours=i))
        assert service.upload(data).status == 202
    key = service.keys["read"]

    def page(query: str) -> dict[str, Any]:
        answer = service.server.get(f"/api/v1/passes?station={station}&{query}", key)
        assert answer.status == 200, answer.body
        return answer.json()  # type: ignore[no-any-return]

    everything = page("limit=10")
    assert everything["total"] == 5 and everything["next"] is None
    times = [p["recorded_at"] for p in everything["items"]]
    assert times == sorted(times, reverse=True)
    window = page("since=2025-06-01T01:00:00Z&until=2025-06-01T03:00:00%2B00:00")
    assert [p["recorded_at"] for p in window["items"]] == [
        "2025-06-01T02:00:00Z",
        "2025-06-01T01:00:00Z",
    ]
    assert page("status=queued")["total"] == 5
    assert page("status=processed")["total"] == 0
    first = page("limit=2")
    assert len(first["items"]) == 2 and "offset=2" in first["next"]
    last = page("limit=2&offset=4")
    assert len(last["items"]) == 1 and last["next"] is None
    assert service.server.get("/api/v1/passes?status=bogus", key).status == 422
    assert service.server.get("/api/v1/passes?since=2025-06-01T00:00:00", key).status == 422


def test_unknown_pass_and_job_are_404(service: Service) -> None:
    key = service.keys["read"]
    for path in ("/api/v1/passes/987654", "/api/v1/passes/987654/raw", "/api/v1/jobs/987654"):
        answer = service.server.get(path, key)
        assert answer.status == 404 and answer.code == "not_found", path


def test_report_sort_parameter(service: Service) -> None:
    answer = service.upload(station_mcap(unique_station(), seed=300))
    url = answer.json()["url"]
    key = service.keys["read"]
    assert service.server.get(f"{url}?sort=severity", key).json()["sort"] == "severity"
    assert service.server.get(f"{url}?sort=worst", key).status == 422


# --- jobs ---------------------------------------------------------------------------------


def test_a_failed_job_keeps_its_error_and_can_be_retried(service: Service) -> None:
    answer = service.upload(station_mcap(unique_station(), seed=400))
    body = answer.json()
    raw = next(p for p in service.stored_files() if p.name.startswith(body["sha256"]))
    kept = raw.read_bytes()
    raw.unlink()
    service.worker_once()
    read = service.keys["read"]
    job = service.server.get(body["job_url"], read).json()
    assert job["status"] == "failed" and job["error_code"] == "raw_missing", job
    assert raw.name in job["error_message"]
    report = service.server.get(body["url"], read).json()
    assert report["status"] == "failed" and report["error_code"] == "raw_missing"

    raw.write_bytes(kept)
    retry = service.server.request("POST", f"{body['job_url']}/retry", key=service.keys["admin"])
    assert retry.status == 202 and retry.json()["status"] == "queued", retry.body
    again = service.server.request("POST", f"{body['job_url']}/retry", key=service.keys["admin"])
    assert again.status == 409 and again.code == "not_failed"
    service.worker_once()
    job = service.server.get(body["job_url"], read).json()
    report = service.server.get(body["url"], read).json()
    # the retried job assesses the small synthetic pass: processed, its consist's wheels reported
    assert job["status"] == "succeeded", job
    assert report["status"] == "processed" and report["summary"]["wheels"] > 0, report


# --- auth ---------------------------------------------------------------------------------

ROUTES: list[tuple[str, str, bytes | None, str]] = [
    ("GET", "/api/v1/passes", None, "read"),
    ("GET", "/api/v1/passes/987654", None, "read"),
    ("GET", "/api/v1/passes/987654/raw", None, "read"),
    ("POST", "/api/v1/passes", b"not a recording", "ingest"),
    ("GET", "/api/v1/jobs/987654", None, "read"),
    ("POST", "/api/v1/jobs/987654/retry", None, "admin"),
    ("GET", "/api/v1/policy", None, "read"),
    ("GET", "/api/v1/library", None, "read"),
    ("GET", "/api/v1/keys", None, "admin"),
    ("POST", "/api/v1/keys", b'{"role": "read", "name": "matrix"}', "admin"),
    ("DELETE", "/api/v1/keys/987654", None, "admin"),
]
CALLERS = ("none", "unknown", *ROLES)


@pytest.mark.parametrize("caller", CALLERS)
@pytest.mark.parametrize(
    "route", ROUTES, ids=[f"{m} {p.removeprefix('/api/v1')}" for m, p, _, _ in ROUTES]
)
def test_roles_by_route(
    service: Service, route: tuple[str, str, bytes | None, str], caller: str
) -> None:
    method, path, body, needed = route
    key = {"none": None, "unknown": "sw_not-a-key"}.get(caller, service.keys.get(caller))
    headers = {"Content-Type": "application/json" if "keys" in path else MCAP}
    answer = service.server.request(method, path, body, key=key, headers=headers)
    if caller in ("none", "unknown"):
        assert answer.status == 401, answer.body
        assert answer.headers["www-authenticate"] == "Bearer"
        assert answer.code == ("unauthenticated" if caller == "none" else "invalid_key")
    elif caller == needed or caller == "admin":
        assert answer.status not in (401, 403), answer.body
    else:
        assert answer.status == 403 and answer.code == "forbidden", answer.body


def test_health_and_docs_need_no_key(service: Service) -> None:
    assert service.server.get("/healthz").json() == {"status": "ok"}
    ready = service.server.get("/readyz")
    checks = ready.json()["checks"]
    assert checks["database"]["ok"] is True
    assert ready.status == (200 if all(c["ok"] for c in checks.values()) else 503)
    assert service.server.get("/openapi.json").status == 200


def test_a_revoked_key_is_refused(service: Service) -> None:
    admin = service.keys["admin"]
    created = service.server.request(
        "POST",
        "/api/v1/keys",
        b'{"role": "read"}',
        key=admin,
        headers={"Content-Type": "application/json"},
    ).json()
    assert service.server.get("/api/v1/passes", created["key"]).status == 200
    listed = service.server.get("/api/v1/keys", admin).json()
    assert created["id"] in [k["id"] for k in listed]
    assert all("key" not in k for k in listed)
    assert (
        service.server.request("DELETE", f"/api/v1/keys/{created['id']}", key=admin).status == 204
    )
    answer = service.server.get("/api/v1/passes", created["key"])
    assert answer.status == 401 and answer.code == "invalid_key"


def test_keys_are_never_logged(service: Service) -> None:
    for key in service.keys.values():
        assert service.server.get("/api/v1/passes?limit=1", key).status in (200, 403)
    log = service.server.log_text()
    assert "POST /api/v1/passes" in log
    for key in service.keys.values():
        assert key not in log and key[len("sw_") :] not in log


# --- policy, library, OpenAPI -------------------------------------------------------------


@pytest.mark.parametrize("path", ["/api/v1/policy", "/api/v1/library"])
def test_policy_and_library_describe_themselves(service: Service, path: str) -> None:
    answer = service.server.get(path, service.keys["read"])
    assert answer.status == 200 and isinstance(answer.json(), dict), answer.body
    if path.endswith("library"):
        # the library the assessor uses, self-described by its manifest
        assert len(answer.json()["model_hash"]) == 64 and answer.json()["entries"] > 0


def test_openapi_documents_every_route_with_examples(service: Service) -> None:
    spec = service.server.get("/openapi.json").json()
    paths = spec["paths"]
    for method, path, _, _ in ROUTES:
        template = path.replace("987654", "{pass_id}" if "passes" in path else "{job_id}")
        template = template.replace("keys/{job_id}", "keys/{key_id}")
        assert method.lower() in paths[template], template
    upload = paths["/api/v1/passes"]["post"]
    assert set(upload["requestBody"]["content"]) == {
        "application/vnd.mcap",
        "multipart/form-data",
        "application/json",
    }
    assert {"200", "202", "401", "403", "413", "422"} <= set(upload["responses"])
    schemas = spec["components"]["schemas"]
    for name in ("PassAccepted", "PassSummary", "WheelReport", "JobOut", "Error", "KeyCreated"):
        assert schemas[name].get("examples"), name
    assert spec["components"]["securitySchemes"]["HTTPBearer"]["scheme"] == "bearer"


def test_report_cache_keys_on_the_state_and_stays_within_its_size() -> None:
    from service.fleet.report import ReportCache, etag_matches, etag_of

    cache = ReportCache(max_bytes=400)
    entry = cache.put(1, ("consist", "json", False), ("state", 1), b"x" * 100, "application/json")
    assert entry.etag == etag_of(b"x" * 100) != etag_of(b"x" * 101)
    assert cache.get(1, ("consist", "json", False), ("state", 1)) == entry
    assert cache.get(1, ("consist", "json", False), ("state", 2)) is None  # the pass changed
    assert cache.get(1, ("severity", "json", False), ("state", 1)) is None
    assert cache.get(2, ("consist", "json", False), ("state", 1)) is None
    for pass_id in range(2, 6):
        cache.put(pass_id, "v", "s", b"y" * 100, "application/json")
    assert cache.size <= 400 and len(cache.entries) == 4
    assert cache.get(1, ("consist", "json", False), ("state", 1)) is None  # the oldest went
    big = cache.put(9, "v", "s", b"z" * 200, "application/json")  # over a quarter: not kept
    assert cache.get(9, "v", "s") is None and big.body == b"z" * 200
    assert etag_matches(entry.etag, entry.etag) and etag_matches(f"W/{entry.etag}", entry.etag)
    assert etag_matches(f'"a", {entry.etag}', entry.etag) and etag_matches("*", entry.etag)
    assert not etag_matches(None, entry.etag) and not etag_matches('"a"', entry.etag)


def test_serve_with_two_api_processes(tmp_path: Path) -> None:
    """``serve --workers 2`` (SCALEWATCH_WORKERS): uploads and reports over either process; the
    ETag of a report is the same from both (a hash of its bytes)."""
    server = Server(tmp_path / "data", "", {"workers": 2, "embedded_worker": False}).start()
    try:
        key = scalewatch("keys", "create", "--role", "admin", env=server.env).stdout.strip()
        accepted = server.upload(station_mcap(unique_station(), seed=4242), key)
        assert accepted.status == 202, accepted.body
        url = accepted.json()["url"]
        first = server.get(url, key)
        assert first.status == 200 and first.json()["status"] == "queued"
        etag = first.headers["etag"]
        for _ in range(12):  # new connections: both processes answer some
            answer = server.get(url, key, headers={"If-None-Match": etag})
            assert answer.status == 304 and answer.headers["etag"] == etag
            assert server.get(url, key).body == first.body
    finally:
        server.stop()
    assert server.process is not None and server.process.returncode == 0, server.log_text()
