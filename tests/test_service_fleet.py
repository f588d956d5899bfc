"""Maintenance over real HTTP on SQLite and PostgreSQL: vehicles, wheel histories and trends,
wheelset events, field accuracy, alarms and their lifecycle, CSV exports, roles.

Assessments are stored through the service's own path (``jobs.complete``) with rows shaped like
the assessor's contract (tests/fleet_helpers.py); every question is asked over HTTP.
"""

from __future__ import annotations

import threading
import uuid
from concurrent.futures import ThreadPoolExecutor
from datetime import timedelta
from typing import Any

import pytest

from tests.fleet_helpers import ROLES, Fleet, now, parse_csv, take, wheel

DAY = timedelta(days=1)


def _vid() -> str:
    return f"UIC-{uuid.uuid4().hex[:10]}"


def _station() -> str:
    return f"M-{uuid.uuid4().hex[:8]}"


def _wheel_id(fleet: Fleet, vehicle_id: str, axle: int, side: str) -> int:
    vehicle = fleet.get(f"/api/v1/vehicles/{vehicle_id}").json()
    return next(w["id"] for w in vehicle["wheels"] if (w["axle"], w["side"]) == (axle, side))


def test_wheel_history_across_five_passes_with_its_trend(fleet: Fleet) -> None:
    vid, stations = _vid(), [_station(), _station()]
    t0 = now() - 60 * DAY
    heights = [0.20, 0.30, 0.40, 0.50, 0.60]
    for i, h in enumerate(heights):
        level = "watch" if h >= 0.4 else "ok"
        rows = [
            wheel(1, "left", level, h, vehicle_id=vid),
            wheel(1, "right", "ok", 0.0, vehicle_id=vid),
            wheel(2, "left", "ok", 0.0, vehicle_id=vid, speed_limit_kmh=120.0),
            wheel(2, "right", "ok", None, vehicle_id=vid),
        ]
        fleet.record(stations[i % 2], [(vid, "passenger")], t0 + 7 * i * DAY, rows)

    vehicle = fleet.get(f"/api/v1/vehicles/{vid}")
    assert vehicle.status == 200, vehicle.body
    v = vehicle.json()
    assert v["vehicle_id"] == vid and v["vehicle_type"] == "passenger"
    assert [(w["axle"], w["side"]) for w in v["wheels"]] == [
        (1, "left"),
        (1, "right"),
        (2, "left"),
        (2, "right"),
    ]
    assert v["worst_level"] == "watch" and v["speed_limit_kmh"] == 120.0
    assert v["last_station_id"] == stations[0] and v["open_alarms"] == 1
    assert v["last_seen_at"].startswith((t0 + 28 * DAY).strftime("%Y-%m-%dT%H:%M"))

    wheel_id = _wheel_id(fleet, vid, 1, "left")
    history = fleet.get(f"/api/v1/wheels/{wheel_id}/history")
    assert history.status == 200, history.body
    h = history.json()
    assert [item["height_mm"] for item in h["items"]] == heights
    assert [item["station_id"] for item in h["items"]] == [stations[i % 2] for i in range(5)]
    assert h["trend"]["estimates"] == 5
    assert h["trend"]["mm_per_month"] == pytest.approx(0.1 / 7 * 365.25 / 12, rel=1e-6)
    assert h["trend"]["mm_per_100_passes"] == pytest.approx(10.0, rel=1e-6)
    assert h["seen"]["passes"] == 5
    assert {s["station_id"]: s["passes"] for s in h["seen"]["stations"]} == {
        stations[0]: 3,
        stations[1]: 2,
    }
    assert h["latest"]["height_mm"] == 0.6 and h["alarm"]["level"] == "watch"
    assert h["history"] == 0 and h["earlier_histories"] == []
    one = fleet.get(f"/api/v1/wheels/{wheel_id}").json()
    assert one["latest"]["height_mm"] == 0.6 and one["vehicle_id"] == vid
    # a wheel without estimates has no trend, and says why
    blank = fleet.get(f"/api/v1/wheels/{_wheel_id(fleet, vid, 2, 'right')}/history").json()
    assert blank["trend"]["mm_per_month"] is None and blank["trend"]["reason"]

    rows = parse_csv(fleet.get(f"/api/v1/vehicles/{vid}", headers={"Accept": "text/csv"}))
    assert len(rows) == 4
    first = rows[0]
    assert (first["vehicle_id"], first["axle"], first["side"]) == (vid, "1", "left")
    assert float(first["height_mm"]) == 0.6 and first["level"] == "watch"
    assert first["alarm_state"] == "open" and rows[3]["height_mm"] == ""
    assert fleet.get("/api/v1/vehicles/UIC-none").status == 404
    assert fleet.get("/api/v1/wheels/987654/history").status == 404


