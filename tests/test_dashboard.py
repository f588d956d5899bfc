"""The dashboard end to end: a real ``scalewatch serve`` and Debian's Chromium under Playwright.

The service runs as a subprocess on SQLite in a temporary data directory, its keys made with
``scalewatch keys create``. Passes are uploaded over HTTP (through the dashboard's upload form where
the test is about it); their assessments are stored through the worker's own storage path
(:func:`service.pipeline.jobs.complete`, as ``tests/fleet_helpers.py`` does), with rows in the shape
of the assessor's contract, so that they control every field. The whole flow with the detector's
assessor (a scaled wheel uploaded through the page, assessed by the embedded worker, alarmed,
plotted) is
:func:`test_scaled_wheel_assessed_by_the_worker_reaches_the_overview_and_the_wheel_view`.

Chromium: ``/usr/bin/chromium`` (Debian's ``chromium``, installed by ``.ci/run``), or the one
``SCALEWATCH_CHROMIUM`` names; Playwright's own browser downloads are never used. Without it
the browser tests skip and say why (a failure in CI). Screenshots go to ``test-artifacts/``
(``SCALEWATCH_TEST_ARTIFACTS`` to move it).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import uuid
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

import pytest
from sqlalchemy.orm import Session, sessionmaker

from detector.records import Vehicle as ConsistVehicle
from service.pipeline import jobs
from service.store.db import make_engine, make_sessionmaker
from tests.browser import launched_chromium
from tests.fleet_helpers import take, wheel
from tests.service_helpers import ROOT, Response, Server, scalewatch, station_pass, wait_for
from tests.test_recording import mcap_bytes

ARTIFACTS = Path(os.environ.get("SCALEWATCH_TEST_ARTIFACTS", ROOT / "test-artifacts")) / "dashboard"
ROLES = ("read", "ingest", "maintenance", "admin")
ERROR_401 = "Failed to load resource: the server responded with a status of 401 (Unauthorized)"
DESKTOP = {"width": 1280, "height": 800}
TABLET = {"width": 820, "height": 1180}


# --- the service ----------------------------------------------------------------------------


@dataclass
class Dash:
    server: Server
    keys: dict[str, str]
    sessions: sessionmaker[Session]

    def get(self, path: str, role: str = "read") -> Response:
        return self.server.get(path, self.keys[role])

    def post(self, path: str, body: Any, role: str = "maintenance") -> Response:
        return self.server.request(
            "POST",
            path,
            json.dumps(body).encode(),
            key=self.keys[role],
            headers={"Content-Type": "application/json"},
        )

    def pass_bytes(
        self,
        station: str,
        vehicles: Sequence[tuple[str | None, str]] = (("505200700012", "passenger"),),
        start: datetime | None = None,
    ) -> bytes:
        p = station_pass(station, seed=uuid.uuid4().int % 100_000, start=start or datetime.now(UTC))
        consist = tuple(
            ConsistVehicle(vehicle_id=vid, vehicle_type=vt, orientation="a_end_leading", axles=2)
            for vid, vt in vehicles
        )
        p = dataclasses.replace(p, metadata=p.metadata.model_copy(update={"consist": consist}))
        return mcap_bytes(p)

    def record(
        self,
        station: str,
        rows: Sequence[dict[str, Any]],
        vehicles: Sequence[tuple[str | None, str]] = (("505200700012", "passenger"),),
        start: datetime | None = None,
    ) -> dict[str, Any]:
        """Upload a pass over HTTP and store its assessment the worker's way."""
        answer = self.server.upload(self.pass_bytes(station, vehicles, start), self.keys["ingest"])
        assert answer.status == 202, answer.body
        accepted: dict[str, Any] = answer.json()
        self.store(accepted["job_id"], rows)
        return accepted

    def store(self, job_id: int, rows: Sequence[dict[str, Any]]) -> None:
        assert jobs.complete(self.sessions, take(self.sessions, job_id), rows, 0.01)


