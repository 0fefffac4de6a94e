"""A spec with every server at an endpoint: those given, and those the discovery servers located.

A server named by its ``applicationUri`` only is placed where ``wired.model.location``
found it. One that could not be placed (not registered, listed twice, never looked up
yet) gets a placeholder endpoint on the reserved ``.invalid`` domain (RFC 2606), which no
network resolves: the planner sees it as a server that is down, so nothing of it, and no
wire that involves it, is called, pruned or rewired elsewhere; nothing connects to it
(the daemon follows only the placed servers) and its cause is said instead.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

from wired.model.addressing import normalise_endpoint
from wired.model.location import AMBIGUOUS, Location, is_placeholder, placeholder
from wired.spec.schema import ServerEntry, WiringSpec

__all__ = ["Placement", "by_identity", "is_placeholder", "place", "placeholder"]


@dataclass(frozen=True, slots=True)
class Placement:
    """The spec with every endpoint filled in, and what discovery said of each server."""

    spec: WiringSpec
    located: Mapping[str, Location] = field(default_factory=dict)
    """Server name to where the discovery servers placed it (found by identity only)."""
    unplaced: Mapping[str, str] = field(default_factory=dict)
    """Server name to why it is placed nowhere (its cause, said as the server's error)."""
    pending: frozenset[str] = frozenset()
    """Servers not looked up yet: neither placed nor known to be missing."""

    @property
    def reachable(self) -> dict[str, ServerEntry]:
        """The servers to connect to: given an endpoint, or placed by discovery."""
        skipped = set(self.unplaced) | self.pending
        return {n: s for n, s in self.spec.servers.items() if n not in skipped}


def by_identity(spec: WiringSpec) -> dict[str, str]:
    """Server name to ApplicationUri, for the servers the spec gives no endpoint."""
    return {
        name: entry.application_uri
        for name, entry in spec.servers.items()
        if entry.endpoint is None and entry.application_uri is not None
    }


def place(spec: WiringSpec, locations: Mapping[str, Location] | None) -> Placement:
    """``spec`` with each server found by identity at its location (``locations`` by
    ApplicationUri; None: not looked up yet)."""
    wanted = by_identity(spec)
    if not wanted:
        return Placement(spec)
    servers = dict(spec.servers)
    located: dict[str, Location] = {}
    unplaced: dict[str, str] = {}
    pending: set[str] = set()
    for name, uri in wanted.items():
        location = locations.get(uri) if locations is not None else None
        endpoint = location.endpoint if location is not None else None
        if location is None:
            pending.add(name)
        elif endpoint is None:
            unplaced[name] = location.cause or f"{uri} was not located"
        else:
            located[name] = location
        servers[name] = servers[name].model_copy(update={"endpoint": endpoint or placeholder(name)})
    _unplace_shared(servers, located, unplaced)
    return Placement(
        spec.model_copy(update={"servers": servers}),
        located=located,
        unplaced=unplaced,
        pending=frozenset(pending),
    )


def _unplace_shared(
    servers: dict[str, ServerEntry], located: dict[str, Location], unplaced: dict[str, str]
) -> None:
    """A server located at the endpoint of another server of the spec (given or located)
    is not placed there: which machine answers is for a person to sort out."""
    at: dict[str, list[str]] = {}
    for name, entry in servers.items():
        if entry.endpoint is not None and name not in unplaced:
            at.setdefault(normalise_endpoint(entry.endpoint), []).append(name)
    for endpoint, names in at.items():
        if len(names) < 2:
            continue
        for name in names:
            if name in located:
                del located[name]
                others = ", ".join(repr(n) for n in names if n != name)
                unplaced[name] = (
                    f"{AMBIGUOUS}: the discovery servers place it at {endpoint}, where the"
                    f" spec also has {others}"
                )
                servers[name] = servers[name].model_copy(update={"endpoint": placeholder(name)})
