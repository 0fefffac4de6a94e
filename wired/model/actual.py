"""The actual wiring in the planner's terms, and how it is read off a discovered ``Cell``.

``Actual`` knows, for each capability of the servers the spec lists, its facts (type,
direction, capacity, how it can be rewired) and the wires it lists; ``consumers`` counts
who really uses a provider, from the requiring side, which is what exclusivity is about.

Addresses compare as nodes: each NodeId also carries its canonical form, read through the
namespace array of the server it lives on (``canonical_node_id``), so that ``ns=2;s=x``
and ``nsu=<uri>;s=x`` are one node. The text as discovered is what calls send.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Protocol, TypeVar

from wired.contract import Dialect, Native, Prototype
from wired.model.addressing import canonical_node_id, normalise_endpoint, normalise_node_id
from wired.model.cell import Actor, Cell
from wired.model.desired import Desired, Ref

K = TypeVar("K")
V = TypeVar("V")


@dataclass(frozen=True, slots=True, order=True)
class Remote:
    """Where a wire points: an endpoint, a node, the Id it expects there, a role."""

    endpoint: str
    node_id: str
    capability_id: str
    role: str = ""
    canonical: str = field(default="", compare=False)
    """``node_id`` as ``canonical_node_id`` writes it ("": unknown, the text is compared)."""
    _address: tuple[str, str] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        # Normalising a URL is the dearest thing the planner does per wire: once per Remote.
        object.__setattr__(self, "_address", _address(self.endpoint, self.node_id, self.canonical))

    @property
    def address(self) -> tuple[str, str]:
        """Normalised endpoint and canonical NodeId: what identifies the remote end."""
        return self._address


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
    _remote: Remote = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        remote = Remote(
            self.endpoint, self.node_id, self.ref.capability, self.role or "", self.canonical
        )
        object.__setattr__(self, "_remote", remote)

    @property
    def remote(self) -> Remote:
        """This capability as the remote end of someone else's wire."""
        return self._remote