@pytest.fixture(scope="module")
def dash(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Dash]:
    root = tmp_path_factory.mktemp("dashboard")
    data_dir = root / "data"
    server = Server(
        data_dir,
        f"sqlite:///{data_dir / 'scalewatch.db'}",
        settings={"embedded_worker": False, "max_upload_bytes": 2_000_000},
    )
    server.start()
    keys = {}
    for role in ROLES:
        created = scalewatch(
            "keys", "create", "--role", role, "--name", f"e2e {role}", env=server.env
        )
        assert created.returncode == 0, created.stderr
        keys[role] = created.stdout.strip()
    engine = make_engine(server.env["SCALEWATCH_DATABASE_URL"])
    yield Dash(server, keys, make_sessionmaker(engine))
    engine.dispose()
    server.stop()


def station_id(prefix: str = "LT") -> str:
    return f"{prefix}-{uuid.uuid4().hex[:6].upper()}"


XI = [round(-0.25 + 0.025 * i, 3) for i in range(61)]


def signature(height_mm: float, sensors: int = 3, scale: float = 1.0) -> dict[str, Any]:
    """A position-normalised pad-load signature: sensors × ξ samples [kN]."""
    rows = []
    for k in range(sensors):
        centre = -0.1 + 0.25 * k
        rows.append(
            [
                round(
                    scale
                    * (60.0 * math.exp(-(((x - centre) / 0.18) ** 2)) + 9.0 * height_mm)
                    * (1 + 0.4 * math.exp(-(((x - 0.02) / 0.03) ** 2))),
                    4,
                )
                for x in XI
            ]
        )
    return {
        "xi_m": XI,
        "signature_kn": rows,
        "sensors": [f"sleeper {k + 4}" for k in range(sensors)],
    }


def scaled_rows(height_mm: float, vehicle_id: str, limit_kmh: float | None) -> list[dict[str, Any]]:
    """A 2-axle passenger car whose axle 2 left wheel has a scale of ``height_mm``."""
    rows = [
        wheel(1, "left", vehicle_id=vehicle_id),
        wheel(1, "right", vehicle_id=vehicle_id),
        wheel(2, "right", "watch", 0.3, vehicle_id=vehicle_id, defect="scale"),
        wheel(2, "left", "exceeds", height_mm, vehicle_id=vehicle_id, speed_limit_kmh=limit_kmh),
    ]
    bad = rows[3]
    bad["height_interval_mm"] = [round(height_mm - 0.12, 3), round(height_mm + 0.15, 3)]
    bad["rule"] = "passenger: 0.5 < h ≤ 1.0 mm → 60 km/h (policy default@test)"
    bad["signature"] = signature(height_mm)
    bad["best_match"] = signature(height_mm, scale=0.97) | {
        "entry_key": "scale-0.8mm-100mm-60kmh",
        "height_mm": 0.8,
        "speed_kmh": 60.0,
    }
    rows[0]["signature"] = [1.0, 2.0, 3.0]
    rows[0]["best_match"] = [1.0, 2.1, 2.9]
    return rows


# --- the page and its routes, over HTTP (no browser) ------------------------------------------


