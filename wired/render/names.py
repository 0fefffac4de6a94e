"""Names for people in discovery's outputs: servers, wire listings and capability types. Pure.

Rules it keeps:

* a server is named, in this order, by the spec (``--spec``), else as ``wired export``
  names it from its actors (``server_names``: ``turntable``, ``plotter-2``), else, for a
  server that did not answer (it has no actors to name it by), by its host:port. The made
  names are the ones the compatible-providers listing already prints, so one output never
  uses two names for one server, and a name can be pasted into an exported spec;
* which end lists a wire is said in words (``listed by consumer only``), not as the JSON's
  ``requiring``/``providing``/``both``;
* a type URI is shown by its shortest tail that no other type of the cell shares
  (``pallet-sync:1`` for ``urn:factory-in-a-box:capability:pallet-sync:1``), keeping a
  trailing version number with the name before it; the full URI is given once, in a legend.
"""

from __future__ import annotations

import re
from collections import Counter
from collections.abc import Iterable, Mapping
from types import MappingProxyType
from urllib.parse import urlsplit

from wired.model.addressing import normalise_endpoint
from wired.model.cell import Cell, ReportedBy
from wired.render.spec_export import server_names

LISTED_BY: Mapping[ReportedBy, str] = MappingProxyType(
    {
        ReportedBy.REQUIRING: "listed by consumer only",
        ReportedBy.PROVIDING: "listed by provider only",
        ReportedBy.BOTH: "listed by both ends",
    }
)
"""Which end of a wire lists it, in words; the consumer is the required end."""

_SEPARATORS = re.compile(r"[:/#]+")
_VERSION = re.compile(r"v?\d+(?:[._-]\d+)*", re.IGNORECASE)


def host_port(endpoint: str) -> str:
    """``host:port`` of an ``opc.tcp://host:port`` endpoint; other text as it is."""
    normal = normalise_endpoint(endpoint)
    netloc = urlsplit(normal).netloc
    return netloc or normal


def name_servers(cell: Cell, *, known: Mapping[str, str] | None = None) -> Cell:
    """``cell`` with every server's ``name`` set: ``known`` (endpoint to spec name) first."""
    names = server_names(cell, known=known)
    given = {normalise_endpoint(endpoint) for endpoint in (known or {})}
    servers = []
    for server in cell.servers:
        key = normalise_endpoint(server.endpoint)
        named = key in given or server.reachable
        name = names[key] if named else host_port(server.endpoint)
        servers.append(server.model_copy(update={"name": name}))
    return cell.model_copy(update={"servers": tuple(servers)})


def server_labels(cell: Cell) -> dict[str, str]:
    """Each server's name by normalised endpoint: its ``name``, else its host:port."""
    return {normalise_endpoint(s.endpoint): s.name or host_port(s.endpoint) for s in cell.servers}


def _tails(uri: str) -> list[str]:
    """The tails of ``uri`` at its separators, shortest first (a bare version never alone)."""
    text = uri.rstrip(":/#")
    cuts = [m.end() for m in _SEPARATORS.finditer(text)]
    tails = [text[cut:] for cut in reversed(cuts)] + [uri]
    if len(tails) >= 2 and _VERSION.fullmatch(tails[0]):
        tails = tails[1:]
    return [t for t in tails if t]


def short_types(uris: Iterable[str]) -> dict[str, str]:
    """A short name for each type URI, unique among ``uris``; a URI is its own last resort."""
    distinct = sorted(set(uris))
    tails = {uri: _tails(uri) for uri in distinct}
    shared = Counter(t for uri in distinct for t in set(tails[uri]))
    return {
        uri: next((t for t in tails[uri] if shared[t] == 1 or t == uri), uri) for uri in distinct
    }
