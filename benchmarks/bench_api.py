"""The HTTP API under load, on SQLite and PostgreSQL: report GETs, upload to report, uploads.

Starts ``scalewatch serve`` (one uvicorn process, or ``--workers N``; no embedded worker), then
drives it from a second process on the loopback (this script with ``--client``), for a bounded
time each:

- report GETs per second and p50 / p99 latency at a fixed concurrency, of the report of a
  60-axle pass (120 wheels);
- upload to report for the 60-axle pass: the upload (202, stored), then its report with every
  wheel. With ``detector.assessment`` a ``scalewatch worker`` assesses it (started and warmed
  up before the upload, as a deployed worker is; its start-up time is printed); without, the 120
  assessment rows (contract-shaped) are stored through the worker's storage path
  (``jobs.complete``) and the time printed is upload + storing + the first report GET;
- uploads per minute sustained (small distinct passes, a few clients at once);
- errors (non-2xx, connection errors) and lost passes (a 202 whose pass is not listed after).

Beside the report GETs it prints the CPU time per GET of the server (every process of it) and of
the client: on a shared, busy machine the rate and the latencies follow what the others leave,
the CPU per request much less.

Goals on 2 cores: ≥ 500 report GETs/s with p99 ≤ 50 ms, upload to report ≤ 3 s, no error, no
lost pass.

    python benchmarks/bench_api.py [--postgres postgresql://…] [--duration-s 10] [--workers 2]
"""

from __future__ import annotations

import argparse
import http.client
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def _client(args: argparse.Namespace) -> None:
    """The load generator (a process of its own): prints one JSON line."""
    host, port = args.client.split(":")
    stop = time.monotonic() + args.duration_s
    latencies: list[float] = []
    errors = [0]
    accepted: list[int] = []
    lock = threading.Lock()
    files = sorted(Path(args.files).iterdir()) if args.files else []
    cursor = [0]

    def loop() -> None:
        conn = http.client.HTTPConnection(host, int(port), timeout=30)
        headers = {"Authorization": f"Bearer {args.key}"}
        while time.monotonic() < stop:
            body = None
            method, path = "GET", args.path
            if files:
                with lock:
                    if cursor[0] >= len(files):
                        return
                    body = files[cursor[0]].read_bytes()
                    cursor[0] += 1
                method, path = "POST", "/api/v1/passes"
                headers["Content-Type"] = "application/vnd.mcap"
            started = time.perf_counter()
            try:
                conn.request(method, path, body=body, headers=headers)
                answer = conn.getresponse()
                data = answer.read()
                ok = 200 <= answer.status < 300
            except OSError:
                ok, data = False, b""
                conn.close()
                conn = http.client.HTTPConnection(host, int(port), timeout=30)
            elapsed = time.perf_counter() - started
            with lock:
                latencies.append(elapsed)
                if not ok:
                    errors[0] += 1
                elif files:
                    accepted.append(json.loads(data)["id"])
        conn.close()

    threads = [threading.Thread(target=loop) for _ in range(args.concurrency)]
    began = time.monotonic()
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    wall = time.monotonic() - began
    usage = resource.getrusage(resource.RUSAGE_SELF)
    print(
        json.dumps(
            {
                "latencies": latencies,
                "errors": errors[0],
                "wall_s": wall,
                "accepted": accepted,
                "cpu_s": usage.ru_utime + usage.ru_stime,
            }
        )
    )


def _run_client(
    base_port: int, key: str, duration_s: float, concurrency: int, path: str = "", files: str = ""
) -> dict[str, Any]:
    command = [
        sys.executable,
        __file__,
        "--client",
        f"127.0.0.1:{base_port}",
        "--key",
        key,
        "--duration-s",
        str(duration_s),
        "--concurrency",
        str(concurrency),
        "--path",
        path,
        "--files",
        files,
    ]
    out = subprocess.run(command, capture_output=True, text=True, check=True, cwd=ROOT)
    return json.loads(out.stdout)  # type: ignore[no-any-return]


def _tree_cpu_s(pid: int) -> float:
    """CPU seconds (user + system) of a process and its live descendants (Linux ``/proc``)."""
    tick = os.sysconf("SC_CLK_TCK")
    stats: dict[int, tuple[int, float]] = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        stats[int(entry.name)] = (int(fields[1]), (int(fields[11]) + int(fields[12])) / tick)
    tree, total, grew = {pid}, 0.0, True
    while grew:
        grew = False
        for child, (parent, _) in stats.items():
            if parent in tree and child not in tree:
                tree.add(child)
                grew = True
    for member in tree:
        total += stats.get(member, (0, 0.0))[1]
    return total


def _percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))]


