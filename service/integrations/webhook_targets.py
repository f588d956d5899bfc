"""Where webhooks may be sent: the operator's egress policy (a guard against SSRF).

A webhook URL is a target chosen by a client, and the service POSTs to it from inside the
operator's network: without a policy it reaches the cloud's metadata service, a database on the
loopback or anything else on the private network. A target is allowed when

- its scheme is ``https`` (``http`` only where ``SCALEWATCH_WEBHOOK_ALLOW_HTTP`` is set);
- it carries no credentials (``user:password@``: a receiver authenticates the signature);
- its host is not a name kept for internal services (``metadata.google.internal``,
  ``localhost``, ``*.internal``, ``*.local``, a single-label name resolved through the local
  search domains, … see :data:`DENIED_NAMES` and :data:`DENIED_SUFFIXES`);
- and *every* address its host resolves to is a public one: not loopback, private, link-local,
  multicast, reserved, unspecified or otherwise not globally routable (the stdlib's
  :mod:`ipaddress` properties; an IPv4-mapped, 6to4 or NAT64 IPv6 address is judged by the IPv4
  address inside it). Numeric spellings (``2852039166``, ``0x7f000001``, ``0177.0.0.1``) are
  read as the address they spell, as the resolver would.

The operator lifts the name and address rules for their own receivers with
``SCALEWATCH_WEBHOOK_ALLOW`` (comma-separated host names, addresses and CIDR networks,
:meth:`TargetPolicy.parse`): a listed name is trusted wherever it resolves; an address is
allowed when it lies in a listed network. Scheme and credentials rules always hold.

The check runs at registration (``POST /webhooks``: 422 with a code naming the reason) and
again for every delivery, inside the transport that sends it (:class:`PinnedTransport`): the
host is resolved once, every address is checked, and the connection is made *to the checked
address* — the URL's host replaced by it, the ``Host`` header and, for https, the TLS server
name (SNI) and certificate check kept on the name. An answer of the DNS that changes between the
check and the connection (DNS rebinding) therefore cannot send the request elsewhere. Redirects
are never followed (:mod:`service.integrations.webhooks` sends with ``follow_redirects=False``).
"""

from __future__ import annotations

import ipaddress
import socket
import urllib.parse
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import httpx

IPAddress = ipaddress.IPv4Address | ipaddress.IPv6Address
IPNetwork = ipaddress.IPv4Network | ipaddress.IPv6Network
Resolver = Callable[[str, int], Sequence[str]]
"""``resolver(host, port)``: the addresses ``host`` resolves to (``OSError`` when none)."""

DENIED_NAMES = frozenset(
    {
        "localhost",
        "localhost.localdomain",
        "ip6-localhost",
        "ip6-loopback",
        "metadata.google.internal",
        "metadata.goog",
        "metadata",
        "instance-data",
        "instance-data.ec2.internal",
        "metadata.tencentyun.com",
        "kubernetes.default",
        "kubernetes.default.svc",
    }
)
"""Names of internal services (cloud metadata endpoints, the loopback), refused even when they
do not resolve here (so that a deployment elsewhere is not exposed)."""

DENIED_SUFFIXES = (
    ".localhost",
    ".internal",
    ".local",
    ".localdomain",
    ".home.arpa",
    ".cluster.local",
    ".svc",
)
"""Domains kept for private use (RFC 6761, RFC 6762, RFC 8375, ICANN's ``.internal``) and the
service names of Kubernetes clusters."""

NAT64 = ipaddress.IPv6Network("64:ff9b::/96")


class TargetRefused(Exception):
    """A webhook target the policy refuses: ``code`` names the reason, ``message`` explains it.

    ``permanent`` is False only for a host that does not resolve (the DNS may be down for a
    while): a delivery is retried then, and failed at once for every other reason."""

    def __init__(self, code: str, message: str, *, permanent: bool = True) -> None:
        super().__init__(f"{code}: {message}")
        self.code = code
        self.message = message
        self.permanent = permanent


