"""Broken servers, one per MUST rule of docs/information-model.md that a kit case checks.

Each breaks one rule of the SDK station (tests/conformance/servers.py) or of the prototype
station, by subclassing ``ActorHost``, wrapping its internal wiring client, relinking a
Wiring method or rewriting a node after the SDK made it; ``wired.actor`` itself is never
changed. ``BROKEN`` (tests/conformance/test_broken_servers.py) lists them with their rules.

Several wrap the internal wiring client and let through, or answer otherwise, one of its
refusals, told apart by the reason it gives: a fixture's way to skip one step of IM-21
without copying the checker. The reasons are ``wired/actor/remote.py``'s own words.
"""

from __future__ import annotations

from collections.abc import Awaitable, Callable
from typing import Any

from asyncua import Client, Node, Server, ua

from tests.conformance.servers import Patch
from wired.actor import ActiveWire, ActorHost, Capability, RemoteCapability, Wire
from wired.actor.markup import NativeNodes, find_child, replace_native_wires
from wired.actor.methods import refusal_result, strings
from wired.actor.remote import LocalCapability
from wired.actor.wire import (
    Refused,
    check_endpoint,
    check_node_id,
    check_wire_arguments,
)
from wired.contract import SET_WIRING_INPUTS, Dialect, Native, Prototype, Refusal

Check = Callable[[LocalCapability, Wire], Awaitable[RemoteCapability]]

INCOMPATIBLE = "cannot use"
"""The checker's reason for a remote of an incompatible type (IM-21 step 11)."""
LACKS_MEMBER = "lacks the"
"""Its reason for a remote without a member of the type (step 12)."""
NOT_A_CAPABILITY = "is not a capability"
"""Its reason for a remote node that is no capability (step 8)."""
WRONG_SIGNATURE = "as its type states"
"""Its reason for a member of another signature than the definition's (step 12, IM-50)."""


def _accepted(local: LocalCapability, wire: Wire) -> RemoteCapability:
    return RemoteCapability(
        node_id=wire.remote_node_id,
        id=wire.remote_capability_id,
        type=local.type,
        provided=not local.provided,
        dialect=Dialect.NATIVE,
        members={},
    )


def _letting_through(check: Check, *, unless: Callable[[Refused], bool]) -> Check:
    """``check``, except that a refusal for which ``unless`` is false accepts the wire."""

    async def checked(local: LocalCapability, wire: Wire) -> RemoteCapability:
        try:
            return await check(local, wire)
        except Refused as refused:
            if unless(refused):
                raise
            return _accepted(local, wire)

    return checked


class _CheckerHost(ActorHost):
    """A host whose internal wiring client is wrapped by ``wrap`` once attached."""

    @staticmethod
    def wrap(check: Check) -> Check:
        return check

    @classmethod
    async def attach(cls, server: Server, **kwargs: Any) -> ActorHost:
        host = await super().attach(server, **kwargs)
        host.checker.check = cls.wrap(host.checker.check)  # type: ignore[method-assign,assignment]
        return host


class AnyTypeHost(_CheckerHost):
    """Accepts a remote of any type (IM-10, IM-44): compatibility is never refused."""

    @staticmethod
    def wrap(check: Check) -> Check:
        return _letting_through(check, unless=lambda r: INCOMPATIBLE not in r.message)


class RemoteUncheckedHost(_CheckerHost):
    """Lists a wire whatever its remote end is (IM-22), yet refuses one that lacks a member
    or has one of another signature."""

    @staticmethod
    def wrap(check: Check) -> Check:
        return _letting_through(
            check, unless=lambda r: LACKS_MEMBER in r.message or WRONG_SIGNATURE in r.message
        )


class MemberBlindHost(_CheckerHost):
    """Resolves no member (IM-23, IM-45): a remote without them is accepted."""

    @staticmethod
    def wrap(check: Check) -> Check:
        return _letting_through(check, unless=lambda r: LACKS_MEMBER not in r.message)


class SignatureBlindHost(_CheckerHost):
    """Resolves members by name and node class but never looks at their signatures (IM-50):
    a method of other arguments, a variable of another data type, is accepted."""

    @staticmethod
    def wrap(check: Check) -> Check:
        return _letting_through(check, unless=lambda r: WRONG_SIGNATURE not in r.message)


class AnyNodeHost(_CheckerHost):
    """Takes a remote node that is no capability of either dialect for one (IM-49)."""

    @staticmethod
    def wrap(check: Check) -> Check:
        return _letting_through(check, unless=lambda r: NOT_A_CAPABILITY not in r.message)


