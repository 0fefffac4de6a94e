"""Comparing addresses without the network: normalised endpoint URLs and NodeId strings.

A wire names its remote end by an endpoint URL and a NodeId written as text. Two servers'
spellings of the same address (``OPC.TCP://Host:4840/`` and ``opc.tcp://host:4840``,
``ns=0;i=85`` and ``i=85``) must compare equal, and nothing here may resolve a host name:
the pure core touches no socket.
"""

from __future__ import annotations

import re
from urllib.parse import urlsplit

from wired.contract import ENDPOINT_SCHEME

_NODE_ID = re.compile(
    r"""^(?:(?:ns=\d+|nsu=[^;]+);)?      # namespace index or URI
        (?:i=\d+|s=.+|g=[0-9A-Fa-f]{8}(?:-[0-9A-Fa-f]{4}){3}-[0-9A-Fa-f]{12}|b=[A-Za-z0-9+/=]*)$""",
    re.VERBOSE,
)


def normalise_endpoint(url: str) -> str:
    """``url`` in the form used for comparing: lower-case scheme and host, no trailing slash.

    Text that is not a URL at all is returned stripped, so that it still compares equal to
    itself and never to a real endpoint.
    """
    text = url.strip()
    try:
        parts = urlsplit(text)
        port = parts.port
    except ValueError:
        return text
    host = (parts.hostname or "").lower()
    if not parts.scheme or not host:
        return text
    if ":" in host:  # an IPv6 literal keeps its brackets
        host = f"[{host}]"
    netloc = f"{host}:{port}" if port is not None else host
    return f"{parts.scheme.lower()}://{netloc}{parts.path.rstrip('/')}"


def endpoint_problem(url: str) -> str | None:
    """Why ``url`` is not an ``opc.tcp://host:port`` endpoint, or None when it is one."""
    text = url.strip()
    if not text:
        return "it is empty"
    try:
        parts = urlsplit(text)
        port = parts.port
    except ValueError as exc:
        return f"it does not parse ({exc})"
    if parts.scheme.lower() != ENDPOINT_SCHEME:
        return f"it is not an {ENDPOINT_SCHEME}:// URL"
    if not parts.hostname:
        return "it names no host"
    if port is None:
        return "it names no port"
    return None


def normalise_node_id(text: str) -> str:
    """A NodeId string in the form used for comparing: stripped, without ``ns=0;``."""
    stripped = text.strip()
    if stripped.startswith("ns=0;"):
        return stripped[len("ns=0;") :]
    return stripped


def is_node_id(text: str) -> bool:
    """Whether ``text`` is a NodeId in the OPC UA string notation (e.g. ``ns=2;s=Robot``)."""
    return bool(_NODE_ID.match(text.strip()))


def browse_path_text(names: tuple[str, ...]) -> str:
    """A browse path as people read it: ``/Objects/Robot/Capabilities``."""
    return "/" + "/".join(names)