def test_the_page_and_the_plotting_library_are_served_from_the_package(dash: Dash) -> None:
    page = dash.server.get("/")
    assert page.status == 200 and page.headers["content-type"].startswith("text/html")
    html = page.body.decode()
    assert "/dashboard/app.js" in html and "/dashboard/app.css" in html
    script = dash.server.get("/dashboard/app.js").body.decode()
    for lazy in ("/dashboard/vendor/uPlot.iife.min.js", "/dashboard/vendor/uPlot.min.css"):
        assert f'"{lazy}"' in script and lazy not in html, "the plots' library, loaded on use"
    assert "http://" not in html and "https://" not in html, "nothing loaded from elsewhere"
    csp = page.headers["content-security-policy"]
    assert "default-src 'self'" in csp and "connect-src 'self'" in csp
    for path, kind in (
        ("/dashboard/app.js", "javascript"),
        ("/dashboard/app.css", "text/css"),
        ("/dashboard/vendor/uPlot.iife.min.js", "javascript"),
        ("/dashboard/vendor/uPlot.min.css", "text/css"),
        ("/dashboard/vendor/uPlot.LICENSE.txt", "text/plain"),
    ):
        answer = dash.server.get(path)
        assert answer.status == 200, path
        assert kind in answer.headers["content-type"], (path, answer.headers)
    assert dash.server.get("/dashboard/vendor/uPlot.iife.min.js").body.startswith(
        b"/*! https://github.com/leeoniya/uPlot (v1.6.32) */"
    )
    assert dash.server.get("/dashboard/../service/settings.py").status == 404


DASHBOARD_ROUTES = [
    ("/api/v1/me", ("read", "ingest", "maintenance")),
    ("/api/v1/overview", ("read", "maintenance")),
    ("/api/v1/wheels/987654/assessment", ("read", "maintenance")),
]


@pytest.mark.parametrize(("path", "allowed"), DASHBOARD_ROUTES)
def test_roles_by_dashboard_route(dash: Dash, path: str, allowed: tuple[str, ...]) -> None:
    for caller in ("none", "unknown", *ROLES):
        key = {"none": None, "unknown": "sw_not-a-key"}.get(caller, dash.keys.get(caller))
        answer = dash.server.get(path, key)
        if caller in ("none", "unknown"):
            assert answer.status == 401, (caller, answer.body)
        elif caller in allowed or caller == "admin":
            assert answer.status not in (401, 403), (caller, answer.body)
        else:
            assert answer.status == 403 and answer.code == "forbidden", (caller, answer.body)
    me = dash.get("/api/v1/me", "maintenance").json()
    assert me["role"] == "maintenance" and me["name"] == "e2e maintenance"
    assert "key" not in me


def test_overview_counts_stations_passes_and_alarms(dash: Dash) -> None:
    station = station_id("OV")
    vid = f"UIC-{uuid.uuid4().hex[:8]}"
    accepted = dash.record(station, scaled_rows(0.8, vid, 60.0), vehicles=((vid, "passenger"),))
    failing = station_id("FL")
    old = datetime.now(UTC) - timedelta(days=3)
    stored = dash.server.upload(dash.pass_bytes(failing, start=old), dash.keys["ingest"]).json()
    claim = take(dash.sessions, stored["job_id"])  # a pass that failed, as the worker has it
    assert jobs.fail(dash.sessions, claim, "assessor_error", "ValueError: test")

    body = dash.get("/api/v1/overview").json()
    stations = {s["id"]: s for s in body["stations"]}
    assert stations[station]["health"] == "ok" and stations[station]["passes"] == 1
    assert stations[station]["wheels"] == 4 and stations[station]["unknown_wheels"] == 0
    assert stations[failing]["health"] == "failing", stations[failing]
    assert stations[failing]["failed"] == 1
    listed = {p["id"]: p for p in body["passes"]["items"]}
    assert listed[accepted["id"]]["worst_level"] == "exceeds"
    assert listed[accepted["id"]]["speed_limit_kmh"] == 60.0
    assert listed[accepted["id"]]["levels"] == {"ok": 2, "watch": 1, "exceeds": 1}
    assert stored["id"] in listed, "a pass recorded days ago but received now is in the window"
    alarm = next(a for a in body["alarms"]["items"] if a["vehicle_id"] == vid and a["axle"] == 2)
    assert alarm["level"] == "exceeds" and alarm["side"] == "left"
    assert alarm["height_interval_mm"] == [0.68, 0.95] and alarm["speed_limit_kmh"] == 60.0
    assert alarm["rule"].startswith("passenger: 0.5 < h")
    levels = [a["level"] for a in body["alarms"]["items"]]
    rank = {"exceeds": 0, "unknown": 1, "watch": 2}
    assert levels == sorted(levels, key=rank.__getitem__), "the worst alarms first"
    one = dash.get("/api/v1/overview?passes=1").json()["passes"]
    assert len(one["items"]) == 1 and one["total"] == body["passes"]["total"] >= 2
    again = dash.get("/api/v1/overview").json()
    assert again["version"] == body["version"], "nothing changed, the same version"
    dash.record(station_id("OV"), [wheel(1, "left")], vehicles=((None, "freight"),))
    assert dash.get("/api/v1/overview").json()["version"] != body["version"]


