"""The station's own health over real HTTP, on SQLite and PostgreSQL (issue 23, a slice).

The faulty pass is the committed virtual-station pass tests/data/analysis/faults-decreasing, whose
truth (its ``.json``) names the sensor faults the simulator put in: sleeper 4 left dead (``dead:
flat``), sleeper 7 right clipping at 30 kN (``saturation_kn``), every sensor's white noise 0.2 kN.
The healthy pass is tests/data/analysis/healthy-freight (no fault in its truth). Each is renamed
to a station of its own before upload, so that stations and files do not collide between tests.
"""

from __future__ import annotations

import dataclasses
import io
import json
from collections.abc import Iterator
from datetime import datetime, timedelta
from pathlib import Path
from typing import Any

import pytest
from prometheus_client.parser import text_string_to_metric_families

from detector.passes import ns_from_datetime
from detector.recording import read_pass, write_pass
from service.integrations.webhooks import verify
from tests.service_helpers import (
    ROOT,
    Receiver,
    Server,
    database_for,
    free_port,
    role_keys,
    scalewatch,
    service_env,
    station_mcap,
    unique_station,
    wait_for,
)

ANALYSIS = ROOT / "tests" / "data" / "analysis"
FAULTY = ANALYSIS / "faults-decreasing"
HEALTHY = ANALYSIS / "healthy-freight"


def _truth_faults(fixture: Path) -> dict[str, str]:
    """The sensor faults of a fixture's truth, by channel name: ``dead`` for a dead sensor,
    ``saturated`` for one that clips (the detector's names)."""
    truth = json.loads(fixture.with_suffix(".json").read_text())
    faults = {}
    for s in truth["sensors"]:
        name = f"sleeper {s['sleeper']} {s['rail']}"
        if s["dead"]:
            faults[name] = "dead"
        elif s["saturation_kn"] is not None:
            faults[name] = "saturated"
    return faults


def _truth_noise_n(fixture: Path) -> dict[str, float]:
    truth = json.loads(fixture.with_suffix(".json").read_text())
    return {f"sleeper {s['sleeper']} {s['rail']}": 1e3 * s["noise_kn"] for s in truth["sensors"]}


def _mcap(fixture: Path, station: str, later_h: float = 0.0) -> bytes:
    """The fixture's pass at ``station``, recorded ``later_h`` hours after the fixture was."""
    p = read_pass(fixture.with_suffix(".mcap"))
    start = p.metadata.start_time + timedelta(hours=later_h)
    p = dataclasses.replace(
        p,
        start_time_ns=ns_from_datetime(start),
        metadata=p.metadata.model_copy(update={"station_id": station, "start_time": start}),
    )
    out = io.BytesIO()
    write_pass(p, out)
    return out.getvalue()


@dataclasses.dataclass
class Service:
    server: Server
    keys: dict[str, str]

    def get(self, path: str, role: str = "read") -> Any:
        return self.server.get(path, self.keys[role])

    def processed(self, data: bytes) -> dict[str, Any]:
        """Upload a pass and wait for its report (processed)."""
        answer = self.server.upload(data, self.keys["ingest"])
        assert answer.status == 202, answer.body
        url = answer.json()["url"]
        report = wait_for(
            lambda: (r := self.get(url).json())["status"] in ("processed", "failed") and r,
            timeout=120,
        )
        assert report["status"] == "processed", report
        return report  # type: ignore[no-any-return]


