"""The discovered cell: servers, actor trees, capabilities, wires and findings (schema v1).

These frozen pydantic models are what discovery returns, what ``--json`` prints and what
the daemon compares with the desired state. Field names are the JSON names; the schema
(``Cell.model_json_schema()``) is documented in ``docs/discovery.md``. Any change that
removes or renames a field needs a new ``SCHEMA`` version.
"""

from __future__ import annotations

import enum
from collections.abc import Iterator
from typing import Final, Literal

from pydantic import BaseModel, ConfigDict, Field

from wired.contract import Dialect

SCHEMA: Final = "wired.discovery/v1"


class _Model(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", populate_by_name=True)


class ListedWire(_Model):
    """A wire as a capability lists it: where its counterpart is said to be."""

    remote_capability_id: str
    remote_endpoint: str
    remote_node_id: str
    remote_role: str = ""
    node_id: str = Field(description="NodeId of the wire object (prototype: WIRING_INFO).")
    browse_path: str


class Capability(_Model):
    """One capability instance as its server exposes it."""

    id: str
    type: str
    provided: bool
    role: str | None = None
    implemented_by: tuple[str, ...] = ()
    max_wirings: int | None = Field(default=None, description="None: unlimited consumers.")
    dialect: Dialect
    node_id: str
    browse_path: str
    wires: tuple[ListedWire, ...] = ()
    lists_wires: bool = Field(
        default=False,
        description="The capability exposes a wire list that its actor keeps up to date.",
    )


class WiringEndpoint(_Model):
    """An actor's ability to be rewired: which wiring methods it has."""

    capability_id: str | None = Field(
        default=None, description="Id of the native Wiring capability."
    )
    methods: tuple[str, ...] = Field(description="Sorted: SetWiring, ClearWiring, SET_WIRING.")


class Actor(_Model):
    """An actor (the parent of a capabilities folder) with its capabilities and child actors."""

    node_id: str
    browse_path: str
    display_name: str
    capabilities: tuple[Capability, ...] = ()
    wiring: WiringEndpoint | None = None
    children: tuple[Actor, ...] = ()

    def walk(self) -> Iterator[Actor]:
        """This actor and all actors below it, depth first."""
        yield self
        for child in self.children:
            yield from child.walk()


IDENTITY_MISMATCH = "IdentityMismatch"
"""The reason, first word of a server's error, when it is not the server the spec pins."""


class Server(_Model):
    """One server asked: reachable with its actor trees, or the reason it was not."""

    endpoint: str
    name: str | None = Field(
        default=None,
        description="The server's name for people (added within v1): the spec's with"
        " ``--spec``, else the one ``wired export`` makes from its actors, else host:port;"
        " None where nothing named it.",
    )
    reachable: bool
    error: str | None = None
    actors: tuple[Actor, ...] = Field(default=(), description="The root actors of the server.")
    nodes_browsed: int = 0
    truncated: bool = False
    requests: int = Field(
        default=0, description="Browse, BrowseNext and Read requests of the scan."
    )
    namespaces: tuple[str, ...] = Field(
        default=(),
        description="The server's NamespaceArray: the URI of each ns=<index> (empty: unknown).",
    )
    application_uri: str | None = Field(
        default=None,
        description="The ApplicationUri the server states (added within v1; None: unknown).",
    )

    def all_actors(self) -> Iterator[Actor]:
        """Every actor of this server, roots first, depth first."""
        for actor in self.actors:
            yield from actor.walk()

    @property
    def misidentified(self) -> bool:
        """Whether it is down because it said it is another server than the spec pins at
        its endpoint (``servers.NAME.applicationUri``)."""
        return not self.reachable and (self.error or "").startswith(IDENTITY_MISMATCH)


class ReportedBy(enum.StrEnum):
    """Which end of a wire lists it."""

    REQUIRING = "requiring"
    PROVIDING = "providing"
    BOTH = "both"


class WireEnd(_Model):
    """One end of a wire: a capability node on a server, by normalised endpoint and NodeId."""

    endpoint: str
    node_id: str
    capability_id: str = Field(description="The end's own Id, or the Id the wire names for it.")
    discovered: bool = Field(description="A capability was found at this address.")


class FindingKind(enum.StrEnum):
    """What is wrong. The value is stable: scripts and the daemon match on it."""

    SERVER_UNREACHABLE = "server_unreachable"
    NODE_LIMIT_REACHED = "node_limit_reached"
    MALFORMED_CAPABILITY = "malformed_capability"
    MALFORMED_WIRE = "malformed_wire"
    DUPLICATE_CAPABILITY_ID = "duplicate_capability_id"
    UNWIRED_REQUIRED = "unwired_required"
    DANGLING_WIRE = "dangling_wire"
    FOREIGN_WIRE = "foreign_wire"
    TYPE_MISMATCH = "type_mismatch"
    WRONG_DIRECTION = "wrong_direction"
    OVER_MAX_WIRINGS = "over_max_wirings"
    SIDES_DISAGREE = "sides_disagree"


class Wire(_Model):
    """A wire of the cell, resolved across servers and merged from both of its ends.

    ``consumer`` is the required end and ``provider`` the provided one. When both ends have
    the same direction (a ``wrong_direction`` finding), ``consumer`` is the end listing it.
    """

    consumer: WireEnd
    provider: WireEnd
    reported_by: ReportedBy
    findings: tuple[FindingKind, ...] = Field(
        default=(), description="Kinds of findings on this wire."
    )

    @property
    def resolved(self) -> bool:
        """Both ends are discovered capabilities."""
        return self.consumer.discovered and self.provider.discovered


class Finding(_Model):
    """Something wrong in the cell, said so that a plant engineer can act on it."""

    kind: FindingKind
    reason: str = Field(description="CamelCase detail of the kind, e.g. RemoteNodeMissing.")
    server: str
    browse_path: str | None = None
    capability_id: str | None = None
    node_id: str | None = None
    message: str
    remote: WireEnd | None = Field(default=None, description="The other end, for a wire's finding.")


class Summary(_Model):
    """Counts over the whole cell."""

    servers: int
    reachable: int
    actors: int
    capabilities: int
    wires: int
    findings: int


class ProviderChoice(_Model):
    """A provided capability that an unwired required one could be wired to."""

    capability: str = Field(description="``server/CapabilityId``, named as in ``compatible``.")
    endpoint: str = Field(description="Its server's endpoint, as under ``servers``.")
    node_id: str
    type: str
    free: int | None = Field(description="Consumers it can still take (None: unlimited).")
    exact: bool = Field(description="Same type URI as the consumer's (else declared compatible).")


class CompatibleProviders(_Model):
    """An unwired required capability and the providers it could use, best first."""

    capability: str = Field(
        description="``server/CapabilityId``: the spec's server name with ``--spec``, else"
        " the one ``wired export`` makes."
    )
    endpoint: str = Field(description="Its server's endpoint, as under ``servers``.")
    node_id: str
    type: str
    providers: tuple[ProviderChoice, ...] = Field(
        default=(), description="Best first; empty when no compatible provider has room."
    )


class Cell(_Model):
    """The whole discovered cell: the document ``wired discover --json`` prints."""

    schema_: Literal["wired.discovery/v1"] = Field(default=SCHEMA, alias="schema")
    servers: tuple[Server, ...]
    wires: tuple[Wire, ...] = ()
    findings: tuple[Finding, ...] = ()
    compatible: tuple[CompatibleProviders, ...] = Field(
        default=(),
        description="Required capabilities that list no wire, with the providers they could"
        " use (filled by ``wired discover``; empty where nothing computed it).",
    )
    summary: Summary

    def capabilities(self) -> Iterator[tuple[Server, Actor, Capability]]:
        """Every capability with its server and actor."""
        for server in self.servers:
            for actor in server.all_actors():
                for capability in actor.capabilities:
                    yield server, actor, capability

    def findings_at(self, server: str, browse_path: str) -> tuple[Finding, ...]:
        """The findings on the node at ``browse_path`` of ``server``."""
        return tuple(
            f for f in self.findings if f.server == server and f.browse_path == browse_path
        )


def scanned_cell(servers: tuple[Server, ...]) -> Cell:
    """A cell of servers as scanned, without the cross-server analysis of ``wired discover``
    (the planner reads each server's own capabilities and wires; resolving is its job)."""
    reachable = [s for s in servers if s.reachable]
    actors = sum(1 for s in reachable for _ in s.all_actors())
    capabilities = sum(len(a.capabilities) for s in reachable for a in s.all_actors())
    return Cell(
        servers=servers,
        summary=Summary(
            servers=len(servers),
            reachable=len(reachable),
            actors=actors,
            capabilities=capabilities,
            wires=0,
            findings=0,
        ),
    )
