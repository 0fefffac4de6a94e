"""The actual wiring in the planner's terms, and how it is read off a discovered ``Cell``.

``Actual`` knows, for each capability of the servers the spec lists, its facts (type,
direction, capacity, how it can be rewired) and the wires it lists; ``consumers`` counts
who really uses a provider, from the requiring side, which is what exclusivity is about.

Addresses compare as nodes: each NodeId also carries its canonical form, read through the
namespace array of the server it lives on (``canonical_node_id``), so that ``ns=2;s=x``
and ``nsu=<uri>;s=x`` are one node. The text as discovered is what calls send.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field, replace
from functools import cached_property

from wired.contract import Dialect, Native, Prototype
from wired.model.addressing import canonical_node_id, normalise_endpoint, normalise_node_id
from wired.model.cell import Actor, Cell
from wired.model.desired import Desired, Ref


@dataclass(frozen=True, slots=True, order=True)
class Remote:
    """Where a wire points: an endpoint, a node, the Id it expects there, a role."""

    endpoint: str
    node_id: str
    capability_id: str
    role: str = ""
    canonical: str = field(default="", compare=False)
    """``node_id`` as ``canonical_node_id`` writes it ("": unknown, the text is compared)."""

    @property
    def address(self) -> tuple[str, str]:
        """Normalised endpoint and canonical NodeId: what identifies the remote end."""
        return _address(self.endpoint, self.node_id, self.canonical)


@dataclass(frozen=True, slots=True)
class Rewire:
    """How a capability's wires are changed: which node's wiring methods to call."""

    object_node_id: str
    dialect: Dialect
    methods: frozenset[str]

    @property
    def can_clear(self) -> bool:
        """Whether wires can be removed (ClearWiring, or SET_WIRING with an empty endpoint)."""
        return Native.CLEAR_WIRING in self.methods or Prototype.SET_WIRING in self.methods


@dataclass(frozen=True, slots=True)
class Facts:
    """What discovery found about one capability."""

    ref: Ref
    endpoint: str
    node_id: str
    type: str
    provided: bool
    max_wirings: int | None = None
    role: str | None = None
    rewire: Rewire | None = None
    actor: str = ""
    """NodeId of its actor ("": unknown); no provider of a consumer's own actor is offered."""

    canonical: str = field(default="", compare=False)
    """``node_id`` as ``canonical_node_id`` writes it ("": unknown, the text is compared)."""

    @property
    def remote(self) -> Remote:
        """This capability as the remote end of someone else's wire."""
        return Remote(
            self.endpoint, self.node_id, self.ref.capability, self.role or "", self.canonical
        )


@dataclass(frozen=True)
class Actual:
    """The wiring of the listed servers as discovered.

    Lookups by address and the consumers of each provider are indexed on first use
    (``cached_property``): a plant's cell has thousands of capabilities, and the planner
    asks these questions for each of them.
    """

    capabilities: Mapping[Ref, Facts] = field(default_factory=dict)
    wires: Mapping[Ref, tuple[Remote, ...]] = field(default_factory=dict)
    down: frozenset[str] = frozenset()
    """Listed servers that did not answer: nothing of theirs is touched."""
    remembered: frozenset[str] = frozenset()
    """Down servers whose capabilities and wires are the last seen (see ``remember``)."""

    def listed(self, ref: Ref) -> tuple[Remote, ...]:
        """The wires ``ref`` lists (none if it lists none)."""
        return self.wires.get(ref, ())

    @cached_property
    def _by_address(self) -> dict[tuple[str, str], Ref]:
        index: dict[tuple[str, str], Ref] = {}
        for ref, facts in self.capabilities.items():
            index.setdefault(facts.remote.address, ref)
        # The text as discovered too: a wire into a server that is down (its namespace array
        # unknown) still finds the capability remembered from when it was up.
        for ref, facts in self.capabilities.items():
            index.setdefault(_address(facts.endpoint, facts.node_id, ""), ref)
        return index

    @cached_property
    def _consumers(self) -> dict[Ref, frozenset[Ref]]:
        users: dict[Ref, set[Ref]] = {}
        for ref, facts in self.capabilities.items():
            if facts.provided:
                continue
            for remote in self.listed(ref):
                provider = self.resolve(remote)
                if provider is not None:
                    users.setdefault(provider, set()).add(ref)
        return {provider: frozenset(refs) for provider, refs in users.items()}

    def resolve(self, remote: Remote) -> Ref | None:
        """The discovered capability a wire points at, by address; None if there is none."""
        return self._by_address.get(remote.address)

    def consumers(self, provider: Ref) -> frozenset[Ref]:
        """The required capabilities whose listed wire points at ``provider``."""
        return self._consumers.get(provider, frozenset())

    def with_wires(self, ref: Ref, wires: tuple[Remote, ...]) -> Actual:
        """A copy in which ``ref`` lists ``wires``."""
        return replace(self, wires={**self.wires, ref: wires})


