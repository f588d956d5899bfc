"""Hostile uploads against a real ``scalewatch serve`` on SQLite and on PostgreSQL (issue 21):
decompression bombs (an MCAP chunk, a zip), multipart bodies a browser or a fuzzer sends, and
JSON passes no station records.

Each is answered by a clear 4xx with its documented code, nothing of it is stored (the pass
list, the raw files, the temporary files), and the server's resident memory is within 50 MB of
what it was before. The HTTP client's timeout is a guard against a hang only: timings are in
``benchmarks/bench_security.py``, never asserted.
"""

from __future__ import annotations

import json
import socket
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from tests.security.hostile import (
    bomb_mcap,
    json_many_channels,
    json_pass,
    json_with_rate,
    tar_bomb,
    zip_bomb,
)
from tests.service_helpers import (
    Response,
    Server,
    database_for,
    multipart,
    role_keys,
    scalewatch,
    station_mcap,
    unique_station,
    wait_for,
)

MAX_UPLOAD = 64 << 20
RSS_SLACK = 50 << 20
GUARD_S = 30.0
"""HTTP timeout: a guard against a hang, not a timing."""
BROWSER_BOUNDARY = "----WebKitFormBoundaryAbC123"


@dataclass
class Service:
    server: Server
    keys: dict[str, str]
    kind: str

    @property
    def data_dir(self) -> Path:
        return self.server.data_dir

    def rss(self) -> int:
        """Resident memory of the server process [bytes] (VmRSS)."""
        assert self.server.process is not None
        status = Path(f"/proc/{self.server.process.pid}/status").read_text()
        line = next(x for x in status.splitlines() if x.startswith("VmRSS:"))
        return int(line.split()[1]) * 1024

    def stored(self) -> tuple[int, int]:
        """Passes in the list and raw files on disk."""
        answer = self.server.get("/api/v1/passes?limit=1", self.keys["read"])
        assert answer.status == 200, answer.body
        raw = self.data_dir / "raw"
        files = sum(1 for p in raw.rglob("*") if p.is_file()) if raw.exists() else 0
        return int(answer.json()["total"]), files

    def temp_files(self) -> list[Path]:
        tmp = self.data_dir / "tmp"
        return sorted(tmp.iterdir()) if tmp.exists() else []

    def post(self, path: str, body: bytes, content_type: str) -> Response:
        return self.server.request(
            "POST",
            path,
            body,
            key=self.keys["ingest"],
            headers={"Content-Type": content_type},
            timeout=GUARD_S,
        )


@dataclass(frozen=True)
class Outcome:
    """What a hostile upload did: the answer, and whether the server kept nothing of it."""

    status: int
    code: str | None
    nothing_stored: bool
    no_temp_files: bool
    memory_back: bool
    rss_delta_mb: float

    def summary(self) -> tuple[int, str | None, bool, bool, bool]:
        return (self.status, self.code, self.nothing_stored, self.no_temp_files, self.memory_back)


def hostile(service: Service, send: Callable[[], Response]) -> Outcome:
    before_rss, before = service.rss(), service.stored()
    answer = send()
    delta = service.rss() - before_rss
    return Outcome(
        answer.status,
        answer.code,
        service.stored() == before,
        service.temp_files() == [],
        delta < RSS_SLACK,
        delta / 1e6,
    )


def _warm_up(service: Service) -> None:
    """Benign requests on every route under test, so that what they import and cache is in
    the memory measured before each hostile upload."""
    station = unique_station("WARM")
    data = station_mcap(station, seed=900)
    assert service.post("/api/v1/passes", data, "application/vnd.mcap").status == 202
    body, content_type = multipart(station_mcap(station, seed=901))
    assert service.post("/api/v1/passes", body, content_type).status == 202
    assert service.post("/api/v1/passes/batch", body, content_type).status == 200
    document = json.dumps(json_pass(station, seed=902)).encode()
    assert service.post("/api/v1/passes", document, "application/json").status == 202
    assert service.post("/api/v1/assess", b"not json", "application/json").status == 422
    assert service.post("/api/v1/passes", data[:-40], "application/vnd.mcap").status == 422


