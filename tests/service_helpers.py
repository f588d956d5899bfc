"""Helpers of the service tests: a real ``scalewatch serve`` in a subprocess, an HTTP client.

The client is the standard library's ``http.client`` (nothing of the service is imported to talk
to it), so that the tests see exactly what a station or an integrator sees over the wire.
"""

from __future__ import annotations

import http.client
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
import uuid
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime, timedelta
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any

from detector.passes import ns_from_datetime
from detector.recording import Pass, PassMetadata
from tests.test_recording import make_pass, mcap_bytes

ROOT = Path(__file__).resolve().parents[1]
TEST_LIBRARY = ROOT / "tests" / "data" / "assess" / "library-test"
"""The small signature library of the tests (the servers' ``SCALEWATCH_LIBRARY``)."""


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def service_env(data_dir: Path, database_url: str, **settings: object) -> dict[str, str]:
    """The environment of a service process: the data directory, the database, settings, and
    the tests' signature library (``SCALEWATCH_LIBRARY``; a ``library`` setting overrides it)."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("SCALEWATCH_")}
    env["SCALEWATCH_DATA_DIR"] = str(data_dir)
    env["SCALEWATCH_LIBRARY"] = str(TEST_LIBRARY)
    if database_url:  # empty: the embedded default, SQLite in the data directory
        env["SCALEWATCH_DATABASE_URL"] = database_url
    for name, value in settings.items():
        env[f"SCALEWATCH_{name.upper()}"] = (
            str(value).lower() if isinstance(value, bool) else str(value)
        )
    return env


def database_for(request: Any, data_dir: Path) -> str:
    """The database of a fixture parametrised ``sqlite`` / ``postgresql``: SQLite in
    ``data_dir``, or a new database of this session on the PostgreSQL server (which skips,
    saying why, where none is named)."""
    if request.param == "sqlite":
        return f"sqlite:///{data_dir / 'scalewatch.db'}"
    return str(request.getfixturevalue("postgres_database")())


def scalewatch(
    *args: str, env: Mapping[str, str], timeout: float = 120
) -> subprocess.CompletedProcess[str]:
    """Run the ``scalewatch`` command line in a subprocess."""
    return subprocess.run(
        [sys.executable, "-m", "service.cli", *args],
        env=dict(env),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


@dataclass
class Response:
    status: int
    headers: dict[str, str]
    body: bytes

    def json(self) -> Any:
        return json.loads(self.body)

    @property
    def code(self) -> str | None:
        """The error code of an error body (``{"detail": {"code": ...}}``)."""
        try:
            detail = self.json().get("detail")
        except (ValueError, AttributeError):
            return None
        return detail.get("code") if isinstance(detail, dict) else None


@dataclass
class Server:
    """``scalewatch serve`` on a free port of the loopback, its output in ``log``."""

    data_dir: Path
    database_url: str
    settings: dict[str, object] = field(default_factory=dict)
    port: int = 0
    process: subprocess.Popen[bytes] | None = None
    log: Path | None = None
    args: tuple[str, ...] = ()
    """More arguments of ``serve`` (e.g. ``--demo``)."""

    @property
    def env(self) -> dict[str, str]:
        return service_env(self.data_dir, self.database_url, **self.settings)

    @property
    def base(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def start(self, timeout: float = 60) -> Server:
        self.port = self.port or free_port()
        self.log = self.data_dir.parent / f"serve-{self.port}.log"
        stream = self.log.open("ab")
        self.process = subprocess.Popen(
            [sys.executable, "-m", "service.cli", "serve", "--port", str(self.port), *self.args],
            env=self.env,
            cwd=ROOT,
            stdout=stream,
            stderr=subprocess.STDOUT,
        )
        stream.close()
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                raise RuntimeError(f"serve exited {self.process.returncode}: {self.log_text()}")
            try:
                if self.request("GET", "/healthz").status == 200:
                    return self
            except OSError:
                pass
            time.sleep(0.1)
        raise RuntimeError(f"serve did not answer in {timeout} s: {self.log_text()}")

    def stop(self) -> None:
        if self.process is not None and self.process.poll() is None:
            self.process.send_signal(signal.SIGTERM)
            try:
                self.process.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()

    def kill(self) -> None:
        """SIGKILL: the process dies at once, as in a crash."""
        if self.process is not None:
            self.process.kill()
            self.process.wait()

    def log_text(self) -> str:
        return self.log.read_text(errors="replace") if self.log and self.log.exists() else ""

    def request(
        self,
        method: str,
        path: str,
        body: bytes | Iterable[bytes] | None = None,
        *,
        key: str | None = None,
        headers: Mapping[str, str] | None = None,
        timeout: float = 60,
    ) -> Response:
        all_headers = dict(headers or {})
        if key is not None:
            all_headers["Authorization"] = f"Bearer {key}"
        conn = http.client.HTTPConnection("127.0.0.1", self.port, timeout=timeout)
        try:
            try:
                if body is None or isinstance(body, bytes):
                    conn.request(method, path, body=body, headers=all_headers)
                else:
                    conn.request(
                        method, path, body=iter(body), headers=all_headers, encode_chunked=True
                    )
            except (BrokenPipeError, ConnectionResetError):
                pass  # the server answered before reading the whole body (413): read it
            answer = conn.getresponse()
            return Response(
                answer.status, {k.lower(): v for k, v in answer.getheaders()}, answer.read()
            )
        finally:
            conn.close()

    def get(self, path: str, key: str | None = None, **kwargs: Any) -> Response:
        return self.request("GET", path, key=key, **kwargs)

    def upload(
        self,
        data: bytes,
        key: str | None,
        content_type: str = "application/vnd.mcap",
        headers: Mapping[str, str] | None = None,
    ) -> Response:
        return self.request(
            "POST",
            "/api/v1/passes",
            data,
            key=key,
            headers={"Content-Type": content_type, **(headers or {})},
        )


def role_keys(server: Server, roles: Sequence[str], label: str = "test") -> dict[str, str]:
    """An ``admin`` key made with ``scalewatch keys create`` and, made with it over the API,
    one key per role of ``roles``: the keys by role."""
    created = scalewatch("keys", "create", "--role", "admin", env=server.env)
    assert created.returncode == 0, created.stderr
    keys = {"admin": created.stdout.strip()}
    for role in roles:
        answer = server.request(
            "POST",
            "/api/v1/keys",
            json.dumps({"role": role, "name": f"{label} {role}"}).encode(),
            key=keys["admin"],
            headers={"Content-Type": "application/json"},
        )
        assert answer.status == 201, answer.body
        keys[role] = answer.json()["key"]
    return keys


def multipart(
    data: bytes, filename: str = "pass.mcap", field_name: str = "file"
) -> tuple[bytes, str]:
    """A multipart/form-data body with one file part; the body and its content type."""
    boundary = uuid.uuid4().hex
    head = (
        f'--{boundary}\r\nContent-Disposition: form-data; name="note"\r\n\r\nhello\r\n'
        f'--{boundary}\r\nContent-Disposition: form-data; name="{field_name}"; '
        f'filename="{filename}"\r\nContent-Type: application/octet-stream\r\n\r\n'
    ).encode()
    body = head + data + f"\r\n--{boundary}--\r\n".encode()
    return body, f"multipart/form-data; boundary={boundary}"


def station_pass(station: str, *, seed: int, start: datetime | None = None, n: int = 1_200) -> Pass:
    """A small valid pass at ``station`` (distinct bytes for each seed)."""
    p = make_pass(n=n, seed=seed)
    start = start or datetime(2025, 3, 1, 12, 0, tzinfo=UTC) + timedelta(seconds=seed)
    metadata: PassMetadata = p.metadata.model_copy(
        update={"station_id": station, "start_time": start}
    )
    return Pass(
        samples=p.samples,
        sensors=p.sensors,
        sample_rate_hz=p.sample_rate_hz,
        start_time_ns=ns_from_datetime(start),
        metadata=metadata,
        layout=p.layout,
        truth=p.truth,
        detector=p.detector,
    )


def station_mcap(station: str, *, seed: int, start: datetime | None = None) -> bytes:
    return mcap_bytes(station_pass(station, seed=seed, start=start))


def unique_station(prefix: str = "T") -> str:
    return f"{prefix}-{uuid.uuid4().hex[:8]}"


def wait_for(predicate: Any, timeout: float = 30, step: float = 0.05) -> Any:
    """Poll ``predicate`` until it returns something true; that value (AssertionError after)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(step)
    raise AssertionError(f"not true after {timeout} s")


class Receiver:
    """A webhook receiver: ``http.server`` in a thread; answers the codes of ``script`` in turn
    (then 200) and keeps what it got."""

    def __init__(self, port: int, script: Sequence[int] = ()) -> None:
        self.got: list[tuple[dict[str, str], bytes, int]] = []
        self.script = list(script)
        outer = self

        class Handler(BaseHTTPRequestHandler):
            def do_POST(self) -> None:
                body = self.rfile.read(int(self.headers.get("Content-Length", "0")))
                code = outer.script.pop(0) if outer.script else 200
                outer.got.append(({k.lower(): v for k, v in self.headers.items()}, body, code))
                self.send_response(code)
                self.send_header("Content-Length", "0")
                self.end_headers()

            def log_message(self, *args: Any) -> None:
                pass

        self.httpd = ThreadingHTTPServer(("127.0.0.1", port), Handler)
        self.thread = threading.Thread(target=self.httpd.serve_forever, daemon=True)
        self.thread.start()

    def close(self) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()