def test_wheel_assessment_holds_signature_limit_and_workshop_measurements(dash: Dash) -> None:
    vid = f"UIC-{uuid.uuid4().hex[:8]}"
    dash.record(station_id(), scaled_rows(0.9, vid, 60.0), vehicles=((vid, "passenger"),))
    vehicle = dash.get(f"/api/v1/vehicles/{vid}").json()
    bad = next(w for w in vehicle["wheels"] if w["axle"] == 2 and w["side"] == "left")
    event = {"kind": "measured", "axle": 2, "side": "left", "measured_height_mm": 0.85}
    assert dash.post(f"/api/v1/vehicles/{vid}/events", event).status == 201
    body = dash.get(f"/api/v1/wheels/{bad['id']}/assessment").json()
    assert body["limit_mm"] == 0.5 and body["vehicle_type"] == "passenger"
    assert body["assessment"]["signature"] == signature(0.9)
    assert body["assessment"]["best_match"]["entry_key"] == "scale-0.8mm-100mm-60kmh"
    assert body["assessment"]["rule"].startswith("passenger")
    assert [e["measured_height_mm"] for e in body["events"]] == [0.85]
    missing = dash.get("/api/v1/wheels/987654/assessment")
    assert missing.status == 404 and missing.code == "not_found"


# --- in the browser ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    with launched_chromium() as launched:
        yield launched


@dataclass
class Tab:
    page: Any
    base: str
    requests: list[str]
    errors: list[str]
    name: str

    def go(self, fragment: str) -> None:
        self.page.goto(f"{self.base}/{fragment}")
        self.ready(fragment)

    def ready(self, fragment: str) -> None:
        self.page.wait_for_function(
            "f => document.body.dataset.ready === f && "
            "document.querySelector('#view').getAttribute('aria-busy') === 'false'",
            arg=fragment.lstrip("/") or "#/",
        )

    def shot(self, label: str) -> Path:
        ARTIFACTS.mkdir(parents=True, exist_ok=True)
        path = ARTIFACTS / f"{self.name}-{label}.png"
        self.page.screenshot(path=str(path), full_page=True)
        return path

    def use_keys(self, dash: Dash, *roles: str) -> None:
        """Enter keys in the Keys view, as a person does (once: they stay in localStorage)."""
        self.go("#/keys")
        for role in roles:
            self.page.fill("#key-input", dash.keys[role])
            self.page.press("#key-input", "Enter")
            self.page.wait_for_selector(f'#key-list li[data-role="{role}"]', state="attached")


@pytest.fixture
def tab(browser: Any, dash: Dash, request: pytest.FixtureRequest) -> Iterator[Tab]:
    viewport = getattr(request, "param", DESKTOP)
    context = browser.new_context(viewport=viewport, accept_downloads=True)
    context.add_init_script("localStorage.setItem('scalewatch.poll_ms', '400')")
    page = context.new_page()
    page.set_default_timeout(15_000)
    requests: list[str] = []
    errors: list[str] = []
    page.on("request", lambda r: requests.append(r.url))
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    name = request.node.name.replace("[", "-").replace("]", "").removeprefix("test_")[:60]
    yield Tab(page, dash.server.base, requests, errors, name)
    try:
        Tab(page, dash.server.base, requests, errors, name).shot("final")
    finally:
        context.close()
    outside = [u for u in requests if not u.startswith((dash.server.base, "blob:", "data:"))]
    assert not outside, f"the page fetched from elsewhere: {outside}"
    assert not errors, f"errors in the page: {errors}"