def actual_from_cell(cell: Cell, desired: Desired) -> Actual:
    """The ``Actual`` wiring of the servers ``desired`` lists, read off a discovered cell."""
    capabilities: dict[Ref, Facts] = {}
    wires: dict[Ref, tuple[Remote, ...]] = {}
    down: set[str] = set()
    namespaces = {normalise_endpoint(s.endpoint): s.namespaces for s in cell.servers}
    for server in cell.servers:
        name = desired.server_of(normalise_endpoint(server.endpoint))
        if name is None:
            continue
        if not server.reachable:
            down.add(name)
            continue
        for actor in server.all_actors():
            for ref, facts, listed in _capabilities(name, server.endpoint, actor, namespaces):
                if ref not in capabilities:  # a duplicate Id is a finding of discovery
                    capabilities[ref] = facts
                    wires[ref] = listed
    for name in desired.endpoints:
        if not any(desired.server_of(normalise_endpoint(s.endpoint)) == name for s in cell.servers):
            down.add(name)
    return Actual(capabilities=capabilities, wires=wires, down=frozenset(down))


def remember(actual: Actual, previous: Actual | None, desired: Desired) -> Actual:
    """``actual`` with each down server's capabilities and wires as last seen in ``previous``.

    A server that does not answer may still be wired: its machine may be running, or it
    restores its stored wires when it comes back. Counting its last-seen consumers keeps
    an exclusive provider from being given a second consumer meanwhile (two robots in one
    machine the moment the server is back). Nothing of a down server is acted on. The
    memory lasts while the server stays down at the endpoint the spec gives it.
    """
    if previous is None or not actual.down:
        return actual
    capabilities = dict(actual.capabilities)
    wires = dict(actual.wires)
    remembered: set[str] = set()
    for ref, facts in previous.capabilities.items():
        server = ref.server
        if server not in actual.down or ref in capabilities:
            continue
        if desired.endpoints.get(server) != normalise_endpoint(facts.endpoint):
            continue
        capabilities[ref] = facts
        wires[ref] = previous.listed(ref)
        remembered.add(server)
    if not remembered:
        return actual
    return replace(
        actual,
        capabilities=capabilities,
        wires=wires,
        remembered=actual.remembered | frozenset(remembered),
    )


def _address(endpoint: str, node_id: str, canonical: str) -> tuple[str, str]:
    return (normalise_endpoint(endpoint), canonical or normalise_node_id(node_id))


def _capabilities(
    name: str, endpoint: str, actor: Actor, namespaces: Mapping[str, tuple[str, ...]]
) -> Iterator[tuple[Ref, Facts, tuple[Remote, ...]]]:
    """The capabilities of ``actor``; ``namespaces``: each server's array, by endpoint."""
    own = namespaces.get(normalise_endpoint(endpoint), ())
    wiring = actor.wiring
    wiring_node = None
    if wiring is not None:
        if wiring.capability_id is not None:
            wiring_node = next(
                (c.node_id for c in actor.capabilities if c.id == wiring.capability_id), None
            )
        else:
            wiring_node = actor.node_id  # prototype: SET_WIRING lives in the functional unit
    for capability in actor.capabilities:
        if wiring is not None and capability.id == wiring.capability_id:
            continue  # the Wiring capability itself is never wired
        rewire = None
        if wiring is not None and wiring_node is not None:
            rewire = Rewire(wiring_node, capability.dialect, frozenset(wiring.methods))
        ref = Ref(name, capability.id)
        facts = Facts(
            ref=ref,
            endpoint=endpoint,
            node_id=capability.node_id,
            type=capability.type,
            provided=capability.provided,
            max_wirings=capability.max_wirings,
            role=capability.role,
            rewire=rewire,
            actor=actor.node_id,
            canonical=canonical_node_id(capability.node_id, own),
        )
        listed = tuple(
            Remote(
                w.remote_endpoint,
                w.remote_node_id,
                w.remote_capability_id,
                w.remote_role,
                canonical_node_id(
                    w.remote_node_id, namespaces.get(normalise_endpoint(w.remote_endpoint), ())
                ),
            )
            for w in capability.wires
            if w.remote_endpoint
        )
        yield ref, facts, listed
