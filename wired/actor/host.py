"""The actor host: capabilities and Wiring endpoints on a vendor's own asyncua server.

A vendor attaches one ``ActorHost`` to its server, marks actors (any node) and declares
their required and provided capabilities, and enables the Wiring capability where the
actor can be rewired. The host adds their nodes (``markup``) and the Wiring methods
(``methods``), and keeps them in its wiring book (``book``), which answers SetWiring /
ClearWiring (and the prototype dialect's SET_WIRING): it checks the remote end, records
the wire, persists all wirings atomically, has it shown under ``Wirings`` (``publishing``)
and tells the vendor's subsystem logic through the capability's callback. Persisted
wirings are restored and re-validated on start.
"""

from __future__ import annotations

from collections.abc import Collection, Iterable, Mapping, Sequence
from pathlib import Path

from asyncua import Node, Server, ua

from wired.actor import markup, methods
from wired.actor.access import UserDirectory, WiringAccessRule, require_users
from wired.actor.book import WiringBook
from wired.actor.calls import CallLog
from wired.actor.capability import Capability, OnChange
from wired.actor.definitions import CapabilityDefinition, DefinitionRegistry
from wired.actor.delay import WiringDelay
from wired.actor.publishing import Publisher
from wired.actor.remote import ActiveWire, ClientSetup, RemoteChecker
from wired.actor.resolved import add_resolved
from wired.actor.store import StoreIssue, WiringStore
from wired.actor.wire import Wire
from wired.contract import (
    CLEAR_WIRING_INPUTS,
    SET_WIRING_INPUTS,
    SET_WIRING_PROTOTYPE_INPUTS,
    SET_WIRING_PROTOTYPE_OUTPUTS,
    WIRING_TYPE_URI,
    Dialect,
    Native,
    Prototype,
    TypeIds,
)

STORE_FILE = "wirings.json"


class Actor:
    """A node of the vendor's node set marked as an actor by its ``Capabilities`` folder."""

    def __init__(self, host: ActorHost, node: Node, folder: Node) -> None:
        self.host = host
        self.node = node
        self.folder = folder
        self.capabilities: dict[str, Capability] = {}
        self.wiring: Capability | None = None

    async def require(
        self,
        capability_id: str,
        type_uri: str,
        *,
        role: str | None = None,
        implemented_by: Sequence[Node | ua.NodeId] = (),
        on_change: OnChange | None = None,
        publish_resolved: bool = False,
    ) -> Capability:
        """Declare a capability this actor requires (the client side of a wire).

        ``publish_resolved``: write its wire's endpoint and the NodeId of each member it
        resolved into variables under ``Resolved``, for logic that is not Python
        (``wired.actor.resolved``; its type's definition names the members).
        """
        return await self.host._declare_native(
            self,
            capability_id,
            type_uri,
            False,
            role,
            implemented_by,
            None,
            on_change,
            publish_resolved=publish_resolved,
        )

    async def provide(
        self,
        capability_id: str,
        type_uri: str,
        *,
        role: str | None = None,
        implemented_by: Sequence[Node | ua.NodeId] = (),
        max_wirings: int | None = None,
        on_change: OnChange | None = None,
    ) -> Capability:
        """Declare a capability this actor provides; ``max_wirings=1`` makes it exclusive."""
        if max_wirings is not None and max_wirings < 1:
            raise ValueError("max_wirings must be at least 1 (None means unlimited)")
        return await self.host._declare_native(
            self, capability_id, type_uri, True, role, implemented_by, max_wirings, on_change
        )

    async def enable_wiring(self, capability_id: str = "Wiring") -> Capability:
        """Expose the Wiring capability with SetWiring and ClearWiring for this actor."""
        if self.wiring is not None:
            raise ValueError("wiring is already enabled on this actor")
        self.wiring = await self.host._declare_wiring(self, capability_id)
        return self.wiring