@pytest.fixture(scope="module", params=["sqlite", "postgresql"])
def service(
    request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[Service]:
    root = tmp_path_factory.mktemp(f"security-{request.param}")
    data_dir = root / "data"
    url = database_for(request, data_dir)
    server = Server(
        data_dir, url, settings={"embedded_worker": False, "max_upload_bytes": MAX_UPLOAD}
    )
    server.start()
    try:
        keys = role_keys(server, ("read", "ingest"), "security")
        svc = Service(server, keys, request.param)
        _warm_up(svc)
        yield svc
    finally:
        server.stop()


@pytest.fixture(scope="module")
def tar_bomb_file(tmp_path_factory: pytest.TempPathFactory) -> bytes:
    """5 × 400 MiB of zeros in a 9 MB tar.gz, built once."""
    return tar_bomb(tmp_path_factory.mktemp("bombs") / "bomb.tar.gz").read_bytes()


@pytest.fixture(scope="module")
def zip_bomb_file(tmp_path_factory: pytest.TempPathFactory) -> bytes:
    """5 × 400 MiB of zeros in a 2 MB zip (issue 21), built once."""
    return zip_bomb(tmp_path_factory.mktemp("bombs") / "bomb.zip").read_bytes()


# --- decompression bombs ------------------------------------------------------------------


def test_a_bomb_chunk_is_refused_on_upload(service: Service) -> None:
    data = bomb_mcap()
    outcome = hostile(service, lambda: service.post("/api/v1/passes", data, "application/vnd.mcap"))
    assert outcome.summary() == (422, "uncompressed_too_large", True, True, True), outcome


def test_a_bomb_chunk_is_refused_by_assess(service: Service) -> None:
    data = bomb_mcap()
    outcome = hostile(service, lambda: service.post("/api/v1/assess", data, "application/vnd.mcap"))
    assert outcome.summary() == (422, "uncompressed_too_large", True, True, True), outcome


def test_a_bomb_chunk_in_a_batch_is_refused_as_that_file(service: Service) -> None:
    body, content_type = multipart(bomb_mcap(), filename="bomb.mcap")
    answers: list[Response] = []

    def send() -> Response:
        answers.append(service.post("/api/v1/passes/batch", body, content_type))
        return answers[-1]

    outcome = hostile(service, send)
    result = answers[0].json()["results"][0] if outcome.status == 200 else {}
    assert (
        outcome.status,
        result.get("status"),
        result.get("code"),
        outcome.nothing_stored,
        outcome.no_temp_files,
        outcome.memory_back,
    ) == (200, 422, "uncompressed_too_large", True, True, True), (outcome, answers[0].body)


def test_a_zip_bomb_is_refused_whole_before_anything_is_extracted(
    service: Service, zip_bomb_file: bytes
) -> None:
    outcome = hostile(
        service,
        lambda: service.post("/api/v1/passes/batch", zip_bomb_file, "application/zip"),
    )
    assert outcome.summary() == (413, "archive_too_large", True, True, True), outcome


def test_a_tar_gz_bomb_is_refused_whole(service: Service, tar_bomb_file: bytes) -> None:
    outcome = hostile(
        service,
        lambda: service.post("/api/v1/passes/batch", tar_bomb_file, "application/gzip"),
    )
    assert outcome.summary() == (413, "archive_too_large", True, True, True), outcome


# --- multipart ----------------------------------------------------------------------------


def _browser_form(data: bytes, filename: str = "pass.mcap") -> tuple[bytes, str]:
    """A multipart form as a browser sends it: a mixed-case boundary."""
    b = BROWSER_BOUNDARY
    body = (
        f'--{b}\r\nContent-Disposition: form-data; name="file"; filename="{filename}"\r\n'
        "Content-Type: application/octet-stream\r\n\r\n"
    ).encode() + data
    body += f"\r\n--{b}--\r\n".encode()
    return body, f"multipart/form-data; boundary={b}"


def test_a_browsers_mixed_case_boundary_is_kept_and_the_pass_stored(service: Service) -> None:
    station = unique_station("MPB")
    body, content_type = _browser_form(station_mcap(station, seed=11))
    answer = service.post("/api/v1/passes", body, content_type)
    listed = service.server.get(f"/api/v1/passes?station={station}", service.keys["read"])
    assert (answer.status, listed.json()["total"]) == (202, 1), answer.body


def test_a_browsers_mixed_case_boundary_works_for_a_batch(service: Service) -> None:
    station = unique_station("MPB")
    body, content_type = _browser_form(station_mcap(station, seed=12))
    answer = service.post("/api/v1/passes/batch", body, content_type)
    listed = service.server.get(f"/api/v1/passes?station={station}", service.keys["read"])
    assert (answer.status, answer.json()["accepted"], listed.json()["total"]) == (200, 1, 1), (
        answer.body
    )


GARBAGE = {
    "no-boundary-in-body": (b"garbage, not a form at all", "multipart/form-data; boundary=XyZ"),
    "bad-part-header": (b"--XyZ\r\nno colon in this header\r\n\r\nabc\r\n--XyZ--\r\n", None),
    "binary": (bytes(range(256)) * 64, None),
    "cut-inside-the-part": (
        b'--XyZ\r\nContent-Disposition: form-data; name="file"; filename="a.mcap"\r\n\r\n'
        b"\x89MCAP0\r\n and then nothing",
        None,
    ),
    "no-file-part": (
        b'--XyZ\r\nContent-Disposition: form-data; name="note"\r\n\r\nhi\r\n--XyZ--\r\n',
        None,
    ),
    "no-boundary-parameter": (b"--XyZ--\r\n", "multipart/form-data"),
    "boundary-case-differs": (
        b'--xyz\r\nContent-Disposition: form-data; name="file"; filename="a"\r\n\r\n'
        b"ab\r\n--xyz--\r\n",
        None,
    ),
}


@pytest.mark.parametrize("route", ["/api/v1/passes", "/api/v1/passes/batch"])
@pytest.mark.parametrize("case", sorted(GARBAGE))
def test_a_garbage_multipart_body_is_a_clear_422(service: Service, route: str, case: str) -> None:
    body, content_type = GARBAGE[case]
    outcome = hostile(
        service,
        lambda: service.post(route, body, content_type or "multipart/form-data; boundary=XyZ"),
    )
    assert outcome.summary() == (422, "bad_upload", True, True, True), outcome


# --- JSON passes no station records -------------------------------------------------------


def test_a_json_pass_of_twenty_thousand_channels_is_refused_at_upload(service: Service) -> None:
    data = json_many_channels(unique_station("JSN"), channels=20_000, samples=10)
    outcome = hostile(service, lambda: service.post("/api/v1/passes", data, "application/json"))
    assert outcome.summary() == (422, "too_many_channels", True, True, True), outcome


@pytest.mark.parametrize("rate", [1e308, "10000"], ids=["1e308", "string"])
def test_an_implausible_json_sample_rate_is_refused(service: Service, rate: object) -> None:
    data = json_with_rate(unique_station("JSN"), rate)
    outcome = hostile(service, lambda: service.post("/api/v1/passes", data, "application/json"))
    assert outcome.summary() == (422, "invalid_record", True, True, True), outcome


# --- partial uploads ----------------------------------------------------------------------


def test_partial_uploads_left_by_a_crash_are_removed_at_start(tmp_path: Path) -> None:
    data_dir = tmp_path / "data"
    server = Server(data_dir, "", {"embedded_worker": False}).start()
    created = scalewatch("keys", "create", "--role", "ingest", env=server.env)
    assert created.returncode == 0, created.stderr
    tmp = data_dir / "tmp"
    with socket.create_connection(("127.0.0.1", server.port), timeout=GUARD_S) as sock:
        sock.sendall(
            b"POST /api/v1/passes HTTP/1.1\r\nHost: x\r\nContent-Type: application/vnd.mcap\r\n"
            + f"Authorization: Bearer {created.stdout.strip()}\r\n".encode()
            + b"Content-Length: 1000000\r\n\r\n"
            + b"\x89MCAP0\r\n"
            + bytes(100_000)
        )
        wait_for(lambda: list(tmp.glob("*.part")), timeout=GUARD_S)
        server.kill()  # SIGKILL mid-upload: the partial file stays
    left = sorted(tmp.glob("*.part"))
    (tmp / "notes.txt").write_text("not an upload: kept")
    server.start()
    server.stop()
    assert (len(left), sorted(p.name for p in tmp.iterdir())) == (1, ["notes.txt"])