def test_a_key_entered_once_then_an_upload_with_progress_appears_in_the_overview(
    tab: Tab, dash: Dash, tmp_path: Path
) -> None:
    page = tab.page
    page.goto(f"{tab.base}/")
    tab.ready("#/keys")  # no key yet: the page asks for one
    page.fill("#key-input", "sw_not-a-key")
    page.press("#key-input", "Enter")
    page.wait_for_selector("#key-result .error")
    assert "unknown or revoked" in page.text_content("#key-result")
    assert tab.errors == [ERROR_401]
    tab.errors.clear()
    tab.use_keys(dash, "read", "ingest")
    stored = page.evaluate("JSON.parse(localStorage.getItem('scalewatch.keys'))")
    assert set(stored) == {"read", "ingest"}

    station = station_id("UP")
    upload = tmp_path / "pass.mcap"
    upload.write_bytes(dash.pass_bytes(station))
    page.click('a[data-nav="upload"]')
    tab.ready("#/upload")
    page.set_input_files("#upload-file", str(upload))
    page.press("#upload-submit", "Enter")
    page.wait_for_selector("#upload-pass-link")
    assert page.get_attribute("#upload-progress", "value") == "100"
    pass_id = int(page.get_attribute("#upload-result", "data-pass-id") or 0)
    report = dash.get(f"/api/v1/passes/{pass_id}").json()
    assert report["station_id"] == station and report["size_bytes"] == upload.stat().st_size
    tab.shot("uploaded")

    page.reload()  # the key was kept: no asking again
    page.click('a[data-nav="overview"]')
    tab.ready("#/")
    row = page.wait_for_selector(f'#passes-table tr[data-pass="{pass_id}"]')
    assert station in row.inner_text() and "queued" in row.inner_text()
    assert page.locator(f'#stations li[data-station="{station}"]').count() == 1

    # live: the assessment lands while the overview is open, the page follows without a reload
    vid = f"UIC-{uuid.uuid4().hex[:8]}"
    dash.record(station, scaled_rows(0.8, vid, 60.0), vehicles=((vid, "passenger"),))
    page.wait_for_selector(f'#alarms-table tr:has-text("{vid}")')
    tab.shot("overview-live")


def test_open_alarms_in_the_overview_are_acknowledged_and_closed_with_the_keyboard(
    tab: Tab, dash: Dash
) -> None:
    page = tab.page
    vid = f"UIC-{uuid.uuid4().hex[:8]}"
    dash.record(station_id("AL"), scaled_rows(0.9, vid, 60.0), vehicles=((vid, "passenger"),))
    tab.use_keys(dash, "read")
    tab.go("#/")
    row = page.locator("#alarms-table tr", has_text=vid).filter(has_text="exceeds")
    text = row.inner_text()
    for expected in (vid, "0.90 mm (0.78–1.05)", "60 km/h", "passenger: 0.5 < h", "open"):
        assert expected in text, (expected, text)
    assert row.locator('[data-level="exceeds"] .shape').inner_text() == "▲", (
        "shape, not colour only"
    )
    assert row.locator("button").count() == 0, "a read key may not acknowledge"
    watch = page.locator("#alarms-table tr", has_text=vid).filter(has_text="watch")
    assert "◆" in watch.inner_text()
    alarm_id = int(row.get_attribute("data-alarm") or 0)

    tab.use_keys(dash, "maintenance")
    tab.go("#/")
    page.focus(f"#ack-{alarm_id}")
    page.keyboard.press("Enter")
    page.wait_for_selector(f'#alarms-table tr[data-alarm="{alarm_id}"].state-acknowledged')
    assert dash.get(f"/api/v1/alarms/{alarm_id}").json()["acknowledged_by"] == "e2e maintenance"

    page.focus(f"#close-{alarm_id}")
    page.keyboard.press("Enter")
    page.wait_for_selector("#close-dialog[open]")
    assert page.evaluate("document.activeElement.id") == "close-reason"
    page.select_option("#close-reason", "false_alarm")
    page.keyboard.press("Tab")
    page.keyboard.type("tread clean at the depot")
    tab.shot("close-dialog")
    page.click('#close-dialog button[value="close"]')
    page.wait_for_selector(f'#alarms-table tr[data-alarm="{alarm_id}"]', state="detached")
    closed = dash.get(f"/api/v1/alarms/{alarm_id}").json()
    assert closed["state"] == "closed" and closed["close_reason"] == "false_alarm"
    assert closed["note"] == "tread clean at the depot"


