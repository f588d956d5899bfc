"""Dashboard speed: the overview loads and renders with 10,000 passes in the database.

The database (SQLite in a temporary data directory, migrated as ``scalewatch serve`` does) gets
``--passes`` passes through the service's models: ``--stations`` stations, one pass every few
minutes over ``--days`` days back from now (so that about a tenth of them fall in the
overview's 24 h), each a 4-axle wagon of 8 assessed wheels with a signature (80,000 assessments
by default), a job each, and an alarm for every wheel that is at ``watch`` or worse. Then a real
``scalewatch serve`` starts on it and Debian's headless Chromium (Playwright) opens the
dashboard with a read key, as a person would the second time (the key kept in the browser).

Figures: the time of ``GET /api/v1/overview`` alone (median of ``--repeat``) and the server's
CPU time for it, and the time from navigation start to the overview painted (stations, alarms
and passes in the page, and the frame after them laid out and painted), measured by the page
itself (``performance.now()``), cold (first load) and warm (median of ``--repeat`` reloads).
Goal of issue 13: ≤ 1 s. The machine's load average is printed with them: on a shared machine
the wall times follow it.

    python benchmarks/bench_dashboard.py [--passes 10000] [--repeat 5] [--screenshot PATH]
"""

from __future__ import annotations

import argparse
import http.client
import json
import os
import random
import statistics
import sys
import tempfile
import time
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sqlalchemy import insert, select  # noqa: E402

from service.store.db import make_engine, make_sessionmaker  # noqa: E402
from service.store.migrate import upgrade  # noqa: E402
from service.store.models import (  # noqa: E402
    Alarm,
    Assessment,
    Job,
    Pass,
    PassVehicle,
    Station,
    Vehicle,
    Wheel,
)
from tests.browser import chromium_path  # noqa: E402
from tests.service_helpers import Server, scalewatch  # noqa: E402
from tests.test_dashboard import signature  # noqa: E402

AXLES = 4
SIDES = ("left", "right")


