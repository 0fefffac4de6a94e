"""The actor host: capabilities and Wiring endpoints on a vendor's own asyncua server.

A vendor attaches one ``ActorHost`` to its server, marks actors (any node) and declares
their required and provided capabilities, and enables the Wiring capability where the
actor can be rewired. The host then answers SetWiring / ClearWiring (and the prototype
dialect's SET_WIRING): it checks the remote end through the internal wiring client,
records the wire, persists all wirings atomically, shows them under ``Wirings`` and tells
the vendor's subsystem logic through the capability's callback. Calls on one capability
are serialised; persisted wirings are restored and re-validated on start.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import Awaitable, Callable, Collection, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from asyncua import Node, Server, ua

from wired.actor import markup, methods, restore
from wired.actor.access import UserDirectory, WiringAccessRule
from wired.actor.calls import CallLog
from wired.actor.definitions import CapabilityDefinition, DefinitionRegistry
from wired.actor.delay import WiringDelay
from wired.actor.remote import (
    ActiveWire,
    ClientSetup,
    LocalCapability,
    RemoteChecker,
)
from wired.actor.store import StoreIssue, WiringStore
from wired.actor.wire import (
    Refused,
    Wire,
    check_endpoint,
    check_node_id,
    normalise_endpoint,
)
from wired.contract import (
    CLEAR_WIRING_INPUTS,
    SET_WIRING_INPUTS,
    SET_WIRING_PROTOTYPE_INPUTS,
    SET_WIRING_PROTOTYPE_OUTPUTS,
    WIRING_TYPE_URI,
    Dialect,
    Native,
    Prototype,
    Refusal,
    TypeIds,
)

log = logging.getLogger(__name__)

STORE_FILE = "wirings.json"


@dataclass(frozen=True, slots=True)
class WiringChange:
    """What the subsystem logic is told after a capability's wires changed: all of them."""

    capability_id: str
    provided: bool
    wires: tuple[ActiveWire, ...]


OnChange = Callable[[WiringChange], Awaitable[None]]