def test_train_view_draws_the_consist_by_level_and_a_wheel_opens_by_keyboard(
    tab: Tab, dash: Dash
) -> None:
    page = tab.page
    vid, other = f"UIC-{uuid.uuid4().hex[:8]}", f"UIC-{uuid.uuid4().hex[:8]}"
    rows = scaled_rows(0.8, vid, 60.0)
    rows += [
        wheel(a, s, "unknown", None, vehicle=2, vehicle_id=other)
        for a in (1, 2)
        for s in ("left", "right")
    ]
    accepted = dash.record(
        station_id("TR"), rows, vehicles=((vid, "passenger"), (other, "freight"))
    )
    tab.use_keys(dash, "read")
    tab.go(f"#/pass/{accepted['id']}")
    wheels = page.locator("svg.consist a[data-wheel]")
    assert wheels.count() == 8
    levels = page.eval_on_selector_all(
        "svg.consist a[data-wheel]", "els => els.map(e => e.dataset.level)"
    )
    assert sorted(levels) == sorted(["ok", "ok", "watch", "exceeds", *["unknown"] * 4])
    fills = page.eval_on_selector_all(
        "svg.consist .wheel", "els => [...new Set(els.map(e => getComputedStyle(e).fill))]"
    )
    assert len(fills) == 4, fills
    marks = page.eval_on_selector_all(
        "svg.consist .wheel-mark", "els => els.map(e => e.textContent)"
    )
    assert sorted(set(marks)) == sorted({"●", "◆", "▲", "?"})
    exceeds = page.locator('svg.consist a[data-level="exceeds"]')
    assert "exceeds" in (exceeds.get_attribute("aria-label") or "")
    tab.shot("train")

    for _ in range(40):  # Tab through the page to the exceeding wheel, then Enter
        page.keyboard.press("Tab")
        if page.evaluate("document.activeElement.dataset.level") == "exceeds":
            break
    else:
        raise AssertionError("the exceeding wheel cannot be reached with Tab")
    page.keyboard.press("Enter")
    target = exceeds.get_attribute("data-wheel")
    tab.ready(f"#/wheel/{target}")
    assert "axle 2, left wheel" in page.text_content("h1")