@dataclass(frozen=True)
class Actual:
    """The wiring of the listed servers as discovered.

    Lookups by address and the consumers of each provider are indexed on first use
    (``cached_property``): a plant's cell has thousands of capabilities, and the planner
    asks these questions for each of them. A changed copy (``with_wires``) costs what
    changed, not the cell: it shares the address index, updates the consumers of the few
    providers concerned, and its ``wires`` is an overlay of the changes on the unchanged
    map (``Overlay``), folded into a new map now and then. The mappings given to an
    ``Actual`` are not copied: they must not change afterwards.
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
            index.setdefault((facts.remote.address[0], normalise_node_id(facts.node_id)), ref)
        return index

    @cached_property
    def _consumers(self) -> Mapping[Ref, frozenset[Ref]]:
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

    def resolve_address(self, address: tuple[str, str]) -> Ref | None:
        """The discovered capability at an address (normalised endpoint, NodeId); None if
        there is none."""
        return self._by_address.get(address)

    def consumers(self, provider: Ref) -> frozenset[Ref]:
        """The required capabilities whose listed wire points at ``provider``."""
        return self._consumers.get(provider, frozenset())

    def with_wires(self, ref: Ref, wires: tuple[Remote, ...]) -> Actual:
        """A copy in which ``ref`` lists ``wires``; it costs the change, not the cell."""
        changed = Actual(
            self.capabilities, _updated(self.wires, ref, wires), self.down, self.remembered
        )
        known = self.__dict__
        if "_by_address" in known:
            changed.__dict__["_by_address"] = known["_by_address"]
        if "_consumers" in known:
            changed.__dict__["_consumers"] = self._moved(ref, wires, known["_consumers"])
        return changed

    def _moved(
        self, ref: Ref, wires: tuple[Remote, ...], users: Mapping[Ref, frozenset[Ref]]
    ) -> Mapping[Ref, frozenset[Ref]]:
        """``users`` (the consumers index) once ``ref`` lists ``wires`` instead."""
        facts = self.capabilities.get(ref)
        if facts is None or facts.provided:
            return users  # only required capabilities are consumers
        before = {p for p in map(self.resolve, self.listed(ref)) if p is not None}
        after = {p for p in map(self.resolve, wires) if p is not None}
        for provider in before - after:
            users = _updated(users, provider, users.get(provider, frozenset()) - {ref})
        for provider in after - before:
            users = _updated(users, provider, users.get(provider, frozenset()) | {ref})
        return users

    def within(self, refs: Iterable[Ref]) -> Actual:
        """The capabilities and wires of ``refs`` alone (``down`` and ``remembered`` kept).

        Addresses resolve as in the whole cell (the index is shared): give ``refs`` closed
        under listed wires (a union of components, ``wired.model.keys``), and the view
        answers every question about them as the whole cell does. It costs ``refs``.
        """
        capabilities = {r: self.capabilities[r] for r in refs if r in self.capabilities}
        wires = {r: self.wires[r] for r in capabilities if r in self.wires}
        view = Actual(capabilities, wires, self.down, self.remembered)
        view.__dict__["_by_address"] = self._by_address
        return view


class Wiring(Protocol):
    """What a test of room and a model of calls read: an ``Actual``, or a ``Draft`` of one."""

    @property
    def capabilities(self) -> Mapping[Ref, Facts]: ...

    def listed(self, ref: Ref) -> tuple[Remote, ...]: ...

    def resolve(self, remote: Remote) -> Ref | None: ...

    def consumers(self, provider: Ref) -> frozenset[Ref]: ...


class Draft:
    """The wiring of an ``Actual`` changed in place, for one owner that makes many changes
    in a row and keeps no state in between (the planner ordering its calls): each change
    costs O(1) and its consumers, whatever the size of the cell. The ``Actual`` is not
    changed."""

    def __init__(self, actual: Actual) -> None:
        self._actual = actual
        self._wires: dict[Ref, tuple[Remote, ...]] = {}
        self._users: dict[Ref, frozenset[Ref]] = {}

    @property
    def capabilities(self) -> Mapping[Ref, Facts]:
        """The capabilities of the ``Actual`` (a draft changes wires only)."""
        return self._actual.capabilities

    def listed(self, ref: Ref) -> tuple[Remote, ...]:
        """The wires ``ref`` lists now."""
        if ref in self._wires:
            return self._wires[ref]
        return self._actual.listed(ref)

    def resolve(self, remote: Remote) -> Ref | None:
        """As ``Actual.resolve``."""
        return self._actual.resolve(remote)

    def consumers(self, provider: Ref) -> frozenset[Ref]:
        """The required capabilities listing ``provider`` now."""
        if provider in self._users:
            return self._users[provider]
        return self._actual.consumers(provider)

    def set_wires(self, ref: Ref, wires: tuple[Remote, ...]) -> None:
        """``ref`` lists ``wires`` from now on."""
        facts = self.capabilities.get(ref)
        if facts is not None and not facts.provided:
            before = {p for p in map(self.resolve, self.listed(ref)) if p is not None}
            after = {p for p in map(self.resolve, wires) if p is not None}
            for provider in before - after:
                self._users[provider] = self.consumers(provider) - {ref}
            for provider in after - before:
                self._users[provider] = self.consumers(provider) | {ref}
        self._wires[ref] = wires

    def to_actual(self) -> Actual:
        """An ``Actual`` with the draft's changes (it costs the changes, not the cell)."""
        actual = self._actual
        if not self._wires:
            return actual
        changed = Actual(
            actual.capabilities,
            _updated_many(actual.wires, self._wires),
            actual.down,
            actual.remembered,
        )
        known = actual.__dict__
        if "_by_address" in known:
            changed.__dict__["_by_address"] = known["_by_address"]
        if "_consumers" in known:
            changed.__dict__["_consumers"] = _updated_many(known["_consumers"], self._users)
        return changed


