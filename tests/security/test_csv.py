"""CSV formula injection (issue 21): ids and notes a client sends cannot start a formula in an
export (OWASP's rule: a leading ``'``), while numbers stay numbers.

The exports are the real ones (``Accept: text/csv`` on ``/alarms``, ``/passes/{id}``,
``/vehicles/{id}`` of ``scalewatch serve`` on SQLite and PostgreSQL, and the writer of
``scalewatch assess --csv``).
"""

from __future__ import annotations

import csv
import urllib.parse
import uuid
from datetime import timedelta
from pathlib import Path
from typing import Any

import pytest

from service.api.csv_cells import safe_cell
from service.cli.assess import write_csv
from tests.fleet_helpers import Fleet, now, parse_csv, wheel

CSV = {"Accept": "text/csv"}


def _ids() -> tuple[str, list[str]]:
    tag = uuid.uuid4().hex[:8]
    station = f'=HYPERLINK("http://evil.example/?"&A1,"open {tag}")'
    vehicles = [f"+SUM(1,{tag})", f"-2+3+cmd|' /C calc'!A{tag}", f"@SUM({tag})"]
    return station, vehicles


def _record(fleet: Fleet) -> tuple[str, list[str], dict[str, Any]]:
    station, vehicles = _ids()
    rows = [
        wheel(1, "left", "exceeds", 1.4, vehicle=i + 1, vehicle_id=vid) | {"residual": -1.5}
        for i, vid in enumerate(vehicles)
    ]
    accepted = fleet.record(
        station, [(v, "freight") for v in vehicles], now() - timedelta(hours=2), rows
    )
    return station, vehicles, accepted


def test_the_alarm_export_escapes_station_vehicle_and_note(fleet: Fleet) -> None:
    station, vehicles, _ = _record(fleet)
    query = f"/api/v1/alarms?station={urllib.parse.quote(station)}"
    alarms = fleet.get(query).json()["items"]
    assert len(alarms) == 3
    notes = {}
    for alarm, note in zip(alarms, ["=1+2", "@cmd", "-3-4"], strict=True):
        answer = fleet.post(f"/api/v1/alarms/{alarm['id']}/acknowledge", {"note": note})
        assert answer.status == 200, answer.body
        notes[str(alarm["id"])] = note
    table = parse_csv(fleet.get(query, headers=CSV))
    assert sorted((r["station_id"], r["vehicle_id"], r["note"]) for r in table) == sorted(
        ("'" + station, "'" + alarm["vehicle_id"], "'" + notes[str(alarm["id"])])
        for alarm in alarms
    )
    assert {a["vehicle_id"] for a in alarms} == set(vehicles)


def test_the_pass_report_escapes_ids_and_keeps_negative_numbers(fleet: Fleet) -> None:
    station, vehicles, accepted = _record(fleet)
    table = parse_csv(fleet.get(accepted["url"], headers=CSV))
    flagged = [r for r in table if r["level"] == "exceeds"]
    assert [(r["station_id"], r["vehicle_id"], r["residual"]) for r in flagged] == [
        ("'" + station, "'" + vid, "-1.5") for vid in vehicles
    ]


def test_the_vehicle_export_escapes_its_id_and_station(fleet: Fleet) -> None:
    station, vehicles, _ = _record(fleet)
    vid = vehicles[0]  # "+SUM(1,…)" (the path cannot carry the "/" of the second)
    answer = fleet.get(f"/api/v1/vehicles/{urllib.parse.quote(vid, safe='')}", headers=CSV)
    table = parse_csv(answer)
    assert {(r["vehicle_id"], r["station_id"]) for r in table if r["station_id"]} == {
        ("'" + vid, "'" + station)
    }
    disposition = answer.headers["content-disposition"]
    assert disposition.count('"') == 2 and "|" not in disposition


def test_assess_csv_escapes_a_vehicle_id_and_a_reason(tmp_path: Path) -> None:
    row = {
        "vehicle": 1,
        "vehicle_id": "=2+5",
        "axle": 1,
        "side": "left",
        "defect": "unclassified",
        "height_mm": -0.25,
        "height_interval_mm": [-0.5, 0.1],
        "p_exceeds": {"0.5": 0.0, "1.0": 0.0},
        "level": "unknown",
        "reason": "@unclassified impact",
    }
    path = tmp_path / "wheels.csv"
    write_csv([row], path)
    with path.open(newline="") as fh:
        (line,) = list(csv.DictReader(fh))
    assert (line["vehicle_id"], line["reason"]) == ("'=2+5", "'@unclassified impact")
    assert (line["height_mm"], line["height_low_mm"]) == ("-0.25", "-0.5")


@pytest.mark.parametrize(
    ("text", "written"),
    [
        ("=1+2", "'=1+2"),
        ("+1+2", "'+1+2"),
        ("-1+2", "'-1+2"),
        ("@SUM(A1)", "'@SUM(A1)"),
        ("\t=1+2", "'\t=1+2"),
        ("\r=1+2", "'\r=1+2"),
        ("-inf", "'-inf"),
        ("-1.5", "-1.5"),
        ("+3", "+3"),
        ("-2.5e-3", "-2.5e-3"),
        ("UIC-505200700012", "UIC-505200700012"),
        ("'=1", "'=1"),
    ],
)
def test_a_cell_is_neutralised_by_owasps_rule(text: str, written: str) -> None:
    assert safe_cell(text) == written