def populate(url: str, passes: int, stations: int, days: float, seed: int = 0) -> dict[str, int]:
    """Fill the database through the models; counts of what was inserted."""
    rng = random.Random(seed)
    engine = make_engine(url)
    sessions = make_sessionmaker(engine)
    now = datetime.now(UTC)
    step = timedelta(days=days) / passes
    fleet = max(50, passes // 20)
    sig = signature(0.2)
    with sessions() as session:
        for s in range(stations):
            session.add(Station(id=f"LT-{s:03d}", last_pass_at=now))
        session.flush()
        session.execute(
            insert(Vehicle),
            [
                {"id": v + 1, "external_id": f"5052{v:08d}", "vehicle_type": "freight"}
                for v in range(fleet)
            ],
        )
        wheel_rows = [
            {"id": v * AXLES * 2 + a * 2 + k + 1, "vehicle_id": v + 1, "axle": a + 1, "side": side}
            for v in range(fleet)
            for a in range(AXLES)
            for k, side in enumerate(SIDES)
        ]
        session.execute(insert(Wheel), wheel_rows)
        pass_rows: list[dict[str, Any]] = []
        job_rows: list[dict[str, Any]] = []
        pv_rows: list[dict[str, Any]] = []
        assessment_rows: list[dict[str, Any]] = []
        day_ago = now - timedelta(hours=24)
        latest: dict[int, tuple[int, str, float, str, datetime]] = {}
        for i in range(passes):
            pid = i + 1
            at = now - step * (passes - i)
            station = f"LT-{rng.randrange(stations):03d}"
            vehicle = rng.randrange(fleet)
            failed = rng.random() < 0.01
            pass_rows.append(
                {
                    "id": pid,
                    "station_id": station,
                    "recorded_at": at,
                    "start_time_ns": int(at.timestamp() * 1e9),
                    "direction": rng.choice(("increasing", "decreasing")),
                    "train_id": f"FR {rng.randrange(1000, 9999)}",
                    "consist": [
                        {
                            "vehicle_id": f"5052{vehicle:08d}",
                            "vehicle_type": "freight",
                            "orientation": "a_end_leading",
                            "axles": AXLES,
                        }
                    ],
                    "sha256": f"{pid:064x}",
                    "size_bytes": 400_000,
                    "raw_format": "mcap",
                    "raw_path": f"raw/{pid % 256:02x}/{pid:064x}.mcap",
                    "duration_s": 6.0,
                    "sample_rate_hz": 10_000.0,
                    "n_sensors": 20,
                    "status": "failed" if failed else "processed",
                    "error_code": "assessor_error" if failed else None,
                    "created_at": at + timedelta(seconds=30),
                    "processed_at": at + timedelta(seconds=40),
                }
            )
            job_rows.append(
                {
                    "id": pid,
                    "pass_id": pid,
                    "status": "failed" if failed else "succeeded",
                    "attempts": 1,
                    "run_after": at,
                    "created_at": at,
                    "finished_at": at + timedelta(seconds=40),
                }
            )
            if failed:
                continue
            pv_rows.append(
                {
                    "pass_id": pid,
                    "position": 1,
                    "vehicle_id": vehicle + 1,
                    "vehicle_type": "freight",
                    "orientation": "a_end_leading",
                    "axles": AXLES,
                }
            )
            for a in range(AXLES):
                for k, side in enumerate(SIDES):
                    wid = vehicle * AXLES * 2 + a * 2 + k + 1
                    h = max(0.0, rng.gauss(0.3, 0.35))
                    level = "exceeds" if h > 1.0 else "watch" if h > 0.7 else "ok"
                    if rng.random() < 0.01:
                        level = "unknown"
                    assessment_rows.append(
                        {
                            "pass_id": pid,
                            "job_id": pid,
                            "wheel_id": wid,
                            "vehicle": 1,
                            "vehicle_id": f"5052{vehicle:08d}",
                            "axle": a + 1,
                            "side": side,
                            "defect": "scale" if h > 0.1 else "healthy",
                            "height_mm": round(h, 3),
                            "height_interval_mm": [round(h * 0.85, 3), round(h * 1.15, 3)],
                            "p_exceeds": {"1.0": 1.0 if h > 1.0 else 0.0},
                            "level": level,
                            "speed_limit_kmh": 60.0 if level == "exceeds" else None,
                            "rule": "freight: 1.0 < h ≤ 2.0 mm → 60 km/h"
                            if level == "exceeds"
                            else None,
                            "policy_version": "default@bench",
                            "library_version": "lib-bench",
                            "static_load_kn": 100.0,
                            "speed_kmh": 60.0,
                            "signature": sig,
                            "best_match": sig,
                            "current": True,
                            "created_at": at,
                        }
                    )
                    if level != "ok":
                        latest[wid] = (pid, level, h, station, at)
        for table, rows in (
            (Pass, pass_rows),
            (Job, job_rows),
            (PassVehicle, pv_rows),
            (Assessment, assessment_rows),
        ):
            for start in range(0, len(rows), 5_000):
                session.execute(insert(table), rows[start : start + 5_000])
        session.execute(
            insert(Alarm),
            [
                {
                    "wheel_id": wid,
                    "generation": 0,
                    "state": "open",
                    "level": level,
                    "worst_level": level,
                    "height_mm": h,
                    "speed_limit_kmh": 60.0 if level == "exceeds" else None,
                    "station_id": station,
                    "first_pass_id": pid,
                    "last_pass_id": pid,
                    "opened_at": at,
                    "last_seen_at": at,
                    "updated_at": at,
                }
                for wid, (pid, level, h, station, at) in latest.items()
            ],
        )
        session.commit()
        counts = {
            "passes": len(pass_rows),
            "assessments": len(assessment_rows),
            "alarms": len(latest),
            "in_24h": sum(1 for p in pass_rows if p["recorded_at"] >= day_ago),
        }
        assert session.scalar(select(Pass.id).order_by(Pass.id.desc()).limit(1)) == passes
    engine.dispose()
    return counts


def cpu_s(pid: int) -> float:
    """User + system CPU time of a process [s] (Linux /proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def time_api(server: Server, key: str, repeat: int) -> tuple[list[float], float]:
    """Wall times of GET /overview, and the server's CPU time per request [s]."""
    assert server.process is not None
    cpu0 = cpu_s(server.process.pid)
    times = []
    for _ in range(repeat):
        conn = http.client.HTTPConnection("127.0.0.1", server.port, timeout=60)
        t0 = time.perf_counter()
        conn.request("GET", "/api/v1/overview", headers={"Authorization": f"Bearer {key}"})
        answer = conn.getresponse()
        answer.read()
        times.append(time.perf_counter() - t0)
        conn.close()
        assert answer.status == 200, answer.status
    return times, (cpu_s(server.process.pid) - cpu0) / repeat


PAINTED = (
    "() => window.scalewatch && window.scalewatch.timings && window.scalewatch.timings.painted_ms"
)


def time_page(server: Server, key: str, repeat: int, screenshot: Path | None) -> dict[str, Any]:
    from playwright.sync_api import sync_playwright

    path = chromium_path()
    if path is None:
        raise SystemExit("no Chromium: apt-get install chromium (or set SCALEWATCH_CHROMIUM)")
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=path, headless=True, args=["--no-sandbox"])
        context = browser.new_context(viewport={"width": 1280, "height": 800})
        kept = json.dumps({"read": {"key": key, "name": "bench", "prefix": "sw_"}})
        context.add_init_script(f"localStorage.setItem('scalewatch.keys', {json.dumps(kept)})")
        page = context.new_page()
        loads = []
        for i in range(repeat + 1):
            if i == 0:
                page.goto(f"{server.base}/#/", wait_until="commit")
            else:
                page.reload(wait_until="commit")
            page.wait_for_function(PAINTED, timeout=30_000, polling=50)
            loads.append(page.evaluate("window.scalewatch.timings.painted_ms") / 1000)
        rows = page.evaluate("document.querySelectorAll('#passes-table tbody tr').length")
        alarms = page.evaluate("document.querySelectorAll('#alarms-table tbody tr').length")
        fetch_ms = page.evaluate("window.scalewatch.lastOverviewMs")
        timings = page.evaluate("window.scalewatch.timings")
        if screenshot is not None:
            page.screenshot(path=str(screenshot), full_page=False)
        browser.close()
    return {
        "cold_s": loads[0],
        "warm_s": loads[1:],
        "rows": rows,
        "alarm_rows": alarms,
        "fetch_ms": fetch_ms,
        "timings": timings,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--passes", type=int, default=10_000)
    parser.add_argument("--stations", type=int, default=6)
    parser.add_argument("--days", type=float, default=10.0)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--screenshot", type=Path, default=None)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench-dashboard-") as tmp:
        data_dir = Path(tmp) / "data"
        data_dir.mkdir()
        url = f"sqlite:///{data_dir / 'scalewatch.db'}"
        upgrade(url)
        t0 = time.perf_counter()
        counts = populate(url, args.passes, args.stations, args.days)
        print(
            f"database:   {counts['passes']} passes ({counts['in_24h']} in the last 24 h), "
            f"{counts['assessments']} assessments, {counts['alarms']} open alarms "
            f"(inserted in {time.perf_counter() - t0:.1f} s)"
        )
        server = Server(data_dir, url, settings={"embedded_worker": False}).start()
        try:
            made = scalewatch("keys", "create", "--role", "read", env=server.env)
            key = made.stdout.strip()
            api, cpu = time_api(server, key, args.repeat)
            print(
                f"API:        GET /api/v1/overview median {1000 * statistics.median(api):.0f} ms "
                f"(min {1000 * min(api):.0f}, max {1000 * max(api):.0f}, n={len(api)}); "
                f"server CPU {1000 * cpu:.0f} ms a request"
            )
            page = time_page(server, key, args.repeat, args.screenshot)
        finally:
            server.stop()
    warm = page["warm_s"]
    print(
        f"page:       navigation → overview drawn: cold {page['cold_s']:.3f} s, warm median "
        f"{statistics.median(warm):.3f} s (max {max(warm):.3f} s, n={len(warm)}); "
        f"{page['rows']} pass rows, {page['alarm_rows']} alarm rows; "
        f"last load: script start {page['timings']['start']:.0f} ms, fetch "
        f"{page['timings']['fetch_ms']:.0f} ms, render {page['timings']['render_ms']:.0f} ms"
    )
    worst = max(page["cold_s"], *warm)
    print(f"goal:       ≤ 1 s: {'met' if worst <= 1.0 else 'NOT met'} (worst {worst:.3f} s)")
    print(f"machine:    {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