class TimeoutCodeHost(_CheckerHost):
    """Answers an unreachable remote with BadTimeout instead of BadCommunicationError (IM-27)."""

    @staticmethod
    def wrap(check: Check) -> Check:
        async def checked(local: LocalCapability, wire: Wire) -> RemoteCapability:
            try:
                return await check(local, wire)
            except Refused as refused:
                if refused.refusal is Refusal.COMMUNICATION_ERROR:
                    raise _TimedOut(refused.message) from None
                raise

        return checked


class _TimedOut(Refused):
    def __init__(self, message: str) -> None:
        super().__init__(Refusal.COMMUNICATION_ERROR, message, 2)

    @property
    def status(self) -> ua.StatusCode:
        return ua.StatusCode(ua.StatusCodes.BadTimeout)


class UnknownLocalHost(ActorHost):
    """Answers a LocalCapabilityId that is not this actor's with BadNodeIdUnknown (IM-19)."""

    async def set_wiring(
        self, capability_id: str, wire: Wire, *, scope: object | None = None
    ) -> None:
        try:
            await super().set_wiring(capability_id, wire, scope=scope)
        except Refused as refused:
            if refused.argument == 0 and refused.refusal is Refusal.INVALID_ARGUMENT:
                raise Refused(Refusal.NODE_ID_UNKNOWN, refused.message, 0) from None
            raise


class SwappedHost(ActorHost):
    """A required capability adds wires; a provided one without MaxWirings keeps only the
    last consumer (IM-14)."""

    async def commit(
        self, capability: Capability, wires: dict[tuple[str, str], ActiveWire]
    ) -> None:
        added = wires.keys() - capability.wires.keys()
        if not capability.provided and added:
            wires = {**capability.wires, **wires}
        elif capability.provided and capability.max_wirings is None and added:
            wires = {k: v for k, v in wires.items() if k in added}
        await super().commit(capability, wires)


class ReplacingProviderHost(ActorHost):
    """A provided capability without MaxWirings keeps only its last consumer, and the same
    wire set again is refused (IM-26)."""

    async def set_wiring(
        self, capability_id: str, wire: Wire, *, scope: object | None = None
    ) -> None:
        capability = self.capabilities.get(capability_id)
        same = capability.wires.get(wire.key) if capability is not None else None
        if (
            capability is not None
            and capability.provided
            and same is not None
            and same.wire == wire
        ):
            raise Refused(Refusal.INVALID_ARGUMENT, "that wire is already listed", 0)
        await super().set_wiring(capability_id, wire, scope=scope)

    async def commit(
        self, capability: Capability, wires: dict[tuple[str, str], ActiveWire]
    ) -> None:
        added = wires.keys() - capability.wires.keys()
        if capability.provided and capability.max_wirings is None and added:
            wires = {k: v for k, v in wires.items() if k in added}
        await super().commit(capability, wires)


class MislistingHost(ActorHost):
    """A wire added beside one already listed is shown with its RemoteCapabilityId in lower
    case, until the next change rewrites the list (IM-13)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.shown: dict[str, set[tuple[str, str]]] = {}

    async def show(self, capability: Capability) -> None:
        before = self.shown.get(capability.id, set())
        rows = []
        for key, active in capability.wires.items():
            wire = active.wire
            wrong = bool(before) and key not in before
            remote_id = wire.remote_capability_id.lower() if wrong else wire.remote_capability_id
            rows.append((remote_id, wire.remote_endpoint, wire.remote_node_id, wire.remote_role))
        self.shown[capability.id] = set(capability.wires)
        assert isinstance(capability.nodes, NativeNodes)
        await replace_native_wires(self.server, self.ns, capability.nodes, capability.id, rows)
        await self.announce(capability)


class ClearConnectsHost(ActorHost):
    """ClearWiring of one wire first connects to its remote, and refuses when it cannot
    (IM-31: it never connects)."""

    async def clear_wiring(
        self,
        capability_id: str,
        endpoint: str = "",
        node_id: str = "",
        *,
        scope: object | None = None,
    ) -> None:
        if endpoint:
            client = Client(endpoint, timeout=2)
            try:
                await client.connect()
            except Exception:
                raise Refused(Refusal.COMMUNICATION_ERROR, f"cannot reach {endpoint}", 1) from None
            await client.disconnect()
        await super().clear_wiring(capability_id, endpoint, node_id, scope=scope)


class ClearsAllOnMatchHost(ActorHost):
    """ClearWiring compares the endpoint as it was first written, not in its normal form,
    and a wire it matches takes every other wire of the capability with it (IM-32)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.written: dict[tuple[str, str], str] = {}

    async def set_wiring(
        self, capability_id: str, wire: Wire, *, scope: object | None = None
    ) -> None:
        await super().set_wiring(capability_id, wire, scope=scope)
        self.written.setdefault(wire.key, wire.remote_endpoint)

    async def clear_wiring(
        self,
        capability_id: str,
        endpoint: str = "",
        node_id: str = "",
        *,
        scope: object | None = None,
    ) -> None:
        capability = self.capabilities.get(capability_id)
        if endpoint and capability is not None:
            matched = [k for k in capability.wires if self.written.get(k) == endpoint]
            if not any(k[1] == node_id for k in matched):
                return
            endpoint = node_id = ""
        if capability is not None:
            for key in capability.wires:
                self.written.pop(key, None)
        await super().clear_wiring(capability_id, endpoint, node_id, scope=scope)