def test_a_wheelset_replaced_starts_a_new_history(fleet: Fleet) -> None:
    vid, station = _vid(), _station()
    t0 = now() - 30 * DAY
    for i, h in enumerate([0.7, 0.9, 1.2]):
        rows = [wheel(1, "left", "exceeds", h, vehicle_id=vid, speed_limit_kmh=80.0)]
        rows.append(wheel(1, "right", "ok", 0.0, vehicle_id=vid))
        fleet.record(station, [(vid, "passenger")], t0 + i * DAY, rows)
    wheel_id = _wheel_id(fleet, vid, 1, "left")
    before = fleet.get(f"/api/v1/wheels/{wheel_id}").json()
    assert before["alarm"]["state"] == "open"

    event = {"kind": "replaced", "axle": 1, "note": "wheelset 4411 fitted"}
    event["at"] = (t0 + 5 * DAY).isoformat()
    assert fleet.post(f"/api/v1/vehicles/{vid}/events", event, role="read").status == 403
    answer = fleet.post(f"/api/v1/vehicles/{vid}/events", event)
    assert answer.status == 201, answer.body
    assert answer.json()["kind"] == "replaced" and answer.json()["side"] is None

    old_alarm = fleet.get(before["alarm"]["url"]).json()
    assert old_alarm["state"] == "closed" and old_alarm["close_reason"] == "wheelset_replaced"
    for i, h in enumerate([0.0, 0.05]):
        rows = [wheel(1, "left", "ok", h, vehicle_id=vid), wheel(1, "right", "ok", h)]
        fleet.record(station, [(vid, "passenger")], t0 + (6 + i) * DAY, rows)

    h = fleet.get(f"/api/v1/wheels/{wheel_id}/history").json()
    assert [item["height_mm"] for item in h["items"]] == [0.0, 0.05]
    assert h["history"] == 1 and h["history_since"] is not None
    assert [(e["history"], e["passes"]) for e in h["earlier_histories"]] == [(0, 3)]
    assert h["trend"]["estimates"] == 2 and h["trend"]["mm_per_month"] is None
    assert h["alarm"] is None and h["seen"]["passes"] == 2
    everything = fleet.get(f"/api/v1/wheels/{wheel_id}/history?all=true").json()
    assert [i["history"] for i in everything["items"]] == [0, 0, 0, 1, 1]
    right = fleet.get(f"/api/v1/wheels/{_wheel_id(fleet, vid, 1, 'right')}/history").json()
    assert right["history"] == 1 and len(right["items"]) == 2  # the whole wheelset
    # a new exceeding wheel on the new wheelset is a new alarm
    fleet.record(station, [(vid, "passenger")], t0 + 9 * DAY, [wheel(1, "left", "exceeds", 0.8)])
    after = fleet.get(f"/api/v1/wheels/{wheel_id}").json()
    assert after["alarm"]["state"] == "open" and after["alarm"]["id"] != before["alarm"]["id"]
    events = fleet.get(f"/api/v1/vehicles/{vid}/events", role="maintenance").json()
    assert [e["kind"] for e in events] == ["replaced"]