def _start_worker(env: dict[str, str]) -> tuple[subprocess.Popen[str], float]:
    """``scalewatch worker`` at log level info; returns once it logs that it is ready."""
    started = time.perf_counter()
    worker = subprocess.Popen(
        [sys.executable, "-m", "service.cli", "worker"],
        env={**env, "SCALEWATCH_LOG_LEVEL": "info"},
        cwd=ROOT,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert worker.stderr is not None
    for line in worker.stderr:
        if " ready " in line:
            break
    else:
        raise SystemExit(f"the worker stopped before it was ready (exit {worker.wait()})")
    ready_s = time.perf_counter() - started
    # keep reading its log so that it never blocks on a full pipe
    threading.Thread(target=worker.stderr.read, daemon=True).start()
    return worker, ready_s


def bench(kind: str, url: str, duration_s: float, concurrency: int, workers: int = 1) -> None:
    from sqlalchemy import select

    from benchmarks.bench_recording import synthetic_pass
    from detector.recording import write_pass
    from service.store.db import make_engine, make_sessionmaker
    from service.store.models import Job
    from tests.fleet_helpers import take, wheel
    from tests.service_helpers import Server, scalewatch, station_mcap

    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        data_dir = root / "data"
        url = url or f"sqlite:///{data_dir / 'scalewatch.db'}"
        settings = {"embedded_worker": False, "log_level": "warning", "workers": workers}
        server = Server(data_dir, url, settings)
        server.start()
        try:
            key = scalewatch("keys", "create", "--role", "admin", env=server.env).stdout.strip()
            big = root / "train.mcap"
            write_pass(synthetic_pass(), big)
            data = big.read_bytes()
            sessions = make_sessionmaker(make_engine(server.env["SCALEWATCH_DATABASE_URL"]))
            worker = None
            try:
                import detector.assessment  # noqa: F401

                # a running worker, as in service: started and warmed up before the train comes
                worker, ready_s = _start_worker(server.env)
            except ImportError:
                pass
            started = time.perf_counter()
            answer = server.upload(data, key)
            upload_s = time.perf_counter() - started
            assert answer.status == 202, answer.body
            accepted = answer.json()
            if worker is not None:
                while server.get(accepted["url"], key).json()["status"] not in (
                    "processed",
                    "failed",
                ):
                    time.sleep(0.02)
                worker.terminate()
                worker.wait(timeout=30)
                how = f"assessed by a running worker (its start and warm-up: {ready_s:.1f} s)"
            else:
                rows = [
                    wheel(a % 4 + 1, s, "exceeds" if a == 5 else "ok", 0.1, vehicle=a // 4 + 1)
                    for a in range(60)
                    for s in ("left", "right")
                ]
                from service.pipeline import jobs

                jobs.complete(sessions, take(sessions, accepted["job_id"]), rows, 0.0)
                how = "assessment rows stored by the worker's path (no assessor yet)"
            report = server.get(accepted["url"], key)
            to_report_s = time.perf_counter() - started
            wheels = report.json()["summary"]["wheels"]
            print(
                f"[{kind}] upload of a 60-axle pass ({len(data) / 1e6:.1f} MB): "
                f"{upload_s:.2f} s to 202; to its report ({wheels} wheels): "
                f"{to_report_s:.2f} s — {how}"
            )

            path = accepted["url"]
            assert server.process is not None
            cpu_before = _tree_cpu_s(server.process.pid)
            load = _run_client(server.port, key, duration_s, concurrency, path=path)
            server_cpu_s = _tree_cpu_s(server.process.pid) - cpu_before
            lat = load["latencies"]
            print(
                f"[{kind}] report GETs ({workers} API process{'es' if workers > 1 else ''}), "
                f"{concurrency} at once for {load['wall_s']:.1f} s: "
                f"{len(lat) / load['wall_s']:.0f}/s, p50 {1000 * statistics.median(lat):.1f} ms,"
                f" p99 {1000 * _percentile(lat, 0.99):.1f} ms, errors {load['errors']}; CPU per "
                f"GET: server {1000 * server_cpu_s / max(1, len(lat)):.2f} ms, client "
                f"{1000 * load['cpu_s'] / max(1, len(lat)):.2f} ms"
            )

            files = root / "small"
            files.mkdir()
            n_files = 400
            for i in range(n_files):
                (files / f"{i:05d}.mcap").write_bytes(station_mcap("BENCH", seed=10_000 + i))
            load = _run_client(server.port, key, duration_s, 4, files=str(files))
            ids = set(load["accepted"])
            with sessions() as session:
                stored = set(session.scalars(select(Job.pass_id)).all())
            lost = len(ids - stored)
            per_minute = 60 * len(ids) / load["wall_s"]
            print(
                f"[{kind}] uploads sustained, 4 clients: {per_minute:.0f}/min "
                f"({len(ids)} in {load['wall_s']:.1f} s), errors {load['errors']}, "
                f"lost passes {lost}"
            )
        finally:
            server.stop()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--postgres", default=None, help="a PostgreSQL database URL to use too")
    parser.add_argument("--duration-s", type=float, default=10.0)
    parser.add_argument("--concurrency", type=int, default=16)
    parser.add_argument("--workers", type=int, default=1, help="API processes of serve")
    parser.add_argument("--client", default=None, help=argparse.SUPPRESS)
    parser.add_argument("--key", default=None, help=argparse.SUPPRESS)
    parser.add_argument("--path", default="", help=argparse.SUPPRESS)
    parser.add_argument("--files", default="", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.client:
        _client(args)
        return
    bench("sqlite", "", args.duration_s, args.concurrency, args.workers)
    if args.postgres:
        bench("postgresql", args.postgres, args.duration_s, args.concurrency, args.workers)


if __name__ == "__main__":
    main()
