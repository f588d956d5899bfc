"""Integrators over real HTTP on SQLite and PostgreSQL: webhooks to a real receiver, batches,
``scalewatch upload`` stopped and resumed, reassessment, ``/assess``, ``/metrics``, CORS, limits.

Assessments are stored through the service's own path (``jobs.complete``, tests/fleet_helpers.py);
webhook deliveries are sent by a real ``scalewatch worker`` process.
"""

from __future__ import annotations

import dataclasses
import io
import json
import signal
import subprocess
import sys
import tarfile
import time
import uuid
import zipfile
from collections.abc import Iterator
from datetime import timedelta
from pathlib import Path
from typing import Any

import pytest
from prometheus_client.parser import text_string_to_metric_families

from detector.recording import Pass, pass_to_json, read_pass, write_pass
from service.integrations.webhooks import verify
from service.pipeline import jobs
from tests.fleet_helpers import Fleet, now, parse_csv, take, wheel
from tests.service_helpers import (
    ROOT,
    Receiver,
    free_port,
    multipart,
    station_mcap,
    station_pass,
    wait_for,
)
from tests.test_recording import VendorFile

DAY = timedelta(days=1)


def _vid() -> str:
    return f"UIC-{uuid.uuid4().hex[:10]}"


def _station() -> str:
    return f"I-{uuid.uuid4().hex[:8]}"


def _deliveries(fleet: Fleet, hook_id: int) -> list[dict[str, Any]]:
    answer = fleet.get(f"/api/v1/webhooks/{hook_id}/deliveries", role="admin")
    assert answer.status == 200, answer.body
    return answer.json()  # type: ignore[no-any-return]