def test_a_workshop_measurement_appears_in_accuracy(fleet: Fleet) -> None:
    vid, east, west = _vid(), _station(), _station()
    t0 = now() - 10 * DAY
    fleet.record(east, [(vid, "freight")], t0, [wheel(2, "right", "exceeds", 1.30)])
    fleet.record(west, [(vid, "freight")], t0 + DAY, [wheel(2, "right", "watch", 0.90)])
    fleet.record(east, [(vid, "freight")], t0 + 2 * DAY, [wheel(2, "right", "exceeds", 1.20)])
    too_late = t0 + 5 * DAY
    measured = {
        "kind": "measured",
        "axle": 2,
        "side": "right",
        "measured_height_mm": 1.10,
        "at": (t0 + 3 * DAY).isoformat(),
        "note": "gauge 17",
    }
    answer = fleet.post(f"/api/v1/vehicles/{vid}/events", measured)
    assert answer.status == 201, answer.body
    fleet.record(east, [(vid, "freight")], too_late, [wheel(2, "right", "exceeds", 3.0)])

    for station, estimate, verdict in ((east, 1.20, "both_exceed"), (west, 0.90, "missed")):
        got = fleet.get(f"/api/v1/accuracy?station={station}")
        assert got.status == 200, got.body
        report = got.json()
        assert [s["station_id"] for s in report["stations"]] == [station]
        stats = report["stations"][0]
        assert stats["measurements"] == 1
        assert stats["mae_mm"] == pytest.approx(abs(estimate - 1.10))
        assert stats["bias_mm"] == pytest.approx(estimate - 1.10)
        assert stats["verdicts"][verdict] == 1
        assert stats["verdict_agreement"] == (1.0 if verdict == "both_exceed" else 0.0)
        (pair,) = report["pairs"]
        assert pair["vehicle_id"] == vid and pair["limit_mm"] == 1.0
    bad = dict(measured, side=None)
    assert fleet.post(f"/api/v1/vehicles/{vid}/events", bad).status == 422
    bad = {"kind": "replaced", "axle": 1, "measured_height_mm": 1.0}
    assert fleet.post(f"/api/v1/vehicles/{vid}/events", bad).code == "invalid_event"
    assert fleet.post(f"/api/v1/vehicles/{vid}/events", {"kind": "x", "axle": 1}).status == 422
    naive = dict(measured, at="2025-03-01T12:00:00")
    assert fleet.post(f"/api/v1/vehicles/{vid}/events", naive).code == "naive_time"
    assert fleet.post("/api/v1/vehicles/UIC-none/events", measured).status == 404


def _alarms(fleet: Fleet, query: str) -> list[dict[str, Any]]:
    answer = fleet.get(f"/api/v1/alarms?{query}")
    assert answer.status == 200, answer.body
    return answer.json()["items"]  # type: ignore[no-any-return]


