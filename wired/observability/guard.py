"""What the daemon's port refuses to other web sites, and the headers every answer carries.

A browser puts in ``Host`` the name it was given. After a DNS rebinding (a site's name made
to resolve to 127.0.0.1), a page of that site reaches the daemon as its own origin: the
browser's same-origin rules no longer help, and only that name gives the page away. So a
request must name the daemon as people really reach it (``AllowedHosts``):

* the address the connection reached, with the port: the listen address (on 0.0.0.0, the
  address used, so the kubelet and Prometheus, which name a Pod by its IP, are answered);
* when that address is loopback, also ``localhost``, ``127.0.0.1`` and ``[::1]`` with the port;
* each ``--allowed-host NAME`` (on any port: a reverse proxy's name without one) or
  ``NAME:PORT``.

A request that carries an ``Origin`` (a page's fetch, form post or event stream) must come
from one of the same names; it is never compared with the request's own ``Host``, which the
page's site chooses. A browser that sends Fetch Metadata and says the request comes from
another site (``Sec-Fetch-Site``) is refused unless it is a top-level navigation: a link to
the page still opens it, an image or a frame of the page's stream does not.
"""

from __future__ import annotations

import ipaddress
import urllib.parse
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

LOOPBACK_NAMES = ("localhost", "127.0.0.1", "::1")
"""What a loopback listener also answers to (with its port): nobody can rebind these."""
DEFAULT_PORTS = {"http": 80, "https": 443}
ALLOWED_HOSTS_OPTION = "--allowed-host NAME (or WIRED_ALLOWED_HOSTS)"
"""How the refusals name the option that widens the list."""

CONTENT_SECURITY_POLICY = "; ".join(
    (
        "default-src 'none'",
        "script-src 'self'",  # page.js only: no inline script, no eval
        "style-src 'self'",
        "img-src 'self'",
        "connect-src 'self'",  # the page's fetches and its event stream
        "base-uri 'none'",
        "form-action 'none'",
        "frame-ancestors 'none'",  # nobody frames the page and its Apply button
    )
)
SECURITY_HEADERS: Mapping[str, str] = {
    "Content-Security-Policy": CONTENT_SECURITY_POLICY,
    "X-Frame-Options": "DENY",  # frame-ancestors for browsers that predate it
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "no-referrer",
    # Another site's <img>/<script> of /api/cell gets nothing, even where CORB would not act.
    "Cross-Origin-Resource-Policy": "same-origin",
    "Cross-Origin-Opener-Policy": "same-origin",
}
"""Set on every answer of the port."""
SERVER = "wired"
"""The ``Server`` header: no Python or aiohttp version for a scanner to match."""


class BadHost(ValueError):
    """A host name for ``--allowed-host`` that is not ``NAME`` or ``NAME:PORT``."""


@dataclass(frozen=True, slots=True)
class Authority:
    """A host name or address (lower case, IP literals canonical) and a port (None: any)."""

    host: str
    port: int | None

    def __str__(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return host if self.port is None else f"{host}:{self.port}"


def _canonical(host: str) -> str:
    host = host.lower().removesuffix(".")
    try:
        address = ipaddress.ip_address(host.split("%", 1)[0])
    except ValueError:
        return host
    if isinstance(address, ipaddress.IPv6Address) and address.ipv4_mapped is not None:
        address = address.ipv4_mapped
    return str(address)


def parse_authority(value: str) -> Authority | None:
    """``host[:port]`` as in a Host header (IPv6 in brackets); None when it is not one."""
    if not value or any(c in value for c in "/?#@\\ \t"):
        return None
    try:
        parts = urllib.parse.urlsplit(f"//{value}")
        port = parts.port
    except ValueError:
        return None
    if not parts.hostname:
        return None
    return Authority(_canonical(parts.hostname), port)


def parse_origin(value: str) -> Authority | None:
    """The host and port of an ``Origin`` header (the scheme's port when none is given)."""
    scheme, sep, rest = value.partition("://")
    if not sep or scheme.lower() not in DEFAULT_PORTS:
        return None  # "null" (a sandboxed frame, a file), or not a web origin
    found = parse_authority(rest)
    if found is None:
        return None
    port = DEFAULT_PORTS[scheme.lower()] if found.port is None else found.port
    return Authority(found.host, port)


def allowed_host(value: str) -> Authority:
    """One ``--allowed-host`` value: ``NAME`` (any port) or ``NAME:PORT``; BadHost if neither."""
    found = parse_authority(value.strip())
    if found is None:
        raise BadHost(f"{value!r} is not a host name, NAME or NAME:PORT")
    return found


@dataclass(frozen=True, slots=True)
class AllowedHosts:
    """The names a request may give the daemon, beyond the address it reached."""

    names: tuple[Authority, ...] = ()

    @classmethod
    def of(cls, values: Iterable[str]) -> AllowedHosts:
        """From ``--allowed-host`` values; BadHost for one that is not a host name."""
        return cls(tuple(allowed_host(v) for v in values))

    def allows(self, given: Authority, *, local: tuple[str, int]) -> bool:
        """Whether ``given`` (its port resolved) names the daemon on the connection ``local``."""
        address, port = _canonical(local[0]), local[1]
        if given.port == port:
            if given.host == address:
                return True
            if given.host in LOOPBACK_NAMES and ipaddress.ip_address(address).is_loopback:
                return True
        return any(
            name.host == given.host and name.port in (None, given.port) for name in self.names
        )

    def host_refusal(self, header: str | None, *, local: tuple[str, int]) -> str | None:
        """Why a request's ``Host`` is refused (None when it is allowed)."""
        if not header:
            return "a request must name the daemon in its Host header"
        given = parse_authority(header)
        if given is not None and given.port is None:
            given = Authority(given.host, DEFAULT_PORTS["http"])
        if given is not None and self.allows(given, local=local):
            return None
        return (
            f"this daemon does not answer to the name {header!r}: when that is how you reach it"
            f" (a DNS name, a reverse proxy), start wired run with {ALLOWED_HOSTS_OPTION}"
        )

    def origin_refusal(self, header: str, *, local: tuple[str, int]) -> str | None:
        """Why a request from the page at ``Origin`` is refused (None when it is allowed)."""
        given = parse_origin(header)
        if given is not None and self.allows(given, local=local):
            return None
        return (
            f"a request from the page at {header!r} is not from this daemon's page: when that is"
            f" the daemon's own name, start wired run with {ALLOWED_HOSTS_OPTION}"
        )


def cross_site_refusal(method: str, headers: Mapping[str, str]) -> str | None:
    """Why a browser's request from another site is refused: all but a link to the page."""
    site = headers.get("Sec-Fetch-Site", "").lower()
    if site not in ("cross-site", "same-site"):  # same-origin, "none" (typed), no browser
        return None
    navigation = (
        headers.get("Sec-Fetch-Mode", "").lower() == "navigate"
        and headers.get("Sec-Fetch-Dest", "document").lower() == "document"
        and method in ("GET", "HEAD")
    )
    if navigation:
        return None
    return "a page of another site may link to this daemon's page, not fetch, post or frame it"