def system_resolver(host: str, port: int) -> list[str]:
    """The addresses of ``host`` from the system's resolver (``getaddrinfo``), in its order."""
    infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    return list(dict.fromkeys(str(info[4][0]) for info in infos))


def address_problem(address: IPAddress) -> str | None:
    """Why ``address`` is not a public address (``"loopback"``, ``"private"``, …), or None."""
    if isinstance(address, ipaddress.IPv6Address):
        embedded = address.ipv4_mapped or address.sixtofour
        if embedded is None and address in NAT64:
            embedded = ipaddress.IPv4Address(int(address) & 0xFFFFFFFF)
        if embedded is not None:
            inner = address_problem(embedded)
            if inner is not None:
                return f"{inner} (IPv4 {embedded} inside)"
            if address.ipv4_mapped is not None:
                return None
    checks = (
        ("unspecified", address.is_unspecified),
        ("loopback", address.is_loopback),
        ("link-local", address.is_link_local),
        ("multicast", address.is_multicast),
        ("private", address.is_private),
        ("reserved", address.is_reserved),
        ("not globally routable", not address.is_global),
    )
    return next((name for name, hit in checks if hit), None)


def literal_address(host: str) -> IPAddress | None:
    """The address ``host`` spells, or None for a name: standard forms, an IPv6 zone, and the
    legacy IPv4 forms ``inet_aton`` reads (``2852039166``, ``0x7f000001``, ``127.1``)."""
    try:
        return ipaddress.ip_address(host.split("%", 1)[0])
    except ValueError:
        pass
    if all(c in "0123456789abcdefxABCDEFX." for c in host) and host[:1].isdigit():
        try:
            return ipaddress.IPv4Address(socket.inet_aton(host))
        except OSError:
            return None
    return None


@dataclass(frozen=True)
class Target:
    """A checked target: where to connect (``addresses``, every one allowed) and the name the
    request carries (``host``)."""

    scheme: str
    host: str
    port: int
    addresses: tuple[str, ...]
    is_name: bool