def test_wheel_view_plots_the_signature_over_its_match_and_the_height_history(
    tab: Tab, dash: Dash
) -> None:
    page = tab.page
    vid = f"UIC-{uuid.uuid4().hex[:8]}"
    now = datetime.now(UTC)
    for days, h in ((20, 0.55), (10, 0.7), (0, 0.9)):
        dash.record(
            station_id("WH"),
            scaled_rows(h, vid, 60.0),
            vehicles=((vid, "passenger"),),
            start=now - timedelta(days=days),
        )
    vehicle = dash.get(f"/api/v1/vehicles/{vid}").json()
    bad = next(w for w in vehicle["wheels"] if w["axle"] == 2 and w["side"] == "left")
    event = {
        "kind": "measured",
        "axle": 2,
        "side": "left",
        "measured_height_mm": 0.62,
        "at": (now - timedelta(days=8)).isoformat(),
    }
    assert dash.post(f"/api/v1/vehicles/{vid}/events", event).status == 201

    tab.use_keys(dash, "read")
    tab.go(f"#/wheel/{bad['id']}")
    page.wait_for_selector("#signature-plot .u-over")
    data = page.evaluate("window.scalewatch.plots.signature.data")
    labels = page.evaluate("window.scalewatch.plots.signature.series.map(s => s.label)")
    expected, match = signature(0.9), signature(0.9, scale=0.97)
    assert data[0] == expected["xi_m"]
    assert data[1:4] == expected["signature_kn"], "the plot holds the measured points"
    assert data[4:7] == match["signature_kn"], "and the best match's"
    assert labels[1] == "measured sleeper 4" and labels[4] == "best match sleeper 4"
    assert "entry_key scale-0.8mm-100mm-60kmh" in page.text_content("#signature-plot")

    history = page.evaluate("window.scalewatch.plots.history.data")
    names = page.evaluate("window.scalewatch.plots.history.series.map(s => s.label)")
    estimate = [v for v in history[names.index("estimate")] if v is not None]
    assert estimate == [0.55, 0.7, 0.9]
    workshop = [v for v in history[names.index("workshop measurement")] if v is not None]
    assert workshop == [0.62]
    limit = names.index("limit 0.5 mm (passenger)")
    assert set(history[limit]) == {0.5}
    assert page.text_content("#restriction") == "60 km/h"
    assert (page.text_content("#rule") or "").startswith("passenger: 0.5 < h")
    tab.shot("wheel")


def test_raw_file_download_gives_the_bytes_as_uploaded(tab: Tab, dash: Dash) -> None:
    page = tab.page
    data = dash.pass_bytes(station_id("RW"))
    accepted = dash.server.upload(data, dash.keys["ingest"]).json()
    tab.use_keys(dash, "read")
    tab.go(f"#/pass/{accepted['id']}")
    with page.expect_download() as info:
        page.click(f'button[data-raw="{accepted["id"]}"]')
    download = info.value
    assert download.suggested_filename == f"pass-{accepted['id']}.mcap"
    assert Path(download.path()).read_bytes() == data


@pytest.mark.parametrize(
    "tab", [DESKTOP, TABLET], ids=["1280x800", "tablet-820x1180"], indirect=True
)
def test_the_overview_fits_the_screen(tab: Tab, dash: Dash) -> None:
    page = tab.page
    vid = f"UIC-{uuid.uuid4().hex[:8]}"
    dash.record(station_id("FT"), scaled_rows(0.7, vid, 60.0), vehicles=((vid, "passenger"),))
    tab.use_keys(dash, "read", "maintenance")
    tab.go("#/")
    width = page.evaluate("document.documentElement.scrollWidth")
    assert width <= page.viewport_size["width"], "no sideways scrolling of the page"
    for section in ("#h-stations", "#h-alarms", "#h-passes"):
        assert page.is_visible(section)
    box = page.locator("#alarms").bounding_box()
    assert box is not None and box["x"] >= 0 and box["x"] + box["width"] <= width
    page.reload()
    tab.ready("#/")
    page.keyboard.press("Tab")  # the skip link first, then the navigation
    assert page.evaluate("document.activeElement.className") == "skip"
    tab.shot("overview")


