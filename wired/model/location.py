"""Where each machine is, by its ApplicationUri, from what the discovery servers say.

An OPC UA discovery server (an LDS, or an LDS-ME that also hears mDNS) lists the servers
registered with it: each one's ApplicationUri and discovery URLs. A spec may name a
server by its ApplicationUri only; ``locate`` decides, from every discovery server's
answer, which endpoint that machine is at now, or why it cannot be used. It is strict
where a wrong answer would wire the wrong machine: two different endpoints for one
ApplicationUri (within one answer or across two discovery servers) place it nowhere.
It keeps the last good place when the discovery servers that could know do not answer:
a discovery server that is down must not unwire a line that works.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

from wired.model.addressing import normalise_endpoint

NOT_REGISTERED = "NotRegistered"
"""The cause of a machine no discovery server lists."""
AMBIGUOUS = "AmbiguousLocation"
"""The cause of a machine listed at two different endpoints."""
DISCOVERY_DOWN = "DiscoveryUnavailable"
"""The cause of a machine not found while a discovery server that may know it is silent."""
PLACEHOLDER_HOST = "unlocated.invalid"
"""The host of the endpoint of a server placed nowhere: reserved (RFC 2606), never resolved."""


def placeholder(name: str) -> str:
    """The endpoint of server ``name`` while it is placed nowhere (never connected to)."""
    return f"opc.tcp://{PLACEHOLDER_HOST}:4840/{name}"


def is_placeholder(endpoint: str) -> bool:
    """Whether ``endpoint`` is one of ``placeholder``'s (no client connects to it)."""
    return endpoint.lower().startswith(f"opc.tcp://{PLACEHOLDER_HOST}:")


@dataclass(frozen=True, slots=True)
class Registration:
    """One server as a discovery server lists it."""

    application_uri: str
    discovery_urls: tuple[str, ...]
    name: str = ""
    discovery_server: bool = False
    """It is a discovery server itself (an LDS lists itself first): never a machine."""

    @property
    def endpoint(self) -> str | None:
        """Its first opc.tcp discovery URL, normalised (None: it gives none)."""
        for url in self.discovery_urls:
            if url.lower().startswith("opc.tcp://"):
                return normalise_endpoint(url)
        return None


@dataclass(frozen=True, slots=True)
class Answer:
    """What one discovery server said: its registrations, or why it said nothing."""

    source: str
    registrations: tuple[Registration, ...] = ()
    error: str | None = None


@dataclass(frozen=True, slots=True)
class Location:
    """Where one machine is (``endpoint``), or why it is placed nowhere (``cause``)."""

    endpoint: str | None = None
    cause: str | None = None
    sources: tuple[str, ...] = ()
    """The discovery servers that listed it there."""
    stale: bool = False
    """The last good place, kept while the discovery servers that could tell are silent."""


def locate(
    wanted: Iterable[str],
    answers: Sequence[Answer],
    *,
    previous: Mapping[str, Location] | None = None,
) -> dict[str, Location]:
    """The location of each ApplicationUri in ``wanted``, from ``answers`` (one per
    discovery server asked), keeping ``previous`` good places through silences."""
    previous = previous or {}
    silent = [a for a in answers if a.error is not None]
    asked = ", ".join(a.source for a in answers) or "no discovery server"
    located: dict[str, Location] = {}
    for uri in wanted:
        places: dict[str, list[str]] = {}
        unusable: list[str] = []
        for answer in answers:
            for registration in answer.registrations:
                if registration.discovery_server or registration.application_uri != uri:
                    continue
                endpoint = registration.endpoint
                if endpoint is None:
                    unusable.append(answer.source)
                    continue
                sources = places.setdefault(endpoint, [])
                if answer.source not in sources:
                    sources.append(answer.source)
        if len(places) > 1:
            said = "; ".join(f"{', '.join(s)} at {e}" for e, s in sorted(places.items()))
            located[uri] = Location(
                cause=f"{AMBIGUOUS}: {uri} is listed at more than one endpoint ({said});"
                " it is not used until the discovery servers agree"
            )
            continue
        if places:
            [(endpoint, sources)] = places.items()
            located[uri] = Location(endpoint=endpoint, sources=tuple(sources))
            continue
        before = previous.get(uri)
        if silent and before is not None and before.endpoint is not None:
            located[uri] = Location(endpoint=before.endpoint, sources=before.sources, stale=True)
            continue
        if unusable:
            cause = (
                f"{NOT_REGISTERED}: {', '.join(unusable)} lists {uri} without an opc.tcp"
                " discovery URL"
            )
        elif silent:
            reasons = "; ".join(f"{a.source}: {a.error}" for a in silent)
            cause = f"{DISCOVERY_DOWN}: {uri} was not found ({asked} asked; {reasons})"
        else:
            cause = f"{NOT_REGISTERED}: no discovery server lists {uri} ({asked} asked)"
        located[uri] = Location(cause=cause)
    return located