class Overlay(Mapping[K, V]):
    """An unchanging map with a few changes laid over it: a persistent map for ``Actual``.

    ``updated`` copies only the changes; when they grow past the square root of the map
    they are folded into a plain map, so an update costs O(sqrt(n)) at worst, amortised.
    Iteration is in the order ``{**base, **changes}`` would give.
    """

    __slots__ = ("_added", "_base", "_changes")

    def __init__(self, base: Mapping[K, V], changes: Mapping[K, V], added: int = 0) -> None:
        self._base = base
        self._changes = changes
        self._added = added
        """How many keys of ``changes`` are not in ``base``."""

    def __getitem__(self, key: K) -> V:
        if key in self._changes:
            return self._changes[key]
        return self._base[key]

    def get(self, key: K, default: V | None = None) -> V | None:  # type: ignore[override]
        if key in self._changes:
            return self._changes[key]
        return self._base.get(key, default)

    def __contains__(self, key: object) -> bool:
        return key in self._changes or key in self._base

    def __iter__(self) -> Iterator[K]:
        yield from self._base
        yield from (key for key in self._changes if key not in self._base)

    def __len__(self) -> int:
        return len(self._base) + self._added

    def __repr__(self) -> str:
        return repr(dict(self.items()))

    def updated(self, key: K, value: V) -> Mapping[K, V]:
        """A copy with ``key`` mapped to ``value`` (a plain map when the changes are folded)."""
        changes = {**self._changes, key: value}
        if len(changes) > _FOLD_AT and len(changes) ** 2 > len(self._base):
            return {**self._base, **changes}
        added = self._added + (key not in self._changes and key not in self._base)
        return Overlay(self._base, changes, added)


_FOLD_AT = 16
"""Changes an ``Overlay`` keeps unfolded whatever the size of its base."""


def _updated_many(mapping: Mapping[K, V], changes: Mapping[K, V]) -> Mapping[K, V]:
    if not changes:
        return mapping
    if isinstance(mapping, Overlay):
        base, changes = mapping._base, {**mapping._changes, **changes}
    else:
        base = mapping
    if len(changes) > _FOLD_AT and len(changes) ** 2 > len(base):
        return {**base, **changes}
    return Overlay(base, dict(changes), sum(1 for key in changes if key not in base))


def _updated(mapping: Mapping[K, V], key: K, value: V) -> Mapping[K, V]:
    if isinstance(mapping, Overlay):
        return mapping.updated(key, value)
    return Overlay(mapping, {key: value}, int(key not in mapping))


@dataclass(frozen=True, slots=True)
class ServerWiring:
    """One server's share of the wiring: its capabilities, their wires and their addresses.

    The wiring of a cell is the union of its servers' shares (``actual_from_shares``), so a
    controller that keeps each server's share rebuilds only the share of a server that
    changed. A share depends on the server's scan and on the namespace arrays of the
    endpoints in ``depends`` (its own, and those its wires point into: a wire's remote
    NodeId is read through the remote server's array).
    """

    capabilities: Mapping[Ref, Facts]
    wires: Mapping[Ref, tuple[Remote, ...]]
    depends: Mapping[str, tuple[str, ...]]
    """Each normalised endpoint whose namespace array was read, to the array as read."""
    addresses: Mapping[tuple[str, str], Ref]
    """The canonical address of each capability (the first capability of an address wins)."""
    texts: Mapping[tuple[str, str], Ref]
    """Each capability's address as discovered (endpoint and NodeId text): a wire into a
    server that is down (its namespace array unknown) still finds it."""


def server_wiring(
    name: str, endpoint: str, actors: Iterable[Actor], namespaces: Mapping[str, tuple[str, ...]]
) -> ServerWiring:
    """The share of the server ``name`` at ``endpoint`` (reachable, with these actors);
    ``namespaces``: each server's array, by normalised endpoint."""
    capabilities: dict[Ref, Facts] = {}
    wires: dict[Ref, tuple[Remote, ...]] = {}
    read: dict[str, tuple[str, ...]] = {}

    def array(at: str) -> tuple[str, ...]:
        if at not in read:
            read[at] = namespaces.get(at, ())
        return read[at]

    for actor in actors:
        for ref, facts, listed in _capabilities(name, endpoint, actor, array):
            if ref not in capabilities:  # a duplicate Id is a finding of discovery
                capabilities[ref] = facts
                wires[ref] = listed
    addresses: dict[tuple[str, str], Ref] = {}
    texts: dict[tuple[str, str], Ref] = {}
    for ref, facts in capabilities.items():
        address = facts.remote.address
        addresses.setdefault(address, ref)
        texts.setdefault((address[0], normalise_node_id(facts.node_id)), ref)
    return ServerWiring(capabilities, wires, read, addresses, texts)