class ClearsOneHost(ActorHost):
    """ClearWiring with an empty RemoteEndpoint removes only the first wire listed (IM-33)."""

    async def clear_wiring(
        self,
        capability_id: str,
        endpoint: str = "",
        node_id: str = "",
        *,
        scope: object | None = None,
    ) -> None:
        capability = self.capabilities.get(capability_id)
        if not endpoint and capability is not None and len(capability.wires) > 1:
            endpoint, node_id = next(iter(capability.wires))
        await super().clear_wiring(capability_id, endpoint, node_id, scope=scope)


class ForgetfulHost(ActorHost):
    """Keeps its wires in memory only: a restart loses them (IM-41)."""

    @classmethod
    async def attach(cls, server: Server, **kwargs: Any) -> ActorHost:
        host = await super().attach(server, **kwargs)
        host.book.store = None
        return host


async def lists_refused(host: ActorHost, actor: Any) -> None:
    """Relink SetWiring: the wire of a refused call is listed anyway, on the capability named
    or else on the actor's first one, and the refusal answered as it should be (IM-24)."""
    first = next(iter(actor.capabilities.values()))

    async def handler(parent: ua.NodeId, *args: ua.Variant) -> Any:
        try:
            values = strings(args, len(SET_WIRING_INPUTS))
        except Refused as refused:
            return refusal_result(refused, len(SET_WIRING_INPUTS))
        local_id, remote_id, endpoint, node_id, role = values
        try:
            await host.set_wiring(local_id, _wire(remote_id, endpoint, node_id, role), scope=actor)
        except Refused as refused:
            capability = actor.capabilities.get(local_id, first)
            wire = Wire(remote_id or "?", endpoint, node_id, role)
            wires = {**capability.wires, wire.key: ActiveWire(wire, None)}
            if not capability.provided:
                wires = {wire.key: ActiveWire(wire, None)}
            await host.commit(capability, wires)
            return refusal_result(refused, len(SET_WIRING_INPUTS))
        return []

    _relink(host, actor, handler)


def _wire(remote_id: str, endpoint: str, node_id: str, role: str) -> Wire:
    return check_wire_arguments(remote_id, endpoint, node_id, role)


def _relink(host: ActorHost, actor: Any, handler: Callable[..., Awaitable[Any]]) -> None:
    method = host.server.get_node(
        ua.NodeId.from_string(f"{actor.wiring.node_id}/{Native.SET_WIRING}")
    )
    host.server.link_method(method, handler)


async def connects_first(host: ActorHost, actor: Any) -> None:
    """Relink SetWiring: it connects to the endpoint before it parses RemoteNodeId (IM-21)."""

    async def handler(parent: ua.NodeId, *args: ua.Variant) -> Any:
        try:
            local_id, remote_id, endpoint, node_id, role = strings(args, len(SET_WIRING_INPUTS))
            if not remote_id:
                raise Refused(Refusal.INVALID_ARGUMENT, "remote capability id is empty", 1)
            check_endpoint(endpoint, argument=2)
            client = Client(endpoint, timeout=2)
            try:
                await client.connect()
            except Exception:
                raise Refused(Refusal.COMMUNICATION_ERROR, f"cannot reach {endpoint}", 2) from None
            await client.disconnect()
            check_node_id(node_id, argument=3)
            await host.set_wiring(local_id, Wire(remote_id, endpoint, node_id, role), scope=actor)
        except Refused as refused:
            return refusal_result(refused, len(SET_WIRING_INPUTS))
        return []

    _relink(host, actor, handler)


