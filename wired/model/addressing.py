"""Comparing addresses without the network: normalised endpoint URLs and NodeId strings.

A wire names its remote end by an endpoint URL and a NodeId written as text. Two servers'
spellings of the same address (``OPC.TCP://Host:4840/`` and ``opc.tcp://host:4840``,
``ns=0;i=85`` and ``i=85``, ``ns=2;s=x`` and ``nsu=<uri>;s=x`` where ``<uri>`` is entry 2
of that server's NamespaceArray) must compare equal, and nothing here may resolve a host
name: the pure core touches no socket.
"""

from __future__ import annotations

import functools
import re
from collections.abc import Sequence
from urllib.parse import urlsplit

from wired.contract import ENDPOINT_SCHEME

STANDARD_NAMESPACE = "http://opcfoundation.org/UA/"
"""Namespace 0 on every server: its nodes are written without a namespace prefix."""

_NODE_ID = re.compile(
    r"""^(?:(?:ns=\d+|nsu=[^;]+);)?      # namespace index or URI
        (?:i=\d+|s=.+|g=[0-9A-Fa-f]{8}(?:-[0-9A-Fa-f]{4}){3}-[0-9A-Fa-f]{12}|b=[A-Za-z0-9+/=]*)$""",
    re.VERBOSE,
)
_NAMESPACE_PREFIX = re.compile(
    r"^(?:ns=(?P<index>\d+)|nsu=(?P<uri>[^;]*));(?P<rest>.*)$", re.DOTALL
)


@functools.lru_cache(maxsize=65536)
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


def canonical_node_id(text: str, namespaces: Sequence[str]) -> str:
    """A NodeId string as the node it names on a server whose NamespaceArray is ``namespaces``.

    ``ns=2;s=x`` and ``nsu=<namespaces[2]>;s=x`` both become ``nsu=<uri>;s=x``; a node of
    namespace 0 is written without a prefix (``i=85``). An index outside ``namespaces``
    (also: any index when the array is unknown) is kept as written, normalised: it then
    matches only the same spelling, as before namespace arrays were read. So does a URI the
    array lacks. A ``;`` inside a URI is written ``%3B``, so that the form parses back.
    """
    stripped = normalise_node_id(text)
    match = _NAMESPACE_PREFIX.match(stripped)
    if match is None:
        return stripped  # namespace 0, or no NodeId at all: compares only to itself
    rest = match["rest"]
    if match["index"] is not None:
        index = int(match["index"])
        if index == 0:
            return rest
        if index >= len(namespaces):
            return stripped
        uri = namespaces[index]
    else:
        uri = match["uri"].replace("%3B", ";").replace("%3b", ";")
    if uri == STANDARD_NAMESPACE:
        return rest
    return f"nsu={uri.replace(';', '%3B')};{rest}"


def is_node_id(text: str) -> bool:
    """Whether ``text`` is a NodeId in the OPC UA string notation (e.g. ``ns=2;s=Robot``)."""
    return bool(_NODE_ID.match(text.strip()))


def browse_path_text(names: tuple[str, ...]) -> str:
    """A browse path as people read it: ``/Objects/Robot/Capabilities``."""
    return "/" + "/".join(names)