@dataclass(frozen=True)
class TargetPolicy:
    """The operator's policy: whether ``http`` is allowed, and the names and networks allowed
    besides the public internet."""

    allow_http: bool = False
    allow_names: frozenset[str] = frozenset()
    allow_networks: tuple[IPNetwork, ...] = field(default=())

    @classmethod
    def parse(cls, allow: str, *, allow_http: bool = False) -> TargetPolicy:
        """The policy of ``SCALEWATCH_WEBHOOK_ALLOW`` (``allow``): comma-separated entries,
        each an address (``127.0.0.1``, ``::1``), a network (``10.2.0.0/16``, ``fd00::/8``) or
        a host name (``hooks.corp.example``, exactly that name). ValueError for a bad entry."""
        names: set[str] = set()
        networks: list[IPNetwork] = []
        for raw in allow.split(","):
            entry = raw.strip().lower()
            if not entry:
                continue
            try:
                networks.append(ipaddress.ip_network(entry.strip("[]"), strict=False))
                continue
            except ValueError:
                pass
            name = entry.rstrip(".")
            labels = name.split(".")
            if not name or not all(
                0 < len(label) <= 63 and label.replace("-", "").replace("_", "").isalnum()
                for label in labels
            ):
                raise ValueError(
                    f"{raw.strip()!r} is neither an address, a network (CIDR) nor a host name"
                )
            names.add(name)
        return cls(allow_http, frozenset(names), tuple(networks))

    def allows_address(self, address: IPAddress) -> bool:
        """Whether ``address`` may be reached: public, or in an allowed network."""
        candidates: list[IPAddress] = [address]
        if isinstance(address, ipaddress.IPv6Address) and address.ipv4_mapped is not None:
            candidates.append(address.ipv4_mapped)
        for net in self.allow_networks:
            if any(a.version == net.version and a in net for a in candidates):
                return True
        return address_problem(address) is None

    def _check_address(self, host: str, address: IPAddress) -> None:
        if self.allows_address(address):
            return
        shown = host if host == str(address) else f"{host} resolves to {address}, which"
        raise TargetRefused(
            "address_not_allowed",
            f"{shown} is not a public address ({address_problem(address)}); webhooks go to "
            "public addresses only, unless the operator lists it in SCALEWATCH_WEBHOOK_ALLOW",
        )

    def check_url(self, url: str, resolver: Resolver = system_resolver) -> Target:
        """Check ``url`` against the policy, resolving its host with ``resolver``: the checked
        :class:`Target`, or :class:`TargetRefused` naming the reason."""
        try:
            parts = urllib.parse.urlsplit(url)
            port = parts.port
        except ValueError as exc:
            raise TargetRefused("bad_url", f"not a URL: {exc}") from None
        scheme = parts.scheme.lower()
        if scheme not in ("https", "http"):
            raise TargetRefused("scheme_not_allowed", f"{scheme or 'no'} scheme: use https")
        if scheme == "http" and not self.allow_http:
            raise TargetRefused(
                "scheme_not_allowed",
                "http is not allowed: use https (the operator may allow http with "
                "SCALEWATCH_WEBHOOK_ALLOW_HTTP)",
            )
        if parts.username is not None or parts.password is not None or "@" in parts.netloc:
            raise TargetRefused(
                "credentials_in_url",
                "a webhook URL may not carry credentials (user:password@); receivers "
                "authenticate deliveries by their signature",
            )
        host = (parts.hostname or "").rstrip(".")
        if not host:
            raise TargetRefused("bad_url", "the URL has no host")
        port = port or (443 if scheme == "https" else 80)
        literal = literal_address(host)
        if literal is not None:
            self._check_address(host, literal)
            return Target(scheme, host, port, (str(literal),), is_name=False)
        trusted = host in self.allow_names
        if not trusted and (
            host in DENIED_NAMES or host.endswith(DENIED_SUFFIXES) or "." not in host
        ):
            raise TargetRefused(
                "host_not_allowed",
                f"{host} is a name of an internal service or a private domain; the operator "
                "may list it in SCALEWATCH_WEBHOOK_ALLOW",
            )
        try:
            found = [ipaddress.ip_address(a.split("%", 1)[0]) for a in resolver(host, port)]
        except (OSError, UnicodeError, ValueError) as exc:
            raise TargetRefused(
                "host_unresolvable", f"{host} does not resolve: {exc}", permanent=False
            ) from None
        if not found:
            raise TargetRefused("host_unresolvable", f"{host} has no address", permanent=False)
        if not trusted:
            for address in found:
                self._check_address(host, address)
        return Target(scheme, host, port, tuple(str(a) for a in found), is_name=True)


class PinnedTransport(httpx.BaseTransport):
    """An httpx transport that checks every request against ``policy`` and connects to the
    checked address itself: the host is resolved once (``resolver``), every address must be
    allowed (else :class:`TargetRefused`, and nothing is sent), and the request goes to the
    first address that accepts a connection, its URL's host replaced by the address while the
    ``Host`` header and the TLS server name (SNI, the certificate's check) keep the name.

    Give it a fresh ``httpx.Client`` per delivery: its pool is keyed by the address, and a
    connection must not be reused for another name. A client given a transport uses no
    environment proxy; ``SSL_CERT_FILE`` / ``SSL_CERT_DIR`` still apply to the certificate
    check (receivers with a private CA)."""

    def __init__(
        self,
        policy: TargetPolicy,
        resolver: Resolver = system_resolver,
        **options: object,
    ) -> None:
        self.policy = policy
        self.resolver = resolver
        self.inner = httpx.HTTPTransport(**options)  # type: ignore[arg-type]

    def handle_request(self, request: httpx.Request) -> httpx.Response:
        target = self.policy.check_url(str(request.url), self.resolver)
        if target.is_name and target.scheme == "https":
            request.extensions = {**request.extensions, "sni_hostname": target.host}
        original = request.url
        problem: httpx.ConnectError | None = None
        for address in target.addresses:
            request.url = original.copy_with(host=address)
            try:
                return self.inner.handle_request(request)
            except httpx.ConnectError as exc:
                problem = exc
            finally:
                request.url = original
        assert problem is not None
        raise problem

    def close(self) -> None:
        self.inner.close()