class ActorHost:
    """Everything the SDK adds to one vendor server. Build it with ``ActorHost.attach``."""

    def __init__(
        self,
        server: Server,
        ns: int,
        *,
        checker: RemoteChecker,
        store: WiringStore | None,
        access: WiringAccessRule | None,
        wiring_delay: WiringDelay | None = None,
        publisher: Publisher | None = None,
    ) -> None:
        self.server = server
        self.ns = ns
        self.access = access
        self.publisher = publisher or Publisher(server, ns, None)
        """Shows wires in the address space and announces each change."""
        self.book = WiringBook(
            checker=checker,
            store=store,
            steps=self,
            store_path=store.path if store is not None else Path(STORE_FILE),
        )
        """The capabilities and their wires: set, clear, commit, restore."""
        self.actors: list[Actor] = []
        self.issues: list[StoreIssue] = []
        self.calls = CallLog(server)
        """The last Wiring calls this server received, with the calling session."""
        self.wiring_delay = wiring_delay or WiringDelay()
        """A fault: how long Wiring calls wait before they are handled (normally 0)."""

    @classmethod
    async def attach(
        cls,
        server: Server,
        *,
        state_dir: Path | None = None,
        definitions: Iterable[CapabilityDefinition] = (),
        check_timeout: float = 2.0,
        allowed_endpoints: Collection[str] | None = None,
        client_setup: ClientSetup | None = None,
        users: UserDirectory | None = None,
        wiring_delay: WiringDelay | None = None,
    ) -> ActorHost:
        """Prepare ``server`` (initialised, not yet started) for capabilities and wiring.

        ``state_dir``: where wirings persist (None: they do not survive a restart).
        ``allowed_endpoints``: the only endpoints the internal wiring client may contact.
        ``client_setup``: security and user for the internal wiring client's sessions.
        ``users``: enable user authentication; only the wiring role may rewire.
        ``wiring_delay``: a fault for tests and simulators (wired/actor/delay.py), shared
        by the hosts a restarted server gets; None: a new one, with no delay.
        """
        ns = await markup.types_namespace(server)
        access = require_users(server, users) if users is not None else None
        checker = RemoteChecker(
            definitions=DefinitionRegistry(definitions),
            timeout=check_timeout,
            allowed_endpoints=allowed_endpoints,
            client_setup=client_setup,
        )
        store = WiringStore(state_dir / STORE_FILE) if state_dir is not None else None
        return cls(
            server,
            ns,
            checker=checker,
            store=store,
            access=access,
            wiring_delay=wiring_delay,
            publisher=await Publisher.on(server, ns),
        )

    @property
    def capabilities(self) -> dict[str, Capability]:
        """The declared capabilities (not the Wiring ones) by Id, with their wires."""
        return self.book.capabilities

    @property
    def checker(self) -> RemoteChecker:
        """The internal wiring client, which checks a wire's remote end."""
        return self.book.checker

    @property
    def store(self) -> WiringStore | None:
        """Where the wirings persist (None: they do not survive a restart)."""
        return self.book.store

    # ------------------------------------------------------------------ declaring

    async def actor(self, node: Node) -> Actor:
        """Mark ``node`` as an actor: give it a ``Capabilities`` folder."""
        key = _key(node)
        folder = await markup.capabilities_folder(self.ns, node, Native.CAPABILITIES, key)
        actor = Actor(self, node, folder)
        self.actors.append(actor)
        return actor

    async def prototype_unit(
        self,
        unit: Node,
        *,
        capability_id: str,
        type_uri: str,
        provided: bool,
        wiring: bool = True,
        on_change: OnChange | None = None,
    ) -> Capability:
        """Expose ``unit`` as a prototype-dialect functional unit with one capability."""
        self._reserve(capability_id)
        nodes = await markup.add_prototype_unit(
            self.ns, unit, capability_id=capability_id, type_uri=type_uri, provided=provided
        )
        capability = Capability(
            capability_id=capability_id,
            type_uri=type_uri,
            provided=provided,
            role=None,
            max_wirings=1,
            dialect=Dialect.PROTOTYPE,
            scope=unit,
            nodes=nodes,
            on_change=on_change,
        )
        self.capabilities[capability_id] = capability
        if wiring:
            base = ("prototype", capability_id)
            method = await markup.add_method(
                unit,
                self.ns,
                base,
                Prototype.SET_WIRING,
                methods.prototype_set_wiring(
                    self, capability_id, unit, calls=self.calls, delay=self.wiring_delay
                ),
                SET_WIRING_PROTOTYPE_INPUTS,
                SET_WIRING_PROTOTYPE_OUTPUTS,
            )
            self._guard(method)
        return capability

    async def _declare_native(
        self,
        actor: Actor,
        capability_id: str,
        type_uri: str,
        provided: bool,
        role: str | None,
        implemented_by: Sequence[Node | ua.NodeId],
        max_wirings: int | None,
        on_change: OnChange | None,
        *,
        publish_resolved: bool = False,
    ) -> Capability:
        self._reserve(capability_id)
        nodes = await markup.add_native_capability(
            self.server,
            self.ns,
            actor.folder,
            capability_id=capability_id,
            type_uri=type_uri,
            provided=provided,
            role=role,
            implemented_by=[
                item.nodeid if isinstance(item, Node) else item for item in implemented_by
            ],
            max_wirings=max_wirings,
        )
        resolved = None
        if publish_resolved:
            members = [m.browse_name for m in self.checker.definitions.members(type_uri)]
            resolved = await add_resolved(self.ns, nodes.capability, capability_id, members)
        capability = Capability(
            capability_id=capability_id,
            type_uri=type_uri,
            provided=provided,
            role=role,
            max_wirings=max_wirings,
            dialect=Dialect.NATIVE,
            scope=actor,
            nodes=nodes,
            on_change=on_change,
            resolved=resolved,
        )
        self.capabilities[capability_id] = capability
        actor.capabilities[capability_id] = capability
        return capability

    async def _declare_wiring(self, actor: Actor, capability_id: str) -> Capability:
        self._reserve(capability_id)
        nodes = await markup.add_native_capability(
            self.server,
            self.ns,
            actor.folder,
            capability_id=capability_id,
            type_uri=WIRING_TYPE_URI,
            provided=True,
            role=None,
            implemented_by=(),
            max_wirings=None,
            type_id=TypeIds.WIRING_CAPABILITY_TYPE,
        )
        base = ("capability", capability_id)
        set_method = await markup.add_method(
            nodes.capability,
            self.ns,
            base,
            Native.SET_WIRING,
            methods.set_wiring(self, actor, calls=self.calls, delay=self.wiring_delay),
            SET_WIRING_INPUTS,
        )
        clear_method = await markup.add_method(
            nodes.capability,
            self.ns,
            base,
            Native.CLEAR_WIRING,
            methods.clear_wiring(self, actor, calls=self.calls, delay=self.wiring_delay),
            CLEAR_WIRING_INPUTS,
        )
        await markup.add_property(
            nodes.capability,
            self.ns,
            base,
            Native.IMPLEMENTED_BY,
            [set_method.nodeid, clear_method.nodeid],
            ua.VariantType.NodeId,
        )
        self._guard(set_method, clear_method)
        # The Wiring capability is listed like any other, but is never itself wired.
        return Capability(
            capability_id=capability_id,
            type_uri=WIRING_TYPE_URI,
            provided=True,
            role=None,
            max_wirings=None,
            dialect=Dialect.NATIVE,
            scope=actor,
            nodes=nodes,
            on_change=None,
        )

    def _reserve(self, capability_id: str) -> None:
        if not capability_id:
            raise ValueError("a capability needs a non-empty Id")
        taken = {*self.capabilities, *(a.wiring.id for a in self.actors if a.wiring)}
        if capability_id in taken:
            raise ValueError(f"capability Id {capability_id!r} is already used on this server")

    def _guard(self, *methods: Node) -> None:
        if self.access is not None:
            self.access.guard(method.nodeid for method in methods)

    # ------------------------------------------------------------------ wiring

    def capability(self, capability_id: str) -> Capability:
        """The declared capability with this Id (KeyError if there is none)."""
        return self.capabilities[capability_id]

    async def set_wiring(
        self, capability_id: str, wire: Wire, *, scope: object | None = None
    ) -> None:
        """Check ``wire``'s remote end, then record it on the capability; Refused if not."""
        await self.book.set_wiring(capability_id, wire, scope=scope)

    async def clear_wiring(
        self,
        capability_id: str,
        endpoint: str = "",
        node_id: str = "",
        *,
        scope: object | None = None,
    ) -> None:
        """Remove the wire to ``endpoint``/``node_id``, or every wire when endpoint is empty."""
        await self.book.clear_wiring(capability_id, endpoint, node_id, scope=scope)

    # The steps of a change (book.Steps), each a method so that a subclass may change one
    # (the conformance kit's broken servers do): the book takes every step through here.

    async def commit(
        self, capability: Capability, wires: dict[tuple[str, str], ActiveWire]
    ) -> None:
        """Persist, then show, then tell the subsystem: in that order, under the lock."""
        await self.book.commit(capability, wires)

    async def persist(
        self, changed: Mapping[str, Mapping[tuple[str, str], ActiveWire]] | None = None
    ) -> None:
        """Write every capability's wires, with ``changed`` applied, then apply ``changed``."""
        await self.book.persist(changed)

    async def show(self, capability: Capability) -> None:
        """List the capability's wires in the address space, then announce the change."""
        await self.publisher.list_wires(capability)
        await self.announce(capability)

    async def announce(self, capability: Capability) -> None:
        """Emit a GeneralModelChangeEvent naming the capability whose wires changed."""
        await self.publisher.announce(capability)

    async def notify(self, capability: Capability) -> None:
        """Hand the capability's wires to the vendor's callback; its failure undoes nothing."""
        await self.book.notify(capability)

    # ------------------------------------------------------------------ lifecycle

    async def start(self) -> tuple[StoreIssue, ...]:
        """Restore persisted wirings, re-validating each; return what could not be used."""
        issues = await self.book.start()
        self.issues.extend(issues)
        return issues

    @property
    def store_path(self) -> Path:
        """The wirings file (a placeholder path when nothing persists)."""
        return self.book.store_path

    async def stop(self) -> None:
        """Stop background re-validation and answer held calls BadShutdown.

        The vendor stops its server itself.
        """
        self.wiring_delay.abandon()
        await self.book.stop()


def _key(node: Node) -> str:
    """A NodeId-derived text usable inside a String NodeId."""
    identifier = node.nodeid
    return f"actor/{identifier.NamespaceIndex}/{identifier.Identifier}"