NO_SHARE = ServerWiring({}, {}, {}, {}, {})
"""The share of a server that does not answer (and is not remembered)."""


def actual_from_shares(
    shares: Iterable[ServerWiring], down: frozenset[str], remembered: frozenset[str]
) -> Actual:
    """The wiring of a cell from its servers' shares (in the cell's order), its address
    index built from theirs: it costs a copy of each share, no lookup of any wire."""
    parts = list(shares)
    capabilities: dict[Ref, Facts] = {}
    wires: dict[Ref, tuple[Remote, ...]] = {}
    by_address: dict[tuple[str, str], Ref] = {}
    for share in reversed(parts):  # earlier shares win an address, as ``setdefault`` would
        by_address.update(share.texts)
    for share in reversed(parts):  # a canonical address wins over any text
        by_address.update(share.addresses)
    for share in parts:  # shares are of different servers: no capability is in two
        capabilities.update(share.capabilities)
        wires.update(share.wires)
    actual = Actual(capabilities=capabilities, wires=wires, down=down, remembered=remembered)
    actual.__dict__["_by_address"] = by_address
    return actual


def actual_from_cell(cell: Cell, desired: Desired) -> Actual:
    """The ``Actual`` wiring of the servers ``desired`` lists, read off a discovered cell."""
    shares: list[ServerWiring] = []
    down: set[str] = set()
    seen: set[str] = set()
    namespaces = {normalise_endpoint(s.endpoint): s.namespaces for s in cell.servers}
    for server in cell.servers:
        name = desired.server_of(normalise_endpoint(server.endpoint))
        if name is None:
            continue
        seen.add(name)
        if not server.reachable:
            down.add(name)
            continue
        shares.append(server_wiring(name, server.endpoint, server.all_actors(), namespaces))
    down.update(name for name in desired.endpoints if name not in seen)
    return actual_from_shares(shares, frozenset(down), frozenset())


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


def recall(own: Actual | None, saved: Actual | None) -> Actual | None:
    """What to remember after loading a saved memory: ``saved`` for the servers it lists,
    ``own`` (this process's last view) for every other server.

    The saved memory holds only the servers that were down when it was written (by the
    previous leader, or by this process before a restart). Loading it must not drop what
    this process saw of the servers that were up: one of them may go down next, and its
    last-seen wires are then all that keeps its exclusive providers from a second consumer.
    For a server the saved memory lists, it wins: it was written by the member that made
    the calls (a call with no answer counted as maybe made).
    """
    if saved is None:
        return own
    if own is None:
        return saved
    listed = {ref.server for ref in saved.capabilities} | saved.down
    capabilities = {r: f for r, f in own.capabilities.items() if r.server not in listed}
    wires = {r: own.listed(r) for r in capabilities}
    capabilities.update(saved.capabilities)
    wires.update({r: saved.listed(r) for r in saved.capabilities})
    return Actual(
        capabilities=capabilities,
        wires=wires,
        down=frozenset(s for s in own.down if s not in listed) | saved.down,
        remembered=frozenset(s for s in own.remembered if s not in listed) | saved.remembered,
    )


def _address(endpoint: str, node_id: str, canonical: str) -> tuple[str, str]:
    return (normalise_endpoint(endpoint), canonical or normalise_node_id(node_id))


def _capabilities(
    name: str, endpoint: str, actor: Actor, namespaces: Callable[[str], tuple[str, ...]]
) -> Iterator[tuple[Ref, Facts, tuple[Remote, ...]]]:
    """The capabilities of ``actor``; ``namespaces``: a server's array, by normalised endpoint."""
    own = namespaces(normalise_endpoint(endpoint))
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
                    w.remote_node_id, namespaces(normalise_endpoint(w.remote_endpoint))
                ),
            )
            for w in capability.wires
            if w.remote_endpoint
        )
        yield ref, facts, listed
