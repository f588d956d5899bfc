"""Hostile uploads against a real ``scalewatch serve``: time to refusal and the server's memory.

For each upload of tests/security (a 1 GiB zstd chunk in a 33 KB MCAP, the same through
``/assess`` and a batch, a 2 MB zip and a 9 MB tar.gz of 5 × 400 MiB, garbage multipart
bodies, a JSON pass of 20 000 channels, implausible sample rates) it prints the answer (status
and code), the time from the request to the answer, and the server process's resident memory
(VmRSS) after minus before and its peak (VmHWM) after minus before. A valid upload is timed
beside them for scale. Also the detector's reader alone on the bomb chunk (in this process).

Issue 21 measured, before the bounds: the bomb chunk 50.8 s to refuse and +1.05 GB of memory
never released; the zip 7.2 s and 2 GB written to disk; the 20 000-channel pass accepted and
the worker stalled 27 s.

    python benchmarks/bench_security.py [--postgres postgresql://…] [--repeat 3]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import statistics
import sys
import tempfile
import time
import uuid
from collections.abc import Callable, Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def _status_kb(pid: int, field: str) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1])
    raise KeyError(field)


def bench_reader() -> None:
    from detector.errors import RecordingError
    from detector.recording import read_pass
    from tests.security.hostile import bomb_mcap, lying_chunk_mcap

    for name, data in (("bomb chunk (1 GiB)", bomb_mcap()), ("lying chunk", lying_chunk_mcap())):
        times = []
        code = None
        for _ in range(5):
            start = time.perf_counter()
            try:
                read_pass(io.BytesIO(data))
            except RecordingError as exc:
                code = exc.code.value
            times.append(time.perf_counter() - start)
        print(
            f"reader alone  {name:<34} {len(data):>10,} B  -> {code:<24} "
            f"{statistics.median(times) * 1e3:8.2f} ms (median of 5)"
        )


def bench_server(kind: str, url: str, repeat: int) -> None:
    from tests.security.hostile import (
        bomb_mcap,
        json_many_channels,
        json_pass,
        json_with_rate,
        tar_bomb,
        zip_bomb,
    )
    from tests.service_helpers import Response, Server, multipart, scalewatch, station_mcap

    with tempfile.TemporaryDirectory(prefix="bench-security-") as tmp:
        root = Path(tmp)
        server = Server(
            root / "data", url, settings={"embedded_worker": False, "max_upload_bytes": 64 << 20}
        ).start()
        try:
            created = scalewatch("keys", "create", "--role", "ingest", env=server.env)
            key = created.stdout.strip()
            pid = server.process.pid if server.process else 0

            def post(path: str, body: bytes, content_type: str) -> Response:
                return server.request(
                    "POST", path, body, key=key, headers={"Content-Type": content_type}, timeout=120
                )

            seeds = iter(range(1000, 10**6))

            def valid() -> tuple[bytes, str]:
                return station_mcap("BENCH-OK", seed=next(seeds)), "application/vnd.mcap"

            for _ in range(3):  # warm up: imports and caches of every route
                post("/api/v1/passes", *valid())
                post("/api/v1/passes/batch", *multipart(valid()[0]))
                post(
                    "/api/v1/passes",
                    json.dumps(json_pass("BENCH-OK", seed=next(seeds))).encode(),
                    "application/json",
                )
                post("/api/v1/assess", b"{}", "application/json")
            body_zip = zip_bomb(root / "bomb.zip").read_bytes()
            body_tar = tar_bomb(root / "bomb.tar.gz").read_bytes()
            bomb = bomb_mcap()
            bomb_form = multipart(bomb, filename="bomb.mcap")
            browser = "----WebKitFormBoundaryAbC123"
            cases: list[tuple[str, str, Callable[[], tuple[bytes, str]]]] = [
                ("valid MCAP (for scale)", "/api/v1/passes", valid),
                ("bomb chunk 1 GiB", "/api/v1/passes", lambda: (bomb, "application/vnd.mcap")),
                (
                    "bomb chunk via /assess",
                    "/api/v1/assess",
                    lambda: (bomb, "application/vnd.mcap"),
                ),
                ("bomb chunk in a batch", "/api/v1/passes/batch", lambda: bomb_form),
                ("zip 5 x 400 MiB", "/api/v1/passes/batch", lambda: (body_zip, "application/zip")),
                (
                    "tar.gz 5 x 400 MiB",
                    "/api/v1/passes/batch",
                    lambda: (body_tar, "application/gzip"),
                ),
                (
                    "garbage multipart",
                    "/api/v1/passes",
                    lambda: (bytes(range(256)) * 64, f"multipart/form-data; boundary={browser}"),
                ),
                (
                    "JSON 20 000 channels x 10",
                    "/api/v1/passes",
                    lambda: (json_many_channels("BENCH-J"), "application/json"),
                ),
                (
                    "JSON sample_rate_hz 1e308",
                    "/api/v1/passes",
                    lambda: (json_with_rate("BENCH-J", 1e308), "application/json"),
                ),
                (
                    'JSON sample_rate_hz "10000"',
                    "/api/v1/passes",
                    lambda: (json_with_rate("BENCH-J", "10000"), "application/json"),
                ),
            ]
            print(
                f"\n{kind}: scalewatch serve, pid {pid}, "
                f"RSS {_status_kb(pid, 'VmRSS') / 1e3:.0f} MB"
            )
            print(
                f"{'upload':<30} {'bytes':>10}  {'answer':<28} {'time ms':>8} "
                f"{'RSS delta MB':>12} {'peak delta MB':>13}"
            )
            for name, path, make in cases:
                times, rss, hwm = [], [], []
                answer = None
                for _ in range(repeat):
                    body, content_type = make()
                    rss0, hwm0 = _status_kb(pid, "VmRSS"), _status_kb(pid, "VmHWM")
                    start = time.perf_counter()
                    answer = post(path, body, content_type)
                    times.append(time.perf_counter() - start)
                    rss.append((_status_kb(pid, "VmRSS") - rss0) / 1e3)
                    hwm.append((_status_kb(pid, "VmHWM") - hwm0) / 1e3)
                assert answer is not None
                code = answer.code
                if path.endswith("/batch") and answer.status == 200:
                    result = answer.json()["results"][0]
                    code = f"file {result['status']} {result['code']}"
                print(
                    f"{name:<30} {len(body):>10,}  {answer.status} {code or '':<24} "
                    f"{statistics.median(times) * 1e3:8.1f} {max(rss):12.1f} {max(hwm):13.1f}"
                )
        finally:
            server.stop()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--postgres", default=None, help="also on this PostgreSQL database URL")
    parser.add_argument("--repeat", type=int, default=3, help="uploads of each kind (median)")
    args = parser.parse_args()
    bench_reader()
    bench_server("SQLite", "", args.repeat)
    if args.postgres:
        with _scratch_database(args.postgres) as url:
            bench_server("PostgreSQL", url, args.repeat)


@contextlib.contextmanager
def _scratch_database(admin_url: str) -> Iterator[str]:
    """A database of its own on the server of ``admin_url``, dropped after."""
    from sqlalchemy import text
    from sqlalchemy.engine import make_url

    from service.store.db import make_engine

    admin = make_engine(admin_url, isolation_level="AUTOCOMMIT")
    name = f"bench_security_{uuid.uuid4().hex[:12]}"
    with admin.connect() as conn:
        conn.execute(text(f'CREATE DATABASE "{name}"'))
    try:
        yield make_url(admin_url).set(database=name).render_as_string(hide_password=False)
    finally:
        with admin.connect() as conn:
            conn.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
        admin.dispose()


if __name__ == "__main__":
    main()