async def raises_type_mismatch(host: ActorHost, actor: Any) -> None:
    """Relink SetWiring: an incompatible type is *raised* as UaStatusCodeError, which asyncua
    answers with BadUnexpectedError (IM-30); other refusals are returned as they should be."""

    async def handler(parent: ua.NodeId, *args: ua.Variant) -> Any:
        try:
            local_id, *remote = strings(args, len(SET_WIRING_INPUTS))
            await host.set_wiring(local_id, _wire(*remote), scope=actor)
        except Refused as refused:
            if INCOMPATIBLE in refused.message:
                raise ua.UaStatusCodeError(ua.StatusCodes.BadTypeMismatch) from None
            return refusal_result(refused, len(SET_WIRING_INPUTS))
        return []

    _relink(host, actor, handler)


async def _child(node: Node, name: str) -> Node:
    found = await find_child(node, name)
    assert found is not None, f"{node} has no child {name}"
    return found


def _nodes(host: ActorHost, capability_id: str) -> NativeNodes:
    nodes = host.capabilities[capability_id].nodes
    assert isinstance(nodes, NativeNodes)
    return nodes


async def _replace_property(host: ActorHost, parent: Node, name: str, value: ua.Variant) -> None:
    old = await find_child(parent, name)
    if old is not None:
        await host.server.delete_nodes([old], recursive=True)
    where = f"broken/{parent.nodeid.Identifier}/{name}"
    await parent.add_property(ua.NodeId(where, host.ns), ua.QualifiedName(name, host.ns), value)


async def methods_organized(host: ActorHost, actor: Any) -> None:
    """SetWiring and ClearWiring hang under the Wiring capability by Organizes (IM-3)."""
    wiring = actor.wiring.nodes.capability
    for name in (Native.SET_WIRING, Native.CLEAR_WIRING):
        method = await _child(wiring, name)
        await wiring.delete_reference(method, ua.ObjectIds.HasComponent)
        await wiring.add_reference(method, ua.ObjectIds.Organizes)


async def no_wirings_folder(host: ActorHost, actor: Any) -> None:
    """The conveyor's Transport has no Wirings folder (IM-4)."""
    await host.server.delete_nodes([_nodes(host, "Transport").wirings], recursive=True)


async def duplicate_id(host: ActorHost, actor: Any) -> None:
    """The conveyor's Transport says its Id is ``Wiring``, the station's Wiring capability's
    (IM-5)."""
    node = await _child(_nodes(host, "Transport").capability, Native.ID)
    await node.write_value(ua.Variant(actor.wiring.id, ua.VariantType.String))


async def implemented_by_unknown(host: ActorHost, actor: Any) -> None:
    """ToolServer's ImplementedBy names a node the server does not have (IM-8)."""
    node = await _child(_nodes(host, "ToolServer").capability, Native.IMPLEMENTED_BY)
    listed = list(await node.read_value())
    missing = ua.NodeId("Station/NoSuchMember", listed[0].NamespaceIndex)
    await node.write_value(ua.Variant([*listed, missing], ua.VariantType.NodeId))


async def max_wirings_int32(host: ActorHost, actor: Any) -> None:
    """ToolServer's MaxWirings is an Int32, not a UInt32 (IM-9)."""
    capability = _nodes(host, "ToolServer").capability
    await _replace_property(
        host, capability, Native.MAX_WIRINGS, ua.Variant(2, ua.VariantType.Int32)
    )


async def max_wirings_on_required(host: ActorHost, actor: Any) -> None:
    """The station's required GripperClient declares MaxWirings (IM-37); the kit tests
    write.max-wirings on the provided ToolServer all the same."""
    capability = _nodes(host, "GripperClient").capability
    await _replace_property(
        host, capability, Native.MAX_WIRINGS, ua.Variant(1, ua.VariantType.UInt32)
    )


def malformed_wire(remote: str) -> Patch:
    """The conveyor's Transport lists a wire whose RemoteRole is an Int32 and whose
    RemoteNodeId is no node of the server it points at, ``remote`` (IM-12)."""

    async def patch(host: ActorHost, actor: Any) -> None:
        folder = _nodes(host, "Transport").wirings
        wire = await folder.add_object(ua.NodeId("broken/Transport/wire", host.ns), "Wiring1")
        for name, value in (
            (Native.REMOTE_CAPABILITY_ID, ua.Variant("GripServer", ua.VariantType.String)),
            (Native.REMOTE_ENDPOINT, ua.Variant(remote, ua.VariantType.String)),
            (Native.REMOTE_NODE_ID, ua.Variant("ns=2;s=NoSuchCapability", ua.VariantType.String)),
            (Native.REMOTE_ROLE, ua.Variant(0, ua.VariantType.Int32)),
        ):
            await _replace_property(host, wire, name, value)

    return patch


