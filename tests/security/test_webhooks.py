"""Webhook targets (issue 21, SSRF): only where the operator allows, checked at registration and
at every delivery, the connection pinned to the checked address, redirects never followed.

Registration runs against a real ``scalewatch serve`` on SQLite and PostgreSQL. Deliveries are sent
by the worker's own sender (:meth:`service.pipeline.worker.Worker.deliver_once`, on the server's
database, in this process; tests/test_service_integrators.py sends through a ``scalewatch worker``
process, its allow-list from the environment) to receivers on the loopback. They listen on 127.0.0.2
and 127.0.0.3 (the loopback is 127.0.0.0/8), which the server's allow-list names, so that 127.0.0.1
(and every other target of the issue) stays refused on the same server. The transport's pinning and
a name whose DNS answer changes are shown with
:class:`service.integrations.webhook_targets.TargetPolicy`'s resolver parameter.
"""

from __future__ import annotations

import socket
import ssl
import threading
import uuid
from collections.abc import Callable, Iterator
from datetime import timedelta
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any

import httpx
import pytest

from service.integrations.webhook_targets import PinnedTransport, TargetPolicy, TargetRefused
from service.pipeline.worker import Worker
from service.settings import Settings
from tests.fleet_helpers import Fleet, now, start_fleet, wheel
from tests.service_helpers import wait_for

RECEIVERS = ("127.0.0.2", "127.0.0.3")
CERT = Path(__file__).parents[1] / "data" / "webhooks" / "hooks-test"
"""A self-signed certificate for ``hooks.test`` (tests/data/webhooks/README.md)."""
"""Where the tests' receivers listen: on the servers' allow-list (127.0.0.1 is not)."""

REFUSED = [
    ("http://169.254.169.254/latest/meta-data/", "address_not_allowed"),
    ("http://10.0.0.1/hook", "address_not_allowed"),
    ("http://192.168.1.1/hook", "address_not_allowed"),
    ("http://172.16.0.1/hook", "address_not_allowed"),
    ("http://[::1]/hook", "address_not_allowed"),
    ("http://[fd00::1]/hook", "address_not_allowed"),
    ("http://[fe80::1]/hook", "address_not_allowed"),
    ("http://0.0.0.0/hook", "address_not_allowed"),
    ("http://localhost:22/", "host_not_allowed"),
    ("http://127.0.0.1:6379/", "address_not_allowed"),
    ("http://2852039166/latest/meta-data/", "address_not_allowed"),
    ("http://0x7f000001/hook", "address_not_allowed"),
    ("http://[::ffff:169.254.169.254]/latest/meta-data/", "address_not_allowed"),
    ("http://metadata.google.internal/computeMetadata/v1/", "host_not_allowed"),
    ("https://user:pass@hooks.example.org/hook", "credentials_in_url"),
]
"""Every target of the issue, with the reason the service gives."""


def _server(
    kind: str,
    request: pytest.FixtureRequest,
    tmp_path_factory: pytest.TempPathFactory,
    **settings: object,
) -> Fleet:
    root = tmp_path_factory.mktemp(f"webhooks-{kind}")
    url = "" if kind == "sqlite" else request.getfixturevalue("postgres_database")()
    return start_fleet(kind, root, url, **settings)