class Capability:
    """One capability instance exposed by the host, with its current wires."""

    def __init__(
        self,
        *,
        capability_id: str,
        type_uri: str,
        provided: bool,
        role: str | None,
        max_wirings: int | None,
        dialect: Dialect,
        scope: object,
        nodes: markup.NativeNodes | markup.PrototypeNodes,
        on_change: OnChange | None,
    ) -> None:
        self.id = capability_id
        self.type = type_uri
        self.provided = provided
        self.role = role
        self.max_wirings = max_wirings
        self.dialect = dialect
        self.scope = scope
        self.nodes = nodes
        self.on_change = on_change
        self.wires: dict[tuple[str, str], ActiveWire] = {}
        self.lock = asyncio.Lock()

    @property
    def node_id(self) -> str:
        """The capability node's NodeId as a string: what a wire's RemoteNodeId names."""
        return str(self.nodes.capability.nodeid.to_string())

    @property
    def local(self) -> LocalCapability:
        """The facts the internal wiring client checks a remote against."""
        return LocalCapability(id=self.id, type=self.type, provided=self.provided)

    @property
    def single_wire(self) -> bool:
        """Whether a new wire replaces the old one (required; any prototype unit)."""
        return not self.provided or self.dialect is Dialect.PROTOTYPE

    def __repr__(self) -> str:
        side = "provided" if self.provided else "required"
        return f"<Capability {self.id} {side} {self.type} wires={len(self.wires)}>"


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
    ) -> Capability:
        """Declare a capability this actor requires (the client side of a wire)."""
        return await self.host._declare_native(
            self, capability_id, type_uri, False, role, implemented_by, None, on_change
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
    ) -> None:
        self.server = server
        self.ns = ns
        self.checker = checker
        self.store = store
        self.access = access
        self.capabilities: dict[str, Capability] = {}
        self.actors: list[Actor] = []
        self.issues: list[StoreIssue] = []
        self.calls = CallLog(server)
        """The last Wiring calls this server received, with the calling session."""
        self.wiring_delay = wiring_delay or WiringDelay()
        """A fault: how long Wiring calls wait before they are handled (normally 0)."""
        self._persist_lock = asyncio.Lock()
        self._revalidation: asyncio.Task[None] | None = None
        self._model_change: Any = None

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
        access = None
        if users is not None:
            access = WiringAccessRule(users)
            server.iserver.set_user_manager(users)
            tokens = [ua.UserNameIdentityToken]
            if users.allow_anonymous:
                tokens.append(ua.AnonymousIdentityToken)
            server.set_identity_tokens(tokens)
            # asyncua binds the ruleset into each endpoint's policy when the server starts.
            server.set_security_policy(server._security_policy, permission_ruleset=access)
        checker = RemoteChecker(
            definitions=DefinitionRegistry(definitions),
            timeout=check_timeout,
            allowed_endpoints=allowed_endpoints,
            client_setup=client_setup,
        )
        store = WiringStore(state_dir / STORE_FILE) if state_dir is not None else None
        host = cls(
            server, ns, checker=checker, store=store, access=access, wiring_delay=wiring_delay
        )
        # Clients learn of rewiring from the standard event, emitted by the Server object.
        generator = await server.get_event_generator(ua.ObjectIds.GeneralModelChangeEventType)
        # asyncua 2.1 leaves these unset or typed by DataType NodeId, which makes every
        # subscriber's event filter fail; give them a Variant type and empty values.
        generator.event.data_types["Changes"] = ua.VariantType.ExtensionObject
        generator.event.ConditionClassName = ua.LocalizedText("")
        generator.event.ConditionSubClassName = ua.LocalizedText("")
        host._model_change = generator
        return host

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
                methods.prototype_set_wiring(self, capability),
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
            methods.set_wiring(self, actor),
            SET_WIRING_INPUTS,
        )
        clear_method = await markup.add_method(
            nodes.capability,
            self.ns,
            base,
            Native.CLEAR_WIRING,
            methods.clear_wiring(self, actor),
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

    def _local(self, capability_id: str, scope: object | None) -> Capability:
        capability = self.capabilities.get(capability_id)
        if capability is None or (scope is not None and capability.scope is not scope):
            where = "this actor" if scope is not None else "this server"
            raise Refused(
                Refusal.INVALID_ARGUMENT, f"{capability_id!r} is not a capability of {where}", 0
            )
        return capability

    async def set_wiring(
        self, capability_id: str, wire: Wire, *, scope: object | None = None
    ) -> None:
        """Check ``wire``'s remote end, then record it on the capability; Refused if not."""
        capability = self._local(capability_id, scope)
        async with capability.lock:
            present = wire.key in capability.wires
            if (
                not capability.single_wire
                and not present
                and capability.max_wirings is not None
                and len(capability.wires) >= capability.max_wirings
            ):
                raise Refused(
                    Refusal.TOO_MANY_OPERATIONS,
                    f"{capability_id} already serves {len(capability.wires)} of at most"
                    f" {capability.max_wirings} consumers",
                    0,
                )
            remote = await self.checker.check(capability.local, wire)
            same = capability.wires.get(wire.key)
            unchanged = (
                same is not None
                and same.wire == wire
                and same.remote is not None
                and (not capability.single_wire or len(capability.wires) == 1)
            )
            if unchanged:
                return  # idempotent: nothing stored again, no model change announced
            active = ActiveWire(wire, remote)
            if capability.single_wire:
                wires = {wire.key: active}
            else:
                wires = {**capability.wires, wire.key: active}
            await self.commit(capability, wires)
        log.info(
            "wired %s to %s at %s", capability_id, wire.remote_capability_id, wire.remote_endpoint
        )

    async def clear_wiring(
        self,
        capability_id: str,
        endpoint: str = "",
        node_id: str = "",
        *,
        scope: object | None = None,
    ) -> None:
        """Remove the wire to ``endpoint``/``node_id``, or every wire when endpoint is empty."""
        capability = self._local(capability_id, scope)
        if endpoint:
            check_endpoint(endpoint, argument=1)
            check_node_id(node_id, argument=2)
        async with capability.lock:
            if endpoint:
                key = (normalise_endpoint(endpoint), node_id)
                wires = {k: v for k, v in capability.wires.items() if k != key}
            else:
                wires = {}
            if wires.keys() != capability.wires.keys():
                await self.commit(capability, wires)
        log.info("cleared %s %s", capability_id, endpoint or "(all wires)")

    async def commit(
        self, capability: Capability, wires: dict[tuple[str, str], ActiveWire]
    ) -> None:
        """Persist, then show, then tell the subsystem: in that order, under the lock."""
        await self.persist({capability.id: wires})
        await self.show(capability)
        await self.notify(capability)

    async def persist(
        self, changed: Mapping[str, Mapping[tuple[str, str], ActiveWire]] | None = None
    ) -> None:
        """Write every capability's wires, with ``changed`` applied, then apply ``changed``.

        Under one lock, so that concurrent commits on different capabilities never write a
        snapshot that misses another's change. A failed write changes nothing.
        """
        changed = changed or {}
        async with self._persist_lock:
            if self.store is not None:
                snapshot = {cid: list(c.wires.values()) for cid, c in self.capabilities.items()}
                for cid, wires in changed.items():
                    snapshot[cid] = list(wires.values())
                await asyncio.to_thread(
                    self.store.save, {cid: [a.wire for a in ws] for cid, ws in snapshot.items()}
                )
            for cid, wires in changed.items():
                self.capabilities[cid].wires = dict(wires)

    async def show(self, capability: Capability) -> None:
        rows = [
            (
                a.wire.remote_capability_id,
                a.wire.remote_endpoint,
                a.wire.remote_node_id,
                a.wire.remote_role,
            )
            for a in capability.wires.values()
        ]
        if isinstance(capability.nodes, markup.NativeNodes):
            await markup.replace_native_wires(
                self.server, self.ns, capability.nodes, capability.id, rows
            )
        else:
            await markup.write_prototype_wire(capability.nodes, rows[0] if rows else ("",) * 4)
        await self.announce(capability)

    async def announce(self, capability: Capability) -> None:
        """Emit a GeneralModelChangeEvent naming the capability whose wires changed."""
        if self._model_change is None:
            return
        change = ua.ModelChangeStructureDataType()
        change.Affected = capability.nodes.capability.nodeid
        change.AffectedType = ua.NodeId(TypeIds.CAPABILITY_TYPE, self.ns)
        change.Verb = 0x04 | 0x08  # references added and deleted: the wire list changed
        self._model_change.event.Changes = [change]
        self._model_change.event.Message = ua.LocalizedText(f"wirings of {capability.id} changed")
        try:
            await self._model_change.trigger()
        except Exception:  # an event nobody can receive must not undo a wire
            log.exception("could not announce the change of %s", capability.id)

    async def notify(self, capability: Capability) -> None:
        if capability.on_change is None:
            return
        change = WiringChange(capability.id, capability.provided, tuple(capability.wires.values()))
        try:
            await capability.on_change(change)
        except Exception:  # the vendor's logic failing must not undo a recorded wire
            log.exception("subsystem callback of %s failed", capability.id)

    # ------------------------------------------------------------------ lifecycle

    async def start(self) -> tuple[StoreIssue, ...]:
        """Restore persisted wirings, re-validating each; return what could not be used."""
        issues = await restore.restore(self)
        self.issues.extend(issues)
        if any(a.remote is None for c in self.capabilities.values() for a in c.wires.values()):
            self._revalidation = asyncio.create_task(restore.revalidate(self))
        return issues

    @property
    def store_path(self) -> Path:
        """The wirings file (a placeholder path when nothing persists)."""
        return self.store.path if self.store is not None else Path(STORE_FILE)

    async def stop(self) -> None:
        """Stop background re-validation and answer held calls BadShutdown.

        The vendor stops its server itself.
        """
        self.wiring_delay.abandon()
        task, self._revalidation = self._revalidation, None
        if task is not None:
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task


def _key(node: Node) -> str:
    """A NodeId-derived text usable inside a String NodeId."""
    identifier = node.nodeid
    return f"actor/{identifier.NamespaceIndex}/{identifier.Identifier}"