def test_a_webhook_is_signed_retried_and_loses_nothing_while_down(fleet: Fleet) -> None:
    port = free_port()
    secret = "whsec_" + uuid.uuid4().hex
    created = fleet.post(
        "/api/v1/webhooks",
        {"url": f"http://127.0.0.1:{port}/hook", "secret": secret, "description": "test"},
        role="admin",
    )
    assert created.status == 201, created.body
    hook = created.json()
    assert hook["secret"] == secret and set(hook["events"]) == {"alarm.exceeds", "alarm.reopened"}
    assert "secret" not in fleet.get(f"/api/v1/webhooks/{hook['id']}", role="admin").json()
    worker = subprocess.Popen(
        [sys.executable, "-m", "service.cli", "worker"],
        env=fleet.server.env,
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    receiver = None
    try:
        vid, station = _vid(), _station()
        # the receiver is down: ingestion and assessment go on
        started = time.monotonic()
        first = fleet.record(
            station, [(vid, "freight")], now() - DAY, [wheel(1, "left", "exceeds", 1.4)]
        )
        second = fleet.record(
            station, [(vid, "freight")], now() - DAY / 2, [wheel(2, "right", "exceeds", 1.6)]
        )
        assert time.monotonic() - started < 10
        assert fleet.get(first["url"]).json()["status"] == "processed"
        assert fleet.get(second["url"]).json()["status"] == "processed"
        wait_for(
            lambda: (
                len(_deliveries(fleet, hook["id"])) == 2
                and all(d["attempts"] >= 2 for d in _deliveries(fleet, hook["id"]))
            ),
            timeout=30,
        )
        for d in _deliveries(fleet, hook["id"]):
            assert d["status"] == "pending" and d["last_status_code"] is None
            assert d["last_error"]
        receiver = Receiver(port, [500])  # back up, but its first answer is a 500
        done = wait_for(
            lambda: (
                [d for d in _deliveries(fleet, hook["id"]) if d["status"] == "delivered"]
                if all(d["status"] == "delivered" for d in _deliveries(fleet, hook["id"]))
                else None
            ),
            timeout=30,
        )
        assert len(done) == 2
        codes = [code for _, _, code in receiver.got]
        assert codes.count(500) == 1 and codes.count(200) == 2
        failed = next(d for d in done if any(a["status_code"] == 500 for a in d["attempt_log"]))
        assert [a["status_code"] for a in failed["attempt_log"]][-2:] == [500, 200]
        assert failed["attempt_log"][0]["status_code"] is None  # refused while it was down
        for headers, body, _ in receiver.got:
            assert verify(secret, headers["scalewatch-signature"], body)
            assert not verify("whsec_wrong" + "x" * 20, headers["scalewatch-signature"], body)
            assert not verify(secret, headers["scalewatch-signature"], body + b" ")
            assert headers["scalewatch-event"] == "alarm.exceeds"
        payloads = {json.loads(b)["alarm"]["axle"]: json.loads(b) for _, b, c in receiver.got}
        assert payloads[1]["alarm"]["vehicle_id"] == vid
        assert payloads[2]["alarm"]["level"] == "exceeds"
        assert payloads[2]["alarm"]["pass_id"] == second["id"]
        # a stale signature (replay) is refused by the receiver's check
        headers, body, _ = receiver.got[-1]
        stale = headers["scalewatch-signature"].split(",")
        assert not verify(secret, headers["scalewatch-signature"], body, tolerance_s=-1)
        assert stale[0].startswith("t=")
    finally:
        worker.send_signal(signal.SIGTERM)
        worker.wait(timeout=30)
        if receiver is not None:
            receiver.close()
        assert (
            fleet.server.request(
                "DELETE", f"/api/v1/webhooks/{hook['id']}", key=fleet.keys["admin"]
            ).status
            == 204
        )


def _files(fleet: Fleet, station: str, n: int, seed: int) -> list[bytes]:
    return [station_mcap(station, seed=seed + i) for i in range(n)]


def _multi(parts: list[tuple[str, bytes]]) -> tuple[bytes, str]:
    boundary = uuid.uuid4().hex
    body = b""
    for name, data in parts:
        body += (
            (
                f'--{boundary}\r\nContent-Disposition: form-data; name="files"; '
                f'filename="{name}"\r\nContent-Type: application/octet-stream\r\n\r\n'
            ).encode()
            + data
            + b"\r\n"
        )
    body += f"--{boundary}--\r\n".encode()
    return body, f"multipart/form-data; boundary={boundary}"


def _batch(fleet: Fleet, body: bytes, content_type: str) -> dict[str, Any]:
    answer = fleet.server.request(
        "POST",
        "/api/v1/passes/batch",
        body,
        key=fleet.keys["ingest"],
        headers={"Content-Type": content_type},
    )
    assert answer.status == 200, answer.body
    return answer.json()  # type: ignore[no-any-return]


def _total(fleet: Fleet, station: str) -> int:
    return int(fleet.get(f"/api/v1/passes?station={station}").json()["total"])


def test_a_batch_with_a_corrupt_file_keeps_the_good_ones(fleet: Fleet) -> None:
    station = _station()
    good = _files(fleet, station, 3, seed=500)
    document = pass_to_json(station_pass(station, seed=510)).encode()
    body, content_type = _multi(
        [
            ("a.mcap", good[0]),
            ("corrupt.mcap", VendorFile().build()[:3000]),
            ("b.mcap", good[1]),
            ("again.mcap", good[0]),
            ("c.json", document),
        ]
    )
    result = _batch(fleet, body, content_type)
    assert (result["files"], result["accepted"], result["duplicates"], result["rejected"]) == (
        5,
        3,
        1,
        1,
    )
    by_name = {r["name"]: r for r in result["results"]}
    assert by_name["corrupt.mcap"]["status"] == 422
    assert by_name["corrupt.mcap"]["code"] == "truncated"
    assert by_name["again.mcap"]["id"] == by_name["a.mcap"]["id"]
    assert by_name["c.json"]["status"] == 202
    assert _total(fleet, station) == 3
    report = fleet.get(by_name["b.mcap"]["url"]).json()
    assert report["station_id"] == station
    assert list((fleet.server.data_dir / "tmp").iterdir()) == []


def _tar(entries: list[tuple[str, bytes | None]], mode: str = "w") -> bytes:
    out = io.BytesIO()
    with tarfile.open(fileobj=out, mode=mode) as archive:  # type: ignore[call-overload]
        for name, data in entries:
            info = tarfile.TarInfo(name)
            if data is None:
                info.type, info.linkname = tarfile.SYMTYPE, "/etc/passwd"
                archive.addfile(info)
            else:
                info.size = len(data)
                archive.addfile(info, io.BytesIO(data))
    return out.getvalue()


def test_archives_refuse_dotdot_and_absolute_entries(fleet: Fleet, tmp_path: Path) -> None:
    station = _station()
    good = _files(fleet, station, 4, seed=600)
    tar = _tar(
        [
            ("passes/one.mcap", good[0]),
            ("../evil.mcap", good[1]),
            ("/tmp/absolute.mcap", good[2]),
            ("passes/link.mcap", None),
            ("passes/two.mcap", good[3]),
        ],
        mode="w:gz",
    )
    result = _batch(fleet, tar, "application/gzip")
    codes = {r["name"]: (r["status"], r["code"]) for r in result["results"]}
    assert codes == {
        "passes/one.mcap": (202, None),
        "../evil.mcap": (422, "unsafe_path"),
        "/tmp/absolute.mcap": (422, "unsafe_path"),
        "passes/link.mcap": (422, "not_a_file"),
        "passes/two.mcap": (202, None),
    }
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w") as archive:
        archive.writestr("ok/three.mcap", good[2])
        archive.writestr("ok/../../evil.mcap", good[1])
        archive.writestr("bad.mcap", b"not a recording")
    result = _batch(fleet, out.getvalue(), "application/zip")
    codes = {r["name"]: (r["status"], r["code"]) for r in result["results"]}
    assert codes == {
        "ok/three.mcap": (202, None),
        "ok/../../evil.mcap": (422, "unsafe_path"),
        "bad.mcap": (422, "not_mcap"),
    }
    assert _total(fleet, station) == 3
    root = fleet.server.data_dir.parent
    assert not list(root.rglob("evil.mcap")) and not list(root.rglob("absolute.mcap"))
    broken = fleet.server.request(
        "POST",
        "/api/v1/passes/batch",
        b"this is no archive",
        key=fleet.keys["ingest"],
        headers={"Content-Type": "application/x-tar"},
    )
    assert broken.status == 422 and broken.code == "bad_archive"
    other = fleet.server.request(
        "POST",
        "/api/v1/passes/batch",
        b"a,b",
        key=fleet.keys["ingest"],
        headers={"Content-Type": "text/csv"},
    )
    assert other.status == 415


def test_upload_is_stopped_and_resumed(fleet: Fleet, tmp_path: Path) -> None:
    station = _station()
    directory = tmp_path / "recordings"
    (directory / "day1").mkdir(parents=True)
    n = 30
    for i, data in enumerate(_files(fleet, station, n, seed=700)):
        (directory / ("day1" if i % 2 else "") / f"p{i:03d}.mcap").write_bytes(data)
    (directory / "broken.mcap").write_bytes(b"not a recording")
    (directory / "notes.txt").write_text("not a recording either")
    env = fleet.server.env | {"SCALEWATCH_API_KEY": fleet.keys["ingest"]}
    command = [
        sys.executable,
        "-m",
        "service.cli",
        "upload",
        str(directory),
        "--url",
        fleet.server.base,
    ]
    first = subprocess.Popen(
        command, env=env, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    wait_for(lambda: _total(fleet, station) >= 3 or first.poll() is not None, step=0.01)
    first.send_signal(signal.SIGINT)
    first.communicate(timeout=60)
    before = _total(fleet, station)
    assert before >= 1

    again = subprocess.run(
        [*command, "--json"], env=env, cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert again.returncode == 1, again.stderr  # the broken file is refused
    summary = json.loads(again.stdout)
    assert summary["uploaded"] + summary["skipped"] == n
    assert summary["skipped"] >= before and summary["uploaded"] == n - summary["skipped"]
    assert [r["file"] for r in summary["refused"]] == ["broken.mcap"]
    assert summary["refused"][0]["detail"]["code"] == "not_mcap"
    assert _total(fleet, station) == n
    third = subprocess.run(command, env=env, cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert "uploaded 0, skipped 30" in third.stdout
    assert "upload" in third.stderr and "%" in third.stderr  # the progress bar
    # the refusal said as one line, code and message, not as a Python dict
    assert "broken.mcap: HTTP 422 not_mcap: this is not an MCAP recording" in third.stderr
    assert "{'code'" not in third.stderr
    missing = subprocess.run(
        [sys.executable, "-m", "service.cli", "upload", str(directory), "--url", "x"],
        env={k: v for k, v in env.items() if k != "SCALEWATCH_API_KEY"},
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert missing.returncode == 2 and "SCALEWATCH_API_KEY" in missing.stderr


def test_a_reassessment_keeps_the_old_assessment(fleet: Fleet) -> None:
    vid, station = _vid(), _station()
    rows = [wheel(1, "left", "watch", 0.42, vehicle_id=vid) | {"library_version": "lib-1"}]
    accepted = fleet.record(station, [(vid, "passenger")], now() - DAY, rows)
    url = accepted["url"]
    assert fleet.post(f"{url}/reassess", role="maintenance").status == 403
    job = fleet.post(f"{url}/reassess", role="admin")
    assert job.status == 202, job.body
    assert job.json()["kind"] == "reassess" and job.json()["status"] == "queued"
    assert fleet.post(f"{url}/reassess", role="admin").code == "already_queued"
    rows = [wheel(1, "left", "exceeds", 0.55, vehicle_id=vid) | {"library_version": "lib-2"}]
    assert fleet.store(job.json()["id"], rows)

    report = fleet.get(url).json()
    (current,) = [w for v in report["vehicles"] for a in v["axles"] for w in a["wheels"]]
    assert current["library_version"] == "lib-2" and current["height_mm"] == 0.55
    assert "assessments" not in report or report["assessments"] is None
    history = fleet.get(f"{url}?history=true").json()["assessments"]
    assert [(h["kind"], h["current"], h["library_version"]) for h in history] == [
        ("reassess", True, "lib-2"),
        ("assess", False, "lib-1"),
    ]
    assert history[1]["wheels"][0]["height_mm"] == 0.42
    wheel_id = current["wheel_id"]
    items = fleet.get(f"/api/v1/wheels/{wheel_id}/history").json()["items"]
    assert [i["height_mm"] for i in items] == [0.55]
    (alarm,) = fleet.get(f"/api/v1/alarms?vehicle={vid}").json()["items"]
    assert alarm["level"] == "exceeds"

    many = fleet.post("/api/v1/passes/reassess", {"station": station}, role="admin")
    assert many.status == 202 and many.json()["queued"] == 1, many.body
    assert fleet.post("/api/v1/passes/reassess", {}, role="admin").code == "no_selection"
    again = fleet.post("/api/v1/passes/reassess", {"station": station}, role="admin").json()
    assert again["queued"] == 0 and again["skipped"] == 1
    assert fleet.store(many.json()["job_ids"][0], rows)
    assert len(fleet.get(f"{url}?history=true").json()["assessments"]) == 3


def _report(fleet: Fleet, url: str, etag: str | None = None, csv: bool = False) -> Any:
    headers = {"If-None-Match": etag} if etag else {}
    if csv:
        headers["Accept"] = "text/csv"
    return fleet.get(url, headers=headers)


def _wheels_of(report: dict[str, Any]) -> list[dict[str, Any]]:
    return [w for v in report["vehicles"] for a in v["axles"] for w in a["wheels"]]


def test_the_report_follows_every_change_with_its_etag(fleet: Fleet) -> None:
    """The report is served from a cache of serialised reports: every step that changes what it
    shows (the job taken, an assessment stored, a reassessment queued and stored, a failure)
    changes it and its ETag at once; an unchanged report is 304 for its ETag; CSV too."""
    vid = _vid()
    accepted = fleet.upload_pass(_station(), [(vid, "passenger")], now() - DAY)
    url = accepted["url"]
    etags: list[str] = []

    def step(expect_status: str) -> dict[str, Any]:
        answer = _report(fleet, url)
        assert answer.status == 200, answer.body
        etag = answer.headers["etag"]
        assert etag.startswith('"') and etag not in etags, (etag, etags)
        assert "Accept" in answer.headers["vary"]
        for earlier in etags:  # an old ETag gets the new report
            assert _report(fleet, url, earlier).body == answer.body
        again = _report(fleet, url, etag)
        assert again.status == 304 and again.body == b"" and again.headers["etag"] == etag
        assert _report(fleet, url, f'W/{etag}, "other"').status == 304
        assert _report(fleet, url).body == answer.body  # served again, unchanged
        etags.append(etag)
        report = answer.json()
        assert report["status"] == expect_status, report
        return report  # type: ignore[no-any-return]

    queued = step("queued")
    assert queued["job"]["status"] == "queued" and queued["summary"]["wheels"] == 0
    claim = take(fleet.sessions, accepted["job_id"])
    assert step("queued")["job"]["status"] == "running"  # the test's take() leaves the pass
    rows = [
        wheel(1, s, "watch", 0.42, vehicle_id=vid) | {"library_version": "lib-1"}
        for s in ("left", "right")
    ]
    assert jobs.complete(fleet.sessions, claim, rows, 0.01)
    first = step("processed")
    assert [w["height_mm"] for w in _wheels_of(first)] == [0.42, 0.42]
    assert first["summary"]["library_version"] == "lib-1"
    table = parse_csv(_report(fleet, url, csv=True))
    assert [line["library_version"] for line in table] == ["lib-1", "lib-1"]
    csv_etag = _report(fleet, url, csv=True).headers["etag"]
    assert csv_etag not in etags
    assert _report(fleet, url, csv_etag, csv=True).status == 304
    assert _report(fleet, url, csv_etag).status == 200  # the JSON is another representation

    job = fleet.post(f"{url}/reassess", role="admin").json()
    queued_again = step("processed")
    assert queued_again["job"]["kind"] == "reassess" and queued_again["job"]["status"] == "queued"
    assert [w["height_mm"] for w in _wheels_of(queued_again)] == [0.42, 0.42]
    rows = [
        wheel(1, s, "exceeds", 0.61, vehicle_id=vid) | {"library_version": "lib-2"}
        for s in ("left", "right")
    ]
    assert fleet.store(job["id"], rows)
    second = step("processed")
    assert [w["height_mm"] for w in _wheels_of(second)] == [0.61, 0.61]
    assert second["summary"]["worst_level"] == "exceeds"
    assert second["job"]["status"] == "succeeded"
    table = parse_csv(_report(fleet, url, csv=True))
    assert [line["library_version"] for line in table] == ["lib-2", "lib-2"]
    assert _report(fleet, url, csv_etag, csv=True).status == 200
    history = fleet.get(f"{url}?history=true").json()["assessments"]
    assert [(h["current"], h["library_version"]) for h in history] == [
        (True, "lib-2"),
        (False, "lib-1"),
    ]

    job = fleet.post(f"{url}/reassess", role="admin").json()
    step("processed")
    assert jobs.fail(fleet.sessions, take(fleet.sessions, job["id"]), "assessor_error", "boom")
    failed = step("failed")
    assert failed["job"]["error_code"] == "assessor_error"
    assert [w["height_mm"] for w in _wheels_of(failed)] == [0.61, 0.61]  # the newest success
    missing = fleet.get("/api/v1/passes/987654321", headers={"If-None-Match": "*"})
    assert missing.status == 404 and missing.code == "not_found"


def _metrics(fleet: Fleet) -> dict[tuple[str, tuple[tuple[str, str], ...]], float]:
    answer = fleet.get("/metrics")
    assert answer.status == 200, answer.body
    assert answer.headers["content-type"].startswith("text/plain")
    values = {}
    for family in text_string_to_metric_families(answer.body.decode()):
        for sample in family.samples:
            values[(sample.name, tuple(sorted(sample.labels.items())))] = sample.value
    return values


def test_metrics_count_an_upload_and_a_rejection(fleet: Fleet) -> None:
    before = _metrics(fleet)
    accepted = ("scalewatch_passes_ingested_total", (("result", "accepted"),))
    rejected = ("scalewatch_passes_rejected_total", (("reason", "not_mcap"),))
    assert (
        fleet.server.upload(station_mcap(_station(), seed=800), fleet.keys["ingest"]).status == 202
    )
    assert fleet.server.upload(b"not a recording", fleet.keys["ingest"]).status == 422
    after = _metrics(fleet)
    assert after[accepted] == before.get(accepted, 0) + 1
    assert after[rejected] == before.get(rejected, 0) + 1
    assert after[("scalewatch_queue_depth", (("status", "queued"),))] >= 1
    assert ("scalewatch_job_processing_seconds_count", ()) in after
    assert ("scalewatch_alarms", (("level", "exceeds"), ("state", "open"))) in after
    assert ("scalewatch_webhook_failed_attempts_total", ()) in after
    assert fleet.server.get("/metrics").status == 401
    # leave nothing queued for the tests after this one
    from service.pipeline import jobs as job_queue
    from tests.fleet_helpers import take

    job_queue.complete(fleet.sessions, take(fleet.sessions, _queued(fleet)), [], 0.2)


def _queued(fleet: Fleet) -> int:
    from sqlalchemy import select

    from service.store.models import Job

    with fleet.sessions() as session:
        found = session.scalar(select(Job.id).where(Job.status == "queued").order_by(Job.id))
    assert found is not None
    return found


def _scaled_pass(station: str) -> Pass:
    """The committed virtual-station pass with one scaled wheel (tests/data/analysis/
    faults-decreasing), its station renamed ``station``."""
    p = read_pass(ROOT / "tests" / "data" / "analysis" / "faults-decreasing.mcap")
    return dataclasses.replace(p, metadata=p.metadata.model_copy(update={"station_id": station}))


def _scaled_mcap(station: str) -> bytes:
    out = io.BytesIO()
    write_pass(_scaled_pass(station), out)
    return out.getvalue()


def test_assess_stores_nothing(fleet: Fleet) -> None:
    station = _station()
    document = pass_to_json(_scaled_pass(station)).encode()
    answer = fleet.server.request(
        "POST",
        "/api/v1/assess",
        document,
        key=fleet.keys["ingest"],
        headers={"Content-Type": "application/json"},
    )
    assert answer.status == 200 and answer.json()["station_id"] == station, answer.body
    bad = fleet.server.request(
        "POST",
        "/api/v1/assess",
        b"{nope",
        key=fleet.keys["ingest"],
        headers={"Content-Type": "application/json"},
    )
    assert bad.status == 422 and bad.code == "not_json"
    assert _total(fleet, station) == 0
    assert (
        fleet.server.request(
            "POST",
            "/api/v1/assess",
            document,
            key=fleet.keys["read"],
            headers={"Content-Type": "application/json"},
        ).status
        == 403
    )


def test_cors_rate_and_size_limits_per_key(fleet: Fleet) -> None:
    preflight = fleet.server.request(
        "OPTIONS",
        "/api/v1/passes",
        headers={
            "Origin": "https://dash.example.org",
            "Access-Control-Request-Method": "GET",
            "Access-Control-Request-Headers": "authorization",
        },
    )
    assert preflight.status == 200
    assert preflight.headers["access-control-allow-origin"] == "https://dash.example.org"
    listed = fleet.get("/api/v1/passes?limit=1", headers={"Origin": "https://dash.example.org"})
    assert listed.headers["access-control-allow-origin"] == "https://dash.example.org"
    foreign = fleet.get("/api/v1/passes?limit=1", headers={"Origin": "https://evil.example"})
    assert "access-control-allow-origin" not in foreign.headers

    def key(**limits: int) -> str:
        answer = fleet.post("/api/v1/keys", {"role": "ingest", **limits}, role="admin")
        assert answer.status == 201, answer.body
        return answer.json()["key"]  # type: ignore[no-any-return]

    slow = key(rate_limit_per_minute=3)
    codes = [fleet.server.get("/api/v1/passes/sha256/" + "0" * 64, slow).status for _ in range(5)]
    assert codes[:3] == [404, 404, 404] and codes[3:] == [429, 429]
    limited = fleet.server.get("/api/v1/passes/sha256/" + "0" * 64, slow)
    assert limited.code == "rate_limited" and int(limited.headers["retry-after"]) >= 1
    small = key(max_upload_bytes=1_000)
    data = station_mcap(_station(), seed=950)
    assert len(data) > 1_000
    answer = fleet.server.upload(data, small)
    assert answer.status == 413 and answer.code == "too_large"
    body, content_type = multipart(data)
    batch = fleet.server.request(
        "POST", "/api/v1/passes/batch", body, key=small, headers={"Content-Type": content_type}
    )
    assert batch.status == 413


INTEGRATOR_ROUTES: list[tuple[str, str, bytes | None, tuple[str, ...]]] = [
    ("POST", "/api/v1/webhooks", b'{"url": "http://127.0.0.1:9/x"}', ("admin",)),
    ("GET", "/api/v1/webhooks", None, ("admin",)),
    ("GET", "/api/v1/webhooks/987654", None, ("admin",)),
    ("DELETE", "/api/v1/webhooks/987654", None, ("admin",)),
    ("GET", "/api/v1/webhooks/987654/deliveries", None, ("admin",)),
    ("POST", "/api/v1/passes/batch", b"x", ("ingest",)),
    ("POST", "/api/v1/assess", b"{", ("ingest",)),
    ("POST", "/api/v1/passes/987654/reassess", None, ("admin",)),
    ("POST", "/api/v1/passes/reassess", b"{}", ("admin",)),
    ("GET", "/api/v1/passes/sha256/" + "0" * 64, None, ("read", "ingest")),
    ("GET", "/metrics", None, ("read",)),
]


@pytest.mark.parametrize(
    "route",
    INTEGRATOR_ROUTES,
    ids=[f"{m} {p.removeprefix('/api/v1')[:30]}" for m, p, _, _ in INTEGRATOR_ROUTES],
)
def test_roles_by_integrator_route(
    fleet: Fleet, route: tuple[str, str, bytes | None, tuple[str, ...]]
) -> None:
    method, path, body, allowed = route
    for caller in ("none", "unknown", "read", "ingest", "maintenance", "admin"):
        key = {"none": None, "unknown": "sw_not-a-key"}.get(caller, fleet.keys.get(caller))
        answer = fleet.server.request(
            method, path, body, key=key, headers={"Content-Type": "application/json"}
        )
        if caller in ("none", "unknown"):
            assert answer.status == 401, (caller, answer.body)
        elif caller in allowed or caller == "admin":
            assert answer.status not in (401, 403), (caller, answer.body)
        else:
            assert answer.status == 403 and answer.code == "forbidden", (caller, answer.body)


def test_assess_matches_assess_json(fleet: Fleet, tmp_path: Path) -> None:
    """``POST /assess`` gives the wheels of ``scalewatch assess --json`` on the same pass."""
    from tests.service_helpers import scalewatch

    station = _station()
    data = _scaled_mcap(station)
    path = tmp_path / "pass.mcap"
    path.write_bytes(data)
    answer = fleet.server.request(
        "POST",
        "/api/v1/assess",
        data,
        key=fleet.keys["ingest"],
        headers={"Content-Type": "application/vnd.mcap"},
    )
    assert answer.status == 200, answer.body
    assert answer.json()["station_id"] == station
    cli = scalewatch("assess", str(path), "--json", "--signatures", env=fleet.server.env)
    assert cli.returncode == 0, cli.stderr
    expected = json.loads(cli.stdout)
    wheels = expected["wheels"] if isinstance(expected, dict) else expected
    assert answer.json()["wheels"] == wheels
    assert [w["level"] for w in wheels].count("exceeds") == 1
    assert _total(fleet, station) == 0


def _unused() -> Iterator[None]:  # pragma: no cover
    yield None