@pytest.fixture(scope="module", params=["sqlite", "postgresql"])
def service(
    request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[Service]:
    data_dir = tmp_path_factory.mktemp(f"station-health-{request.param}") / "data"
    server = Server(data_dir, database_for(request, data_dir), {"embedded_worker": True}).start()
    try:
        yield Service(server, role_keys(server, ("read", "ingest", "maintenance")))
    finally:
        server.stop()


def _faulty_channels(body: dict[str, Any]) -> dict[str, str]:
    return {
        c["name"]: c["latest"]["state"] for c in body["channels"] if c["latest"]["state"] != "ok"
    }


def test_a_faulty_pass_makes_its_station_degraded(service: Service) -> None:
    station = unique_station("FAULTY")
    report = service.processed(_mcap(FAULTY, station))
    expected = _truth_faults(FAULTY)
    assert expected == {"sleeper 4 left": "dead", "sleeper 7 right": "saturated"}

    answer = service.get(f"/api/v1/stations/{station}/health")
    assert answer.status == 200, answer.body
    body = answer.json()
    assert body["status"] == "degraded"
    assert body["why"] == "sleeper 4 left: dead; sleeper 7 right: saturated"
    assert body["since"] == report["recorded_at"]
    assert _faulty_channels(body) == expected
    assert len(body["channels"]) == 20 and all(len(c["history"]) == 1 for c in body["channels"])
    dead = next(c for c in body["channels"] if c["name"] == "sleeper 4 left")
    assert dead["latest"]["used"] is False and dead["latest"]["working"] is False
    assert dead["history"][0]["pass_id"] == report["id"]
    # the noise floor of every unclipped channel: the truth's 0.2 kN, within 5 %
    noise = _truth_noise_n(FAULTY)
    for c in body["channels"]:
        if c["latest"]["state"] != "saturated":
            assert c["latest"]["noise_n"] == pytest.approx(noise[c["name"]], rel=0.05), c
    (quality,) = body["passes"]
    assert quality["pass_id"] == report["id"] and quality["analysed"] is True
    assert (quality["channels"], quality["working_channels"]) == (20, 19)  # the dead one
    assert sorted(quality["faulty"]) == sorted(expected)

    # the pass's own report carries the same channel health
    health = report["health"]
    states = {f"sleeper {c['sleeper']} {c['rail']}": c["state"] for c in health["channel_states"]}
    assert {k: v for k, v in states.items() if v != "ok"} == expected
    assert health["wheels_not_covered"] == 0 and health["flags"] == []
    assert set(health["noise_floor_n"]) == {"left", "right"}


def test_wheels_judged_with_a_faulty_channel_say_so_and_keep_their_verdict(
    service: Service,
) -> None:
    report = service.processed(_mcap(FAULTY, unique_station("REASON")))
    wheels = [w for v in report["vehicles"] for a in v["axles"] for w in a["wheels"]]
    # the verdicts as tests/test_service_worker.py has them: the scaled wheel (vehicle 1, axle 4,
    # right) exceeds, every other wheel is ok
    assert [(w["vehicle"], w["axle"], w["side"]) for w in wheels if w["level"] != "ok"] == [
        (1, 4, "right")
    ]
    notes = (
        "(sleeper 4 left dead during this pass)",
        "(sleeper 7 right saturated during this pass)",
    )
    exceeds = next(w for w in wheels if w["level"] == "exceeds")
    assert exceeds["reason"].startswith("exceeds: scale height")
    assert exceeds["reason"].endswith(notes[0]) or exceeds["reason"].endswith(notes[1])
    for w in wheels:
        assert w["reason"].endswith(notes) or w["reason"].endswith(
            tuple(f"Judged with {n[1:-1]}." for n in notes)
        ), w


def test_a_healthy_pass_leaves_its_station_ok(service: Service) -> None:
    station = unique_station("HEALTHY")
    assert _truth_faults(HEALTHY) == {}
    report = service.processed(_mcap(HEALTHY, station))
    body = service.get(f"/api/v1/stations/{station}/health").json()
    assert (body["status"], body["why"]) == ("ok", "every channel ok in the last 1 pass")
    assert body["since"] == report["recorded_at"]
    assert _faulty_channels(body) == {} and len(body["channels"]) == 20
    assert all(
        w["reason"] is None for v in report["vehicles"] for a in v["axles"] for w in a["wheels"]
    )


def test_a_station_that_cannot_judge_its_wheels_is_failing(service: Service) -> None:
    """The small synthetic pass (tests/test_recording.make_pass: noise on three sleepers) shows
    no axle: the detector cannot analyse it, so the station judged no wheel."""
    station = unique_station("FAILING")
    service.processed(station_mcap(station, seed=2301))
    body = service.get(f"/api/v1/stations/{station}/health").json()
    assert body["status"] == "failing"
    assert body["why"].startswith("the pass could not be analysed: "), body["why"]
    assert body["channels"] == [] and body["passes"][0]["analysed"] is False


def test_the_overview_no_longer_says_ok_for_a_degraded_station(service: Service) -> None:
    faulty, healthy = unique_station("OV-FAULTY"), unique_station("OV-HEALTHY")
    service.processed(_mcap(FAULTY, faulty))
    service.processed(_mcap(HEALTHY, healthy))
    # the fixtures were recorded on 2025-03-01: received now, they are in the window
    stations = {s["id"]: s for s in service.get("/api/v1/overview").json()["stations"]}
    assert stations[healthy]["health"] == "ok", stations[healthy]
    assert stations[faulty]["health"] == "degraded", stations[faulty]
    assert stations[faulty]["unknown_wheels"] == 0  # by its wheels alone it would be ok
    assert stations[faulty]["health_reason"] == "sleeper 4 left: dead; sleeper 7 right: saturated"


def test_an_unknown_station_is_404_and_roles_are_checked(service: Service) -> None:
    answer = service.get("/api/v1/stations/NO-SUCH-STATION/health")
    assert answer.status == 404
    assert answer.json() == {
        "detail": {"code": "not_found", "message": "no station NO-SUCH-STATION"}
    }
    assert service.get("/api/v1/stations/NO-SUCH-STATION/health", "maintenance").status == 404
    assert service.get("/api/v1/stations/NO-SUCH-STATION/health", "ingest").code == "forbidden"
    assert service.server.get("/api/v1/stations/X/health").status == 401
    assert service.get("/api/v1/stations/X/health?passes=0").status == 422
    spec = service.server.get("/openapi.json").json()
    operation = spec["paths"]["/api/v1/stations/{station_id}/health"]["get"]
    assert {"200", "401", "403", "404", "422"} <= set(operation["responses"])


def _metrics(service: Service) -> dict[tuple[str, tuple[tuple[str, str], ...]], float]:
    answer = service.get("/metrics")
    assert answer.status == 200, answer.body
    values = {}
    for family in text_string_to_metric_families(answer.body.decode()):
        for sample in family.samples:
            values[(sample.name, tuple(sorted(sample.labels.items())))] = sample.value
    return values


def test_metrics_per_station(service: Service) -> None:
    station = unique_station("METRICS")
    report = service.processed(_mcap(FAULTY, station))
    values = _metrics(service)
    label = (("station", station),)
    assert values[("scalewatch_station_channels", label)] == 20
    assert values[("scalewatch_station_working_channels", label)] == 19
    floors = report["health"]["noise_floor_n"]
    for rail in ("left", "right"):
        key = ("scalewatch_station_noise_floor_newtons", (("rail", rail), ("station", station)))
        assert values[key] == pytest.approx(floors[rail])
    # the pass was recorded 2025-03-01 (the fixture's time) and received just now: its age is
    # the time since it was received, seconds
    age = values[("scalewatch_station_last_pass_age_seconds", label)]
    assert 0 <= age < 300, age


@pytest.mark.parametrize("database", ["sqlite", "postgresql"], indirect=True)
def test_a_station_quiet_longer_than_its_interval_is_silent(database: str, tmp_path: Path) -> None:
    settings = {"embedded_worker": False, "station_expected_interval_s": 1}
    server = Server(tmp_path / "data", database, settings).start()
    try:
        keys = role_keys(server, ("read", "ingest"))
        station = unique_station("SILENT")
        assert server.upload(station_mcap(station, seed=2302), keys["ingest"]).status == 202
        received = datetime.now().astimezone()
        body = wait_for(
            lambda: (
                (b := server.get(f"/api/v1/stations/{station}/health", keys["read"]).json())[
                    "status"
                ]
                == "silent"
                and b
            ),
            timeout=20,
        )
        assert body["why"].endswith("nothing for longer than its expected interval of 1 s")
        last = datetime.fromisoformat(body["last_pass_at"])
        assert datetime.fromisoformat(body["since"]) == last + timedelta(seconds=1)
        assert abs((last - received).total_seconds()) < 30
    finally:
        server.stop()


@pytest.mark.parametrize("database", ["sqlite", "postgresql"], indirect=True)
def test_a_station_status_change_is_a_webhook_event(database: str, tmp_path: Path) -> None:
    settings = {
        "embedded_worker": True,
        "station_health_passes": 1,
        "webhook_allow_http": True,
        "webhook_allow": "127.0.0.1",
        "webhook_retry_base_s": 0.2,
    }
    server = Server(tmp_path / "data", database, settings).start()
    receiver = Receiver(free_port())
    try:
        service = Service(server, role_keys(server, ("read", "ingest")))
        secret = "whsec_station_status_test_secret"
        created = server.request(
            "POST",
            "/api/v1/webhooks",
            json.dumps(
                {
                    "url": f"http://127.0.0.1:{receiver.httpd.server_port}/hook",
                    "secret": secret,
                    "events": ["station.status"],
                }
            ).encode(),
            key=service.keys["admin"],
            headers={"Content-Type": "application/json"},
        )
        assert created.status == 201, created.body
        station = unique_station("HOOK")
        faulty = service.processed(_mcap(FAULTY, station))
        wait_for(lambda: len(receiver.got) >= 1, timeout=30)
        service.processed(_mcap(HEALTHY, station, later_h=1.0))
        wait_for(lambda: len(receiver.got) >= 2, timeout=30)
        events = []
        for headers, body, _code in receiver.got:
            assert verify(secret, headers["scalewatch-signature"], body)
            events.append(json.loads(body))
        assert [e["event"] for e in events] == ["station.status", "station.status"]
        first, second = (e["station"] for e in events)
        assert (first["id"], first["previous"], first["status"]) == (station, "ok", "degraded")
        assert first["why"] == "sleeper 4 left: dead; sleeper 7 right: saturated"
        assert first["pass_id"] == faulty["id"]
        assert first["url"] == f"/api/v1/stations/{station}/health"
        assert (second["previous"], second["status"]) == ("degraded", "ok")
    finally:
        receiver.close()
        server.stop()


@pytest.fixture
def database(request: pytest.FixtureRequest, tmp_path: Path) -> str:
    return database_for(request, tmp_path / "data")


def test_assess_prints_the_channel_faults_under_its_table(tmp_path: Path) -> None:
    env = service_env(tmp_path / "data", "")
    proc = scalewatch("assess", str(FAULTY.with_suffix(".mcap")), env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    start = lines.index("channel faults (2 of 20 channels):")
    assert lines[start - 1].startswith("levels: ")
    assert lines[start + 1].startswith("  sleeper 4 left: dead — no response to the train")
    assert lines[start + 2].startswith("  sleeper 7 right: saturated — clipped: ")
    healthy = scalewatch("assess", str(HEALTHY.with_suffix(".mcap")), env=env, timeout=300)
    assert healthy.returncode == 0, healthy.stderr
    assert "channels: all 20 ok" in healthy.stdout.splitlines()
    assert "channel faults" not in healthy.stdout