@pytest.fixture(scope="module", params=["sqlite", "postgresql"])
def guarded(
    request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[Fleet]:
    """A server whose operator allows http and the tests' two receivers, nothing else."""
    fleet = _server(
        request.param,
        request,
        tmp_path_factory,
        webhook_allow_http=True,
        webhook_allow=",".join(RECEIVERS),
        webhook_max_attempts=2,
        webhook_retry_base_s=0.2,
    )
    yield fleet
    fleet.server.stop()
    fleet.sessions.kw["bind"].dispose()


@pytest.fixture(scope="module")
def strict(
    request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[Fleet]:
    """A server with the defaults: https to public addresses only (on SQLite: its rules
    touch no database, and ``guarded`` runs every refusal on both)."""
    fleet = _server("sqlite", request, tmp_path_factory, webhook_allow_http=False, webhook_allow="")
    yield fleet
    fleet.server.stop()
    fleet.sessions.kw["bind"].dispose()


class Receiver:
    """An HTTP receiver on ``host``: answers ``code`` (with ``location``) and keeps what it got."""

    def __init__(
        self,
        host: str,
        code: int = 200,
        location: str | None = None,
        tls: ssl.SSLContext | None = None,
    ) -> None:
        self.got: list[tuple[str, dict[str, str], bytes]] = []
        outer = self

        class Handler(BaseHTTPRequestHandler):
            def do_POST(self) -> None:
                body = self.rfile.read(int(self.headers.get("Content-Length", "0")))
                headers = {k.lower(): v for k, v in self.headers.items()}
                outer.got.append((self.path, headers, body))
                self.send_response(code)
                if location is not None:
                    self.send_header("Location", location)
                self.send_header("Content-Length", "0")
                self.end_headers()

            do_GET = do_POST

            def log_message(self, *args: Any) -> None:
                pass

        self.httpd = ThreadingHTTPServer((host, 0), Handler)
        if tls is not None:
            self.httpd.socket = tls.wrap_socket(self.httpd.socket, server_side=True)
        scheme = "https" if tls is not None else "http"
        self.url = f"{scheme}://{host}:{self.httpd.server_address[1]}/hook"
        threading.Thread(target=self.httpd.serve_forever, daemon=True).start()

    def close(self) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()


def _deliver(fleet: Fleet, hook_id: int, **settings: Any) -> dict[str, Any]:
    """Send the due deliveries with the worker's own code (:meth:`Worker.deliver_once`, the
    loop of ``scalewatch worker``'s sender thread) under the server's settings, ``settings``
    changed, until the one delivery of ``hook_id`` is delivered or failed; that delivery."""
    env = fleet.server.env
    config = Settings.model_validate(
        {
            "data_dir": Path(env["SCALEWATCH_DATA_DIR"]),
            "database_url": env["SCALEWATCH_DATABASE_URL"],
            "webhook_allow_http": True,
            "webhook_allow": ",".join(RECEIVERS),
            "webhook_max_attempts": 2,
            "webhook_retry_base_s": 0.2,
            "webhook_timeout_s": 2,
        }
        | settings
    )
    sender = Worker(config, name="security-test")
    try:

        def settled() -> list[dict[str, Any]] | None:
            sender.deliver_once()
            found = _deliveries(fleet, hook_id)
            return found if found and all(d["status"] != "pending" for d in found) else None

        (delivery,) = wait_for(settled, timeout=30, step=0.1)
    finally:
        sender.close()
    return delivery


def _register(fleet: Fleet, url: str) -> Any:
    return fleet.post("/api/v1/webhooks", {"url": url, "description": "security"}, role="admin")


def _registered(fleet: Fleet, url: str) -> int:
    """The id of a webhook to ``url``, registered (201)."""
    created = _register(fleet, url)
    assert created.status == 201, created.body
    return int(created.json()["id"])


def _hooks(fleet: Fleet) -> list[dict[str, Any]]:
    answer = fleet.get("/api/v1/webhooks", role="admin")
    assert answer.status == 200, answer.body
    return answer.json()


def _deliveries(fleet: Fleet, hook_id: int) -> list[dict[str, Any]]:
    answer = fleet.get(f"/api/v1/webhooks/{hook_id}/deliveries", role="admin")
    assert answer.status == 200, answer.body
    return answer.json()


def _alarm(fleet: Fleet) -> None:
    """A new ``exceeds`` alarm: one delivery for every active webhook."""
    vid, station = f"UIC-{uuid.uuid4().hex[:10]}", f"W-{uuid.uuid4().hex[:8]}"
    fleet.record(
        station, [(vid, "freight")], now() - timedelta(hours=1), [wheel(1, "left", "exceeds", 1.4)]
    )


def _delete(fleet: Fleet, hook_id: int) -> None:
    answer = fleet.server.request("DELETE", f"/api/v1/webhooks/{hook_id}", key=fleet.keys["admin"])
    assert answer.status == 204


@pytest.mark.parametrize(
    ("url", "code"), REFUSED, ids=[url.split("//", 1)[1][:40] for url, _ in REFUSED]
)
def test_a_forbidden_target_is_refused_at_registration(guarded: Fleet, url: str, code: str) -> None:
    before = _hooks(guarded)
    answer = _register(guarded, url)
    assert (answer.status, answer.code) == (422, code), answer.body
    assert answer.json()["detail"]["message"].startswith("url: ")
    assert _hooks(guarded) == before


def test_registration_sends_nothing_to_a_refused_target(guarded: Fleet) -> None:
    """A listener on 127.0.0.1 (not allow-listed): registering it opens no connection."""
    with socket.socket() as listener:
        listener.bind(("127.0.0.1", 0))
        listener.listen(8)
        listener.setblocking(False)
        port = listener.getsockname()[1]
        answer = _register(guarded, f"http://127.0.0.1:{port}/hook")
        assert answer.code == "address_not_allowed", answer.body
        with pytest.raises(BlockingIOError):
            listener.accept()


def test_http_is_refused_unless_the_operator_allows_it(strict: Fleet) -> None:
    answer = _register(strict, "http://93.184.215.14/hook")
    assert (answer.status, answer.code) == (422, "scheme_not_allowed"), answer.body
    assert "SCALEWATCH_WEBHOOK_ALLOW_HTTP" in answer.json()["detail"]["message"]


def test_a_public_https_target_is_registered_without_being_called(strict: Fleet) -> None:
    answer = _register(strict, "https://93.184.215.14/hook")
    assert answer.status == 201, answer.body
    _delete(strict, answer.json()["id"])


def test_an_allow_listed_loopback_receiver_is_refused_by_the_strict_default(
    strict: Fleet,
) -> None:
    """The allow-list is the operator's: without it, 127.0.0.2 is the loopback like any other."""
    answer = _register(strict, "https://127.0.0.2/hook")
    assert (answer.status, answer.code) == (422, "address_not_allowed"), answer.body


def test_a_deleted_webhook_gets_none_of_its_pending_deliveries(guarded: Fleet) -> None:
    receiver = Receiver(RECEIVERS[0])
    try:
        hook = _registered(guarded, receiver.url)
        _alarm(guarded)  # queued for it, not yet sent
        _delete(guarded, hook)
        delivery = _deliver(guarded, hook)
        assert delivery["status"] == "failed" and delivery["attempts"] == 0
        assert "deleted" in delivery["last_error"]
        assert receiver.got == []
    finally:
        receiver.close()


def test_a_redirect_is_not_followed(guarded: Fleet) -> None:
    second = Receiver(RECEIVERS[1])
    first = Receiver(RECEIVERS[0], 302, location=second.url)
    try:
        hook = _registered(guarded, first.url)
        _alarm(guarded)
        delivery = _deliver(guarded, hook)
        assert delivery["status"] == "failed" and delivery["attempts"] == 2
        assert [a["status_code"] for a in delivery["attempt_log"]] == [302, 302]
        assert "redirects are not followed" in delivery["last_error"]
        assert len(first.got) == 2
        assert second.got == []
        _delete(guarded, hook)
    finally:
        first.close()
        second.close()


def test_a_target_refused_at_delivery_time_is_not_sent(guarded: Fleet) -> None:
    """Registered while allowed; the operator then takes it off the allow-list: the next
    delivery is not sent, and fails at once with the reason."""
    receiver = Receiver(RECEIVERS[0])
    try:
        hook = _registered(guarded, receiver.url)
        _alarm(guarded)
        delivery = _deliver(guarded, hook, webhook_allow=RECEIVERS[1])
        assert (delivery["status"], delivery["attempts"]) == ("failed", 1)
        assert delivery["last_error"].startswith("address_not_allowed: 127.0.0.2 ")
        assert delivery["attempt_log"][0]["status_code"] is None
        assert receiver.got == []
        _delete(guarded, hook)
    finally:
        receiver.close()


def test_an_allowed_target_gets_its_delivery(guarded: Fleet) -> None:
    receiver = Receiver(RECEIVERS[0])
    try:
        hook = _registered(guarded, receiver.url)
        _alarm(guarded)
        delivery = _deliver(guarded, hook)
        assert delivery["status"] == "delivered", delivery
        assert [path for path, _, _ in receiver.got] == ["/hook"]
        _delete(guarded, hook)
    finally:
        receiver.close()


# --- the validator and the transport, with a resolver of the test's own ---------------------


def _resolver(answers: dict[str, list[str]]) -> Callable[[str, int], list[str]]:
    def resolve(host: str, port: int) -> list[str]:
        if host not in answers:
            raise socket.gaierror(socket.EAI_NONAME, "Name or service not known")
        return answers[host]

    return resolve


def test_a_name_that_now_resolves_to_a_private_address_is_refused() -> None:
    policy = TargetPolicy()
    url = "https://hooks.example.org/scalewatch"
    assert policy.check_url(url, _resolver({"hooks.example.org": ["93.184.215.14"]}))
    with pytest.raises(TargetRefused) as refused:
        policy.check_url(url, _resolver({"hooks.example.org": ["10.0.0.7"]}))
    assert refused.value.code == "address_not_allowed"


def test_one_forbidden_address_among_public_ones_is_enough_to_refuse() -> None:
    answers = {"hooks.example.org": ["93.184.215.14", "2606:4700::1111", "::ffff:127.0.0.1"]}
    with pytest.raises(TargetRefused) as refused:
        TargetPolicy().check_url("https://hooks.example.org/x", _resolver(answers))
    assert "127.0.0.1" in refused.value.message


def test_a_name_that_does_not_resolve_is_refused_but_may_be_retried() -> None:
    with pytest.raises(TargetRefused) as refused:
        TargetPolicy().check_url("https://hooks.example.org/x", _resolver({}))
    assert (refused.value.code, refused.value.permanent) == ("host_unresolvable", False)


def test_an_allow_listed_network_admits_its_addresses_only() -> None:
    policy = TargetPolicy.parse("10.2.0.0/16", allow_http=True)
    resolve = _resolver({"a.corp.example": ["10.2.3.4"], "b.corp.example": ["10.3.0.1"]})
    assert policy.check_url("http://a.corp.example/x", resolve).addresses == ("10.2.3.4",)
    with pytest.raises(TargetRefused):
        policy.check_url("http://b.corp.example/x", resolve)


def test_a_bad_allow_list_entry_is_refused() -> None:
    with pytest.raises(ValueError, match="neither an address"):
        TargetPolicy.parse("10.0.0.0/8, hooks corp")


def test_the_connection_goes_to_the_checked_address() -> None:
    """``hooks.test`` is unknown to the system's resolver (``.test`` is reserved): the request
    arrives only because the transport connects to the address it checked, with the name in
    ``Host``; the name is resolved once, by the check."""
    receiver = Receiver(RECEIVERS[0])
    calls: list[str] = []

    def resolve(host: str, port: int) -> list[str]:
        calls.append(host)
        return [RECEIVERS[0]]

    port = receiver.httpd.server_address[1]
    policy = TargetPolicy.parse(RECEIVERS[0], allow_http=True)
    try:
        with httpx.Client(
            transport=PinnedTransport(policy, resolve), follow_redirects=False
        ) as client:
            answer = client.post(f"http://hooks.test:{port}/hook", content=b"{}")
        assert answer.status_code == 200
        ((path, headers, _),) = receiver.got
        assert (path, headers["host"], calls) == ("/hook", f"hooks.test:{port}", ["hooks.test"])
    finally:
        receiver.close()


def test_the_transport_sends_nothing_when_the_answer_changes_to_a_forbidden_address() -> None:
    """DNS rebinding: the name pointed at an allowed receiver, then at the loopback of the
    server (127.0.0.1, not allowed): the request is refused before any connection."""
    behind = Receiver("127.0.0.1")
    port = behind.httpd.server_address[1]
    answers = {"hooks.test": [RECEIVERS[0]]}
    policy = TargetPolicy.parse(RECEIVERS[0], allow_http=True)
    try:
        with httpx.Client(transport=PinnedTransport(policy, _resolver(answers))) as client:
            answers["hooks.test"] = ["127.0.0.1"]
            with pytest.raises(TargetRefused):
                client.post(f"http://hooks.test:{port}/hook", content=b"{}")
        assert behind.got == []
    finally:
        behind.close()


def _tls_receiver() -> Receiver:
    server = ssl.SSLContext(ssl.PROTOCOL_TLS_SERVER)
    server.load_cert_chain(CERT.with_suffix(".crt"), CERT.with_suffix(".key"))
    return Receiver(RECEIVERS[0], tls=server)


def _https_client(name: str) -> httpx.Client:
    """A client whose transport resolves ``name`` to the TLS receiver and trusts its
    certificate (for ``hooks.test`` only)."""
    policy = TargetPolicy.parse(RECEIVERS[0])
    trust = ssl.create_default_context(cafile=CERT.with_suffix(".crt"))
    transport = PinnedTransport(policy, _resolver({name: [RECEIVERS[0]]}), verify=trust)
    return httpx.Client(transport=transport, follow_redirects=False)


def test_https_to_the_checked_address_keeps_the_name_for_tls() -> None:
    """Connected to 127.0.0.2, the TLS handshake still names ``hooks.test`` (SNI), and the
    certificate is checked against that name: the request goes through."""
    receiver = _tls_receiver()
    port = receiver.httpd.server_address[1]
    try:
        with _https_client("hooks.test") as client:
            answer = client.post(f"https://hooks.test:{port}/hook", content=b"{}")
        assert answer.status_code == 200
        assert [headers["host"] for _, headers, _ in receiver.got] == [f"hooks.test:{port}"]
    finally:
        receiver.close()


def test_https_to_the_checked_address_still_checks_the_certificate() -> None:
    """Another name resolving to the same address does not pass with ``hooks.test``'s
    certificate: pinning the address does not weaken the certificate check."""
    receiver = _tls_receiver()
    port = receiver.httpd.server_address[1]
    try:
        with _https_client("other.test") as client, pytest.raises(httpx.ConnectError):
            client.post(f"https://other.test:{port}/hook", content=b"{}")
        assert receiver.got == []
    finally:
        receiver.close()