def test_an_alarm_is_opened_acknowledged_closed_and_reopened(fleet: Fleet) -> None:
    vid, station = _vid(), _station()
    t0 = now() - 3 * DAY
    fleet.record(station, [(vid, "passenger")], t0, [wheel(1, "left", "watch", 0.42)])
    (alarm,) = _alarms(fleet, f"station={station}")
    assert (alarm["state"], alarm["level"], alarm["vehicle_id"]) == ("open", "watch", vid)
    assert _alarms(fleet, f"station={station}&level=exceeds") == []
    fleet.record(
        station,
        [(vid, "passenger")],
        t0 + DAY,
        [wheel(1, "left", "exceeds", 0.61, speed_limit_kmh=100.0)],
    )
    (alarm,) = _alarms(fleet, f"station={station}&level=exceeds")
    assert alarm["worst_level"] == "exceeds" and alarm["speed_limit_kmh"] == 100.0
    url = alarm["url"]

    assert fleet.post(f"{url}/acknowledge", {"note": "x"}, role="read").status == 403
    ack = fleet.post(f"{url}/acknowledge", {"note": "booked for the lathe"})
    assert ack.status == 200, ack.body
    assert ack.json()["state"] == "acknowledged"
    assert ack.json()["acknowledged_by"] == "test maintenance"
    assert ack.json()["acknowledged_at"] is not None
    assert fleet.post(f"{url}/acknowledge", {}).code == "bad_state"
    assert fleet.post(f"{url}/close", {"reason": "because"}).status == 422
    closed = fleet.post(f"{url}/close", {"reason": "false_alarm", "note": "clean tread"})
    assert closed.status == 200 and closed.json()["state"] == "closed"
    assert closed.json()["close_reason"] == "false_alarm"
    assert fleet.post(f"{url}/close", {"reason": "other"}).status == 409
    assert _alarms(fleet, f"station={station}") == []
    assert len(_alarms(fleet, f"station={station}&state=closed")) == 1

    # a pass recorded before the close does not reopen it; one after it that exceeds does
    fleet.record(station, [(vid, "passenger")], t0 + 2 * DAY, [wheel(1, "left", "exceeds", 0.7)])
    assert _alarms(fleet, f"station={station}") == []
    fleet.record(station, [(vid, "passenger")], now(), [wheel(1, "left", "watch", 0.45)])
    assert _alarms(fleet, f"station={station}") == []
    fleet.record(station, [(vid, "passenger")], now(), [wheel(1, "left", "exceeds", 0.66)])
    (reopened,) = _alarms(fleet, f"station={station}")
    assert reopened["id"] == alarm["id"] and reopened["state"] == "open"
    assert reopened["reopened"] == 1 and reopened["height_mm"] == 0.66
    assert reopened["acknowledged_at"] is None and reopened["close_reason"] is None
    detail = fleet.get(url).json()
    assert [e["action"] for e in detail["events"]] == [
        "opened",
        "escalated",
        "acknowledged",
        "closed",
        "reopened",
    ]
    assert detail["events"][2]["by"] == "test maintenance"

    rows = parse_csv(
        fleet.get(f"/api/v1/alarms?station={station}&state=open", headers={"Accept": "text/csv"})
    )
    assert len(rows) == 1 and rows[0]["id"] == str(alarm["id"])
    assert rows[0]["vehicle_id"] == vid and float(rows[0]["height_mm"]) == 0.66
    assert rows[0]["reopened"] == "1" and rows[0]["state"] == "open"
    since = (now() + DAY).isoformat().replace("+00:00", "Z")
    assert _alarms(fleet, f"station={station}&since={since}") == []


def test_passes_of_the_same_wheel_stored_at_once_give_one_alarm(fleet: Fleet) -> None:
    vid, station = _vid(), _station()
    t0 = now() - DAY
    n = 6
    accepted = [
        fleet.upload_pass(station, [(vid, "freight")], t0 + i * timedelta(minutes=1))
        for i in range(n)
    ]
    claims = [take(fleet.sessions, a["job_id"]) for a in accepted]
    barrier = threading.Barrier(n)

    def complete(i: int) -> bool:
        from service.pipeline import jobs

        rows = [wheel(1, s, "exceeds", 1.5 + i / 10, vehicle_id=vid) for s in ("left", "right")]
        barrier.wait()
        return jobs.complete(fleet.sessions, claims[i], rows, 0.01)

    with ThreadPoolExecutor(n) as pool:
        assert list(pool.map(complete, range(n))) == [True] * n
    items = _alarms(fleet, f"vehicle={vid}&state=open&state=acknowledged&state=closed")
    assert sorted((a["axle"], a["side"]) for a in items) == [(1, "left"), (1, "right")]
    for item in items:
        detail = fleet.get(item["url"]).json()
        assert [e["action"] for e in detail["events"]] == ["opened"]
        assert item["last_pass_id"] == accepted[-1]["id"]  # the newest recording wins
        assert item["height_mm"] == pytest.approx(1.5 + (n - 1) / 10)