def test_scaled_wheel_assessed_by_the_worker_reaches_the_overview_and_the_wheel_view(
    browser: Any, tmp_path: Path
) -> None:
    """The whole flow with the detector's assessor (``detector.assessment.assess_pass``): a
    recorded pass with a 0.7 mm scale on a passenger wheel, uploaded through the dashboard,
    assessed by the embedded worker, shows an ``exceeds`` alarm in the overview, and the wheel
    view's plot holds the points of the assessment's signature and of its best match."""
    data_dir = tmp_path / "data"
    server = Server(data_dir, "", settings={"worker_poll_s": 0.2}).start()
    try:
        keys = {}
        for role in ("read", "ingest"):
            created = scalewatch("keys", "create", "--role", role, env=server.env)
            keys[role] = created.stdout.strip()
        fixture = ROOT / "tests" / "data" / "analysis" / "passenger-scale-0.7mm.mcap"
        context = browser.new_context(viewport=DESKTOP)
        page = context.new_page()
        tab = Tab(page, server.base, [], [], "assessor")
        tab.go("#/keys")
        for role in ("read", "ingest"):
            page.fill("#key-input", keys[role])
            page.press("#key-input", "Enter")
            page.wait_for_selector(f'#key-list li[data-role="{role}"]', state="attached")
        tab.go("#/upload")
        page.set_input_files("#upload-file", str(fixture))
        page.click("#upload-submit")
        page.wait_for_selector("#upload-pass-link")
        pass_id = int(page.get_attribute("#upload-result", "data-pass-id") or 0)
        report = wait_for(
            lambda: (
                r
                if (r := server.get(f"/api/v1/passes/{pass_id}", keys["read"]).json())["status"]
                in ("processed", "failed")
                else None
            ),
            timeout=300,
        )
        assert report["status"] == "processed", report
        tab.go("#/")
        row = page.wait_for_selector('#alarms-table tr:has([data-level="exceeds"])')
        wheel_id = row.get_attribute("data-wheel")
        tab.go(f"#/wheel/{wheel_id}")
        page.wait_for_selector("#signature-plot .u-over")
        plotted = page.evaluate("window.scalewatch.plots.signature.data")
        wheels = [w for v in report["vehicles"] for a in v["axles"] for w in a["wheels"]]
        stored = next(w for w in wheels if str(w["wheel_id"]) == wheel_id)["signature"]
        assert stored is not None and stored["dynamic_kn"], stored
        rows = stored["dynamic_kn"]
        assert plotted[1 : 1 + len(rows)] == rows, "the plot holds the measured signature"
        rate, start = stored["sample_rate_hz"], stored["start_s"]
        assert plotted[0][:3] == pytest.approx([start + i / rate for i in range(3)])
        match = next(w for w in wheels if str(w["wheel_id"]) == wheel_id)["best_match"]
        if match is not None:
            assert plotted[1 + len(rows) :] == match["dynamic_kn"], "and its best match"
        tab.shot("assessed")
        context.close()
    finally:
        server.stop()


@pytest.mark.postgres
def test_overview_and_wheel_assessment_on_postgresql(
    postgres_database: Any, tmp_path_factory: pytest.TempPathFactory
) -> None:
    from tests.fleet_helpers import start_fleet

    fleet = start_fleet("postgresql", tmp_path_factory.mktemp("dash-pg"), postgres_database())
    try:
        vid = f"UIC-{uuid.uuid4().hex[:8]}"
        station = station_id("PG")
        accepted = fleet.record(
            station, [(vid, "passenger")], datetime.now(UTC), scaled_rows(0.8, vid, 60.0)
        )
        body = fleet.get("/api/v1/overview").json()
        assert {s["id"]: s["health"] for s in body["stations"]}[station] == "ok"
        listed = {p["id"]: p for p in body["passes"]["items"]}
        assert listed[accepted["id"]]["worst_level"] == "exceeds"
        alarm = next(a for a in body["alarms"]["items"] if a["level"] == "exceeds")
        assert alarm["height_interval_mm"] == [0.68, 0.95] and alarm["rule"]
        wheel_view = fleet.get(f"/api/v1/wheels/{alarm['wheel_id']}/assessment").json()
        assert wheel_view["assessment"]["signature"] == signature(0.8)
        assert fleet.get("/api/v1/me", "maintenance").json()["role"] == "maintenance"
    finally:
        fleet.server.stop()