async def wiring_not_provided(host: ActorHost, actor: Any) -> None:
    """The station's Wiring capability has Provided = false (IM-17)."""
    node = await _child(actor.wiring.nodes.capability, Native.PROVIDED)
    await node.write_value(ua.Variant(False, ua.VariantType.Boolean))


async def no_clear_wiring(host: ActorHost, actor: Any) -> None:
    """The station's Wiring capability has no ClearWiring (IM-18); its ImplementedBy names
    SetWiring only."""
    wiring = actor.wiring.nodes.capability
    method = await _child(wiring, Native.CLEAR_WIRING)
    await host.server.delete_nodes([method], recursive=True)
    implemented = await _child(wiring, Native.IMPLEMENTED_BY)
    setter = await _child(wiring, Native.SET_WIRING)
    await implemented.write_value(ua.Variant([setter.nodeid], ua.VariantType.NodeId))


async def no_event_notifier(host: ActorHost, actor: Any) -> None:
    """The Server object says it has no events to subscribe to (EventNotifier 0, IM-39)."""
    await host.server.nodes.server.write_attribute(
        ua.AttributeIds.EventNotifier, ua.DataValue(ua.Variant(0, ua.VariantType.Byte))
    )


async def prototype_malformed(host: ActorHost, units: dict[str, Node]) -> None:
    """Offer's ROLE is ``Server`` and its WIRING_INFO lists a wire with an Int32 REMOTE_ROLE
    (IM-47)."""
    offer = units["Offer"]
    folder = await _child(offer, Prototype.CAPABILITIES)
    capability = await _child(folder, Prototype.CAPABILITY)
    role = await _child(capability, Prototype.ROLE)
    await role.write_value(ua.Variant("Server", ua.VariantType.String))
    info = await _child(offer, Prototype.WIRING_INFO)
    for name, value in (
        (Prototype.REMOTE_CAPABILITY_ID, ua.Variant("LOADER_CLIENT", ua.VariantType.String)),
        (Prototype.REMOTE_ENDPOINT, ua.Variant("opc.tcp://127.0.0.1:1", ua.VariantType.String)),
        (Prototype.REMOTE_NODE_ID, ua.Variant("ns=2;s=Loader", ua.VariantType.String)),
    ):
        await (await _child(info, name)).write_value(value)
    old = await _child(info, Prototype.REMOTE_ROLE)
    await host.server.delete_nodes([old], recursive=True)
    await info.add_variable(
        ua.NodeId("broken/Offer/REMOTE_ROLE", host.ns),
        ua.QualifiedName(Prototype.REMOTE_ROLE, host.ns),
        ua.Variant(0, ua.VariantType.Int32),
    )


async def prototype_says_replaced(host: ActorHost, units: dict[str, Node]) -> None:
    """Loader's SET_WIRING rewires as it should but answers ``Wiring replaced`` whenever the
    unit had a wire (IM-48: any text but ``Wiring completed`` is a refusal)."""
    capability = host.capabilities["LOADER_CLIENT"]
    loader = units["Loader"]

    async def handler(parent: ua.NodeId, *args: ua.Variant) -> Any:
        had = bool(capability.wires)
        try:
            local_id, *remote = strings(args, len(SET_WIRING_INPUTS))
            if local_id != capability.id:
                raise Refused(Refusal.INVALID_ARGUMENT, f"{local_id!r} is not this unit's", 0)
            if remote[1] == "":
                await host.clear_wiring(capability.id, scope=loader)
            else:
                await host.set_wiring(capability.id, _wire(*remote))
        except Refused as refused:
            return [ua.Variant(str(refused), ua.VariantType.String)]
        text = "Wiring replaced" if had else Prototype.WIRING_COMPLETED
        return [ua.Variant(text, ua.VariantType.String)]

    method = host.server.get_node(
        ua.NodeId.from_string(f"ns={host.ns};s=prototype/{capability.id}/{Prototype.SET_WIRING}")
    )
    host.server.link_method(method, handler)