def test_the_pass_report_as_csv(fleet: Fleet) -> None:
    vid = _vid()
    rows = [
        wheel(a, s, "exceeds" if (a, s) == (2, "left") else "ok", 0.1 * a, vehicle_id=vid)
        for a in (1, 2)
        for s in ("left", "right")
    ]
    accepted = fleet.record(_station(), [(vid, "passenger")], now() - DAY, rows)
    report = fleet.get(accepted["url"]).json()
    table = parse_csv(fleet.get(accepted["url"], headers={"Accept": "text/csv"}))
    wheels = [w for v in report["vehicles"] for a in v["axles"] for w in a["wheels"]]
    assert len(table) == len(wheels) == 4
    for line, w in zip(table, wheels, strict=True):
        assert line["pass_id"] == str(report["id"]) and line["vehicle_id"] == vid
        assert (int(line["axle"]), line["side"], line["level"]) == (
            w["axle"],
            w["side"],
            w["level"],
        )
        assert float(line["height_mm"]) == pytest.approx(w["height_mm"])
        assert line["height_interval_mm"].startswith("[")
        assert "signature" not in line
    # JSON stays the default, and wins when it is asked for first
    assert fleet.get(accepted["url"]).headers["content-type"] == "application/json"
    both = fleet.get(accepted["url"], headers={"Accept": "application/json, text/csv"})
    assert both.headers["content-type"] == "application/json"


FLEET_ROUTES: list[tuple[str, str, dict[str, Any] | None, tuple[str, ...]]] = [
    ("GET", "/api/v1/vehicles/UIC-none", None, ("read", "maintenance")),
    ("GET", "/api/v1/vehicles/UIC-none/events", None, ("read", "maintenance")),
    ("POST", "/api/v1/vehicles/UIC-none/events", {"kind": "replaced", "axle": 1}, ("maintenance",)),
    ("GET", "/api/v1/wheels/987654", None, ("read", "maintenance")),
    ("GET", "/api/v1/wheels/987654/history", None, ("read", "maintenance")),
    ("GET", "/api/v1/alarms", None, ("read", "maintenance")),
    ("GET", "/api/v1/alarms/987654", None, ("read", "maintenance")),
    ("POST", "/api/v1/alarms/987654/acknowledge", {}, ("maintenance",)),
    ("POST", "/api/v1/alarms/987654/close", {"reason": "other"}, ("maintenance",)),
    ("GET", "/api/v1/accuracy", None, ("read", "maintenance")),
    ("GET", "/api/v1/stations/NO-SUCH-STATION/health", None, ("read", "maintenance")),
]


@pytest.mark.parametrize(
    "route", FLEET_ROUTES, ids=[f"{m} {p.removeprefix('/api/v1')}" for m, p, _, _ in FLEET_ROUTES]
)
def test_roles_by_fleet_route(
    fleet: Fleet, route: tuple[str, str, dict[str, Any] | None, tuple[str, ...]]
) -> None:
    method, path, body, allowed = route
    data = None if body is None else __import__("json").dumps(body).encode()
    headers = {"Content-Type": "application/json"}
    for caller in ("none", "unknown", *ROLES):
        key = {"none": None, "unknown": "sw_not-a-key"}.get(caller, fleet.keys.get(caller))
        answer = fleet.server.request(method, path, data, key=key, headers=headers)
        if caller in ("none", "unknown"):
            assert answer.status == 401, (caller, answer.body)
        elif caller in allowed or caller == "admin":
            assert answer.status not in (401, 403), (caller, answer.body)
        else:
            assert answer.status == 403 and answer.code == "forbidden", (caller, answer.body)
