"""Hostile identifiers, texts and integers: each a clear 4xx in the Error schema, nothing stored.

A real ``scalewatch serve`` on SQLite and on PostgreSQL (where, before, a station id over 100
characters, a train id over 200, a NUL in any text, an id past 2³¹ or an offset past 2⁶³ was a
server error). Every refusal is ``{"detail": {"code", "message"}}``; the message names the
field. Also: no API key in a URL (refused, and redacted from the access log), no server path in
``/library``, ``next`` links that do not trust the Host header.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from urllib.parse import quote

import pytest

from detector.recording import Pass, Vehicle, pass_to_json
from service.store.models import (
    INTEGER_MAX,
    NAME_LENGTH,
    STATION_ID_LENGTH,
    TRAIN_ID_LENGTH,
    VEHICLE_ID_LENGTH,
)
from tests.service_helpers import (
    Response,
    Server,
    database_for,
    multipart,
    scalewatch,
    station_mcap,
    station_pass,
    unique_station,
)
from tests.test_recording import mcap_bytes

JSON = {"Content-Type": "application/json"}


@dataclass
class Service:
    server: Server
    key: str
    """An admin key (every route)."""
    kind: str

    def call(
        self, method: str, path: str, body: Any = None, headers: dict[str, str] | None = None
    ) -> Response:
        data = None if body is None else json.dumps(body).encode()
        sent = {**(JSON if body is not None else {}), **(headers or {})}
        return self.server.request(method, path, data, key=self.key, headers=sent)

    def count(self, path: str) -> int:
        answer = self.call("GET", path)
        assert answer.status == 200, answer.body
        body = answer.json()
        return len(body) if isinstance(body, list) else int(body["total"])

    def stored(self) -> tuple[int, list[Path]]:
        raw = self.server.data_dir / "raw"
        files = sorted(p for p in raw.rglob("*") if p.is_file()) if raw.exists() else []
        return self.count("/api/v1/passes"), files


@pytest.fixture(scope="module", params=["sqlite", "postgresql"])
def service(
    request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[Service]:
    root = tmp_path_factory.mktemp(f"inputs-{request.param}")
    data_dir = root / "data"
    url = database_for(request, data_dir)
    server = Server(data_dir, url, settings={"embedded_worker": False})
    try:
        server.start(timeout=300)
        created = scalewatch("keys", "create", "--role", "admin", env=server.env)
        assert created.returncode == 0, created.stderr
        yield Service(server, created.stdout.strip(), request.param)
    finally:
        server.stop()


def refused(answer: Response, status: int, code: str, names: str | None = None) -> None:
    """``answer`` is ``status`` with the error ``code``, in the Error schema, its message
    naming ``names``."""
    assert answer.status == status, (answer.status, answer.body)
    body = answer.json()
    assert set(body) == {"detail"} and set(body["detail"]) == {"code", "message"}, body
    assert body["detail"]["code"] == code, body
    assert isinstance(body["detail"]["message"], str) and body["detail"]["message"], body
    if names is not None:
        assert names in body["detail"]["message"], body


# --- body fields --------------------------------------------------------------------------

LONG_NAME = "k" * (NAME_LENGTH + 1)
NOTE_NUL = {"note": "fitted\x00"}
BODIES: dict[str, tuple[str, str, dict[str, Any], str]] = {
    "key_name_too_long": ("POST", "/api/v1/keys", {"role": "read", "name": LONG_NAME}, "name"),
    "key_name_nul": ("POST", "/api/v1/keys", {"role": "read", "name": "a\x00b"}, "name"),
    "key_name_bell": ("POST", "/api/v1/keys", {"role": "read", "name": "a\x07"}, "name"),
    "key_name_c1": ("POST", "/api/v1/keys", {"role": "read", "name": "a\x85b"}, "name"),
    "key_name_newline": ("POST", "/api/v1/keys", {"role": "read", "name": "a\nb"}, "name"),
    "key_rate_past_int32": (
        "POST",
        "/api/v1/keys",
        {"role": "read", "rate_limit_per_minute": 2**31},
        "rate_limit_per_minute",
    ),
    "key_cap_past_int64": (
        "POST",
        "/api/v1/keys",
        {"role": "read", "max_upload_bytes": 2**63},
        "max_upload_bytes",
    ),
    "reassess_station_too_long": (
        "POST",
        "/api/v1/passes/reassess",
        {"station": "s" * (STATION_ID_LENGTH + 1)},
        "station",
    ),
    "reassess_station_nul": ("POST", "/api/v1/passes/reassess", {"station": "\x00"}, "station"),
    "reassess_since_out_of_utc": (
        "POST",
        "/api/v1/passes/reassess",
        {"since": "0001-01-01T00:00:00+01:00"},
        "since",
    ),
    "reassess_since_a_number": ("POST", "/api/v1/passes/reassess", {"since": 1e30}, "since"),
    "webhook_description_nul": (
        "POST",
        "/api/v1/webhooks",
        {"url": "https://hooks.example.org/x", "description": "depot\x00"},
        "description",
    ),
    "webhook_secret_control": (
        "POST",
        "/api/v1/webhooks",
        {"url": "https://hooks.example.org/x", "secret": "0123456789abcdef\x1b[0m"},
        "secret",
    ),
    "webhook_url_too_long": (
        "POST",
        "/api/v1/webhooks",
        {"url": "https://hooks.example.org/" + "a" * 2000},
        "url",
    ),
    "event_note_nul": ("POST", "/api/v1/vehicles/V-1/events", NOTE_NUL, "note"),
    "event_note_too_long": (
        "POST",
        "/api/v1/vehicles/V-1/events",
        {"kind": "replaced", "axle": 1, "note": "n" * 2001},
        "note",
    ),
    "event_at_out_of_utc": (
        "POST",
        "/api/v1/vehicles/V-1/events",
        {"kind": "replaced", "axle": 1, "at": "9999-12-31T23:59:59-01:00"},
        "at",
    ),
    "acknowledge_note_nul": ("POST", "/api/v1/alarms/1/acknowledge", NOTE_NUL, "note"),
    "close_note_control": (
        "POST",
        "/api/v1/alarms/1/close",
        {"reason": "other", "note": "\x0c"},
        "note",
    ),
}


@pytest.mark.parametrize("case", list(BODIES), ids=list(BODIES))
def test_hostile_body_field_is_422_and_nothing_is_stored(service: Service, case: str) -> None:
    method, path, body, field = BODIES[case]
    before = (service.count("/api/v1/keys"), service.count("/api/v1/webhooks"))
    refused(service.call(method, path, body), 422, "invalid_request", field)
    assert (service.count("/api/v1/keys"), service.count("/api/v1/webhooks")) == before


def test_a_name_of_the_columns_length_is_stored(service: Service) -> None:
    answer = service.call("POST", "/api/v1/keys", {"role": "read", "name": "x" * NAME_LENGTH})
    assert (answer.status, answer.json()["name"]) == (201, "x" * NAME_LENGTH), answer.body


def test_a_note_may_hold_tabs_and_line_breaks(service: Service) -> None:
    # free text passes validation with tab, LF and CR (an identifier does not): the alarm is
    # then looked up, and there is none
    answer = service.call(
        "POST", f"/api/v1/alarms/{INTEGER_MAX}/acknowledge", {"note": "a\tb\r\nc"}
    )
    refused(answer, 404, "not_found")


def test_a_body_that_is_not_json_is_422_in_the_error_schema(service: Service) -> None:
    answer = service.server.request(
        "POST", "/api/v1/keys", b"{not json", key=service.key, headers=JSON
    )
    refused(answer, 422, "invalid_request", "JSON")


# --- query and path parameters ------------------------------------------------------------

LONG_STATION = "s" * (STATION_ID_LENGTH + 1)
QUERIES = {
    "passes_station_too_long": ("/api/v1/passes?station=" + LONG_STATION, "station"),
    "passes_station_nul": ("/api/v1/passes?station=LT%00X", "station"),
    "passes_station_escape": ("/api/v1/passes?station=%1b%5b2J", "station"),
    "passes_station_del": ("/api/v1/passes?station=%7f", "station"),
    "passes_sha256_nul": ("/api/v1/passes?sha256=" + "0" * 63 + "%00", "sha256"),
    "passes_since_out_of_utc": ("/api/v1/passes?since=0001-01-01T00:00:00%2B01:00", "since"),
    "passes_until_a_number": ("/api/v1/passes?until=0.5", "until"),
    "alarms_station_nul": ("/api/v1/alarms?station=%00", "station"),
    "alarms_vehicle_too_long": ("/api/v1/alarms?vehicle=" + "v" * 101, "vehicle"),
    "alarms_vehicle_nul": ("/api/v1/alarms?vehicle=%00", "vehicle"),
    "accuracy_station_nul": ("/api/v1/accuracy?station=%00", "station"),
    "vehicle_path_nul": ("/api/v1/vehicles/V%00X", "vehicle_id"),
    "vehicle_path_too_long": ("/api/v1/vehicles/" + "v" * (VEHICLE_ID_LENGTH + 1), "vehicle_id"),
    "vehicle_events_path_nul": ("/api/v1/vehicles/%00/events", "vehicle_id"),
    "sha256_path_nul": ("/api/v1/passes/sha256/" + "0" * 63 + "%00", "sha256"),
}


@pytest.mark.parametrize("case", list(QUERIES), ids=list(QUERIES))
def test_hostile_query_or_path_text_is_422(service: Service, case: str) -> None:
    path, field = QUERIES[case]
    refused(service.call("GET", path), 422, "invalid_request", field)


ID_ROUTES = [
    ("GET", "/api/v1/passes/{}", None),
    ("GET", "/api/v1/passes/{}/raw", None),
    ("POST", "/api/v1/passes/{}/reassess", None),
    ("GET", "/api/v1/jobs/{}", None),
    ("POST", "/api/v1/jobs/{}/retry", None),
    ("DELETE", "/api/v1/keys/{}", None),
    ("GET", "/api/v1/wheels/{}", None),
    ("GET", "/api/v1/wheels/{}/history", None),
    ("GET", "/api/v1/wheels/{}/assessment", None),
    ("GET", "/api/v1/alarms/{}", None),
    ("POST", "/api/v1/alarms/{}/acknowledge", {"note": "seen"}),
    ("POST", "/api/v1/alarms/{}/close", {"reason": "other"}),
    ("GET", "/api/v1/webhooks/{}", None),
    ("DELETE", "/api/v1/webhooks/{}", None),
    ("GET", "/api/v1/webhooks/{}/deliveries", None),
]
HUGE = {"2^31": 2**31, "2^63": 2**63, "10^30": 10**30, "zero": 0, "negative": -1}


@pytest.mark.parametrize("value", list(HUGE.values()), ids=list(HUGE))
@pytest.mark.parametrize(
    ("method", "template", "body"), ID_ROUTES, ids=[f"{m} {t}" for m, t, _ in ID_ROUTES]
)
def test_an_id_out_of_range_is_422_on_every_id_route(
    service: Service, method: str, template: str, body: Any, value: int
) -> None:
    answer = service.call(method, template.format(value), body)
    refused(answer, 422, "invalid_request", "(path)")


@pytest.mark.parametrize(
    ("method", "template", "body"), ID_ROUTES, ids=[f"{m} {t}" for m, t, _ in ID_ROUTES]
)
def test_the_largest_id_is_a_plain_404(
    service: Service, method: str, template: str, body: Any
) -> None:
    refused(service.call(method, template.format(INTEGER_MAX), body), 404, "not_found")


@pytest.mark.parametrize("value", [2**31, 2**63, 10**30, -1], ids=["2^31", "2^63", "10^30", "-1"])
@pytest.mark.parametrize("route", ["/api/v1/passes", "/api/v1/alarms"])
def test_an_offset_out_of_range_is_422(service: Service, route: str, value: int) -> None:
    refused(service.call("GET", f"{route}?offset={value}"), 422, "invalid_request", "offset")


# --- identifiers inside an uploaded recording ---------------------------------------------


def _pass_with(**metadata: Any) -> Pass:
    p = station_pass(unique_station("HOSTILE"), seed=31)
    return Pass(
        samples=p.samples,
        sensors=p.sensors,
        sample_rate_hz=p.sample_rate_hz,
        start_time_ns=p.start_time_ns,
        metadata=p.metadata.model_copy(update=metadata),
        layout=p.layout,
        truth=p.truth,
        detector=p.detector,
    )


RECORDED = {
    "station_id_too_long": ({"station_id": "S" * (STATION_ID_LENGTH + 1)}, "station_id"),
    "station_id_nul": ({"station_id": "LT\x00017"}, "station_id"),
    "station_id_newline": ({"station_id": "LT-017\n"}, "station_id"),
    "train_id_too_long": ({"train_id": "T" * (TRAIN_ID_LENGTH + 1)}, "train_id"),
    "train_id_control": ({"train_id": "IC\x1b123"}, "train_id"),
    "vehicle_id_too_long": (
        {"consist": (Vehicle(vehicle_id="V" * (VEHICLE_ID_LENGTH + 1)),)},
        "consist[0].vehicle_id",
    ),
    "vehicle_id_nul": (
        {"consist": (Vehicle(vehicle_id="5052\x00"), Vehicle(vehicle_id="ok"))},
        "consist[0].vehicle_id",
    ),
}
FORMS = ["mcap", "json", "multipart", "batch"]


def _upload(service: Service, p: Pass, form: str) -> tuple[int, str, str]:
    """The status, code and message of one upload of ``p`` as ``form``."""
    if form == "json":
        data, content_type, path = pass_to_json(p).encode(), "application/json", "/api/v1/passes"
    elif form == "mcap":
        data, content_type, path = mcap_bytes(p), "application/vnd.mcap", "/api/v1/passes"
    else:
        data, content_type = multipart(mcap_bytes(p))
        path = "/api/v1/passes" if form == "multipart" else "/api/v1/passes/batch"
    answer = service.server.request(
        "POST", path, data, key=service.key, headers={"Content-Type": content_type}
    )
    if form == "batch":
        assert answer.status == 200, answer.body
        (result,) = [r for r in answer.json()["results"] if r["name"] == "pass.mcap"]
        return result["status"], result["code"], result["message"]
    detail = answer.json()["detail"]
    assert set(detail) == {"code", "message"}, detail
    return answer.status, detail["code"], detail["message"]


@pytest.mark.parametrize("form", FORMS)
@pytest.mark.parametrize("case", list(RECORDED), ids=list(RECORDED))
def test_a_hostile_id_inside_a_recording_is_422_and_nothing_is_stored(
    service: Service, case: str, form: str
) -> None:
    metadata, field = RECORDED[case]
    before = service.stored()
    status, code, message = _upload(service, _pass_with(**metadata), form)
    assert (status, code) == (422, "invalid_record"), message
    assert field in message, message
    assert service.stored() == before


def test_assess_refuses_a_hostile_id_inside_a_recording(service: Service) -> None:
    p = _pass_with(station_id="S" * (STATION_ID_LENGTH + 1))
    answer = service.server.request(
        "POST",
        "/api/v1/assess",
        mcap_bytes(p),
        key=service.key,
        headers={"Content-Type": "application/vnd.mcap"},
    )
    refused(answer, 422, "invalid_record", "station_id")


def test_ids_of_the_columns_length_are_stored(service: Service) -> None:
    station = "S" * (STATION_ID_LENGTH - 8) + unique_station("")[1:]
    assert len(station) == STATION_ID_LENGTH
    p = _pass_with(
        station_id=station,
        train_id="T" * TRAIN_ID_LENGTH,
        consist=(Vehicle(vehicle_id="V" * VEHICLE_ID_LENGTH),),
    )
    answer = service.server.request(
        "POST",
        "/api/v1/passes",
        mcap_bytes(p),
        key=service.key,
        headers={"Content-Type": "application/vnd.mcap"},
    )
    assert answer.status == 202, answer.body
    found = service.call("GET", f"/api/v1/passes?station={station}").json()["items"]
    assert [(i["station_id"], i["train_id"]) for i in found] == [(station, "T" * TRAIN_ID_LENGTH)]


# --- errors, links, keys in URLs, paths -----------------------------------------------------


@pytest.mark.parametrize(
    ("method", "path", "status", "code"),
    [
        ("GET", "/api/v1/no-such-route", 404, "not_found"),
        ("PUT", "/api/v1/keys", 405, "method_not_allowed"),
        ("GET", "/api/v1/passes/batch", 405, "method_not_allowed"),
        ("GET", "/api/v1/passes/not-a-number", 404, "not_found"),
    ],
)
def test_starlette_errors_are_in_the_error_schema(
    service: Service, method: str, path: str, status: int, code: str
) -> None:
    refused(service.call(method, path), status, code)


def test_405_lists_the_methods_of_the_path(service: Service) -> None:
    answer = service.call("PUT", "/api/v1/keys")
    assert answer.headers["allow"] == "GET, HEAD, POST"


def test_openapi_documents_every_4xx_with_the_error_schema(service: Service) -> None:
    spec = service.server.get("/openapi.json").json()
    assert "HTTPValidationError" not in spec["components"]["schemas"]
    for path, item in spec["paths"].items():
        for method, operation in item.items():
            responses = operation["responses"]
            assert "4XX" in responses, (method, path)
            for status, answer in responses.items():
                if status.startswith("4") and "content" in answer:
                    schema = answer["content"]["application/json"]["schema"]
                    assert schema == {"$ref": "#/components/schemas/ErrorBody"}, (path, status)


def test_an_api_key_in_the_url_is_refused_and_never_logged(service: Service) -> None:
    answer = service.server.get(f"/api/v1/passes?api_key={quote(service.key)}")
    refused(answer, 400, "key_in_url", "Authorization")
    with_header = service.call("GET", f"/api/v1/passes?limit=1&token={quote(service.key)}")
    refused(with_header, 400, "key_in_url")
    assert service.key not in service.server.log_text()
    assert "api_key=[redacted]" in service.server.log_text()


def test_library_shows_no_server_path(service: Service) -> None:
    answer = service.call("GET", "/api/v1/library")
    assert answer.status == 200, answer.body
    text = answer.body.decode()
    assert "path" not in answer.json()
    assert str(Path(service.server.env["SCALEWATCH_LIBRARY"]).parent) not in text
    assert answer.json()["name"] and len(answer.json()["arrays_sha256"]) == 64


def test_next_link_is_relative_and_ignores_the_host_header(service: Service) -> None:
    station = unique_station("NEXT")
    for seed in (41, 42):
        upload = service.server.upload(station_mcap(station, seed=seed), service.key)
        assert upload.status == 202, upload.body
    answer = service.call(
        "GET", f"/api/v1/passes?station={station}&limit=1", headers={"Host": "evil.example"}
    )
    assert answer.status == 200, answer.body
    assert answer.json()["next"] == f"/api/v1/passes?station={station}&offset=1&limit=1"


def test_next_link_starts_with_the_public_url(tmp_path: Path) -> None:
    server = Server(
        tmp_path / "data",
        "",
        settings={"embedded_worker": False, "public_url": "https://sw.example.org/base/"},
    )
    try:
        server.start(timeout=300)
        key = scalewatch("keys", "create", "--role", "admin", env=server.env).stdout.strip()
        for seed in (43, 44):
            assert server.upload(station_mcap("PUB", seed=seed), key).status == 202
        answer = server.get("/api/v1/passes?limit=1", key, headers={"Host": "evil.example"})
        assert answer.json()["next"] == "https://sw.example.org/base/api/v1/passes?offset=1&limit=1"
    finally:
        server.stop()
