"""Servers the conformance kit is run against: an SDK station, broken variants, a prototype.

The station is built with the SDK only: a ``Station`` actor that requires a gripper,
provides picking (shared) and a tool (MaxWirings 2, members in ImplementedBy), with a
Wiring endpoint, beside a ``Conveyor`` actor; it persists its wires and can be
restarted on its port. Each broken variant changes one behaviour by subclassing or
patching the SDK host here, in the tests; ``wired.actor`` itself is never changed.
"""

from __future__ import annotations

import contextlib
from collections.abc import AsyncIterator, Awaitable, Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from asyncua import Node, Server, ua

from tests.integration.sdk_cell import GRIPPER_URI, PICK_URI, PUBLISHED_GRIPPER
from wired.actor import (
    ActiveWire,
    ActorHost,
    Capability,
    RemoteCapability,
    Wire,
    endpoint_url,
    new_server,
    stop_server,
)
from wired.actor.bootstrap import bound_port
from wired.actor.methods import strings
from wired.actor.remote import LocalCapability
from wired.actor.wire import Refused, check_wire_arguments, normalise_endpoint
from wired.contract import SET_WIRING_INPUTS, Dialect, Native, Refusal

TOOL_URI = "urn:example:capability:tool:1"
TRANSPORT_URI = "urn:example:capability:transport:1"

Patch = Callable[[ActorHost, Any], Awaitable[None]]
"""Changes a built host after its Wiring endpoint exists (host, the Station actor)."""


class UncheckedHost(ActorHost):
    """Lists any wire without contacting its remote end."""

    @classmethod
    async def attach(cls, server: Server, **kwargs: Any) -> ActorHost:
        host = await super().attach(server, **kwargs)

        async def accept(local: LocalCapability, wire: Wire) -> RemoteCapability:
            return RemoteCapability(
                node_id=wire.remote_node_id,
                id=wire.remote_capability_id,
                type=local.type,
                provided=not local.provided,
                dialect=Dialect.NATIVE,
                members={},
            )

        host.checker.check = accept  # type: ignore[method-assign]
        return host


class AddingHost(ActorHost):
    """Adds a second wire to a required capability instead of replacing the first."""

    async def commit(
        self, capability: Capability, wires: dict[tuple[str, str], ActiveWire]
    ) -> None:
        if not capability.provided and not wires.keys() <= capability.wires.keys():
            wires = {**capability.wires, **wires}
        await super().commit(capability, wires)


class UnlimitedHost(ActorHost):
    """Declares MaxWirings but serves any number of consumers."""

    async def set_wiring(
        self, capability_id: str, wire: Wire, *, scope: object | None = None
    ) -> None:
        capability = self.capabilities.get(capability_id)
        limit = capability.max_wirings if capability else None
        if capability is not None:
            capability.max_wirings = None
        try:
            await super().set_wiring(capability_id, wire, scope=scope)
        finally:
            if capability is not None:
                capability.max_wirings = limit


class SilentHost(ActorHost):
    """Emits no GeneralModelChangeEvent when wires change."""

    async def announce(self, capability: Capability) -> None:
        return None


class LiteralEndpointHost(ActorHost):
    """Keeps a wire's endpoint as first written, and ClearWiring compares it as written."""

    async def set_wiring(
        self, capability_id: str, wire: Wire, *, scope: object | None = None
    ) -> None:
        capability = self.capabilities.get(capability_id)
        same = capability.wires.get(wire.key) if capability is not None else None
        if same is not None and same.wire.remote_endpoint != wire.remote_endpoint:
            return
        await super().set_wiring(capability_id, wire, scope=scope)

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
            written = {w.wire.remote_endpoint for w in capability.wires.values()}
            if endpoint not in written:
                return
        await super().clear_wiring(capability_id, endpoint, node_id, scope=scope)


class StrictClearHost(ActorHost):
    """ClearWiring of a wire that is not listed is refused instead of answering Good."""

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
            keys = {(k[0], k[1]) for k in capability.wires}
            if (normalise_endpoint(endpoint), node_id) not in keys:
                raise Refused(Refusal.INVALID_ARGUMENT, "no such wire", 1)
        await super().clear_wiring(capability_id, endpoint, node_id, scope=scope)


class MismarkingHost(ActorHost):
    """Refuses as it should but marks the wrong argument in InputArgumentResults."""

    async def set_wiring(
        self, capability_id: str, wire: Wire, *, scope: object | None = None
    ) -> None:
        try:
            await super().set_wiring(capability_id, wire, scope=scope)
        except Refused as refused:
            wrong = 4 if refused.argument != 4 else 0
            raise Refused(refused.refusal, refused.message, wrong) from None


async def good_with_text(host: ActorHost, actor: Any) -> None:
    """SetWiring answers a refusal like the prototype: Good, with the error as text."""

    async def handler(parent: ua.NodeId, *args: ua.Variant) -> Any:
        try:
            local_id, *remote = strings(args, len(SET_WIRING_INPUTS))
            await host.set_wiring(local_id, check_wire_arguments(*remote), scope=actor)
        except Refused as refused:
            return [ua.Variant(str(refused), ua.VariantType.String)]
        return []

    method = host.server.get_node(
        ua.NodeId.from_string(f"{actor.wiring.node_id}/{Native.SET_WIRING}")
    )
    host.server.link_method(method, handler)


@dataclass
class Station:
    """A running station; ``restart`` stops it and starts it again on the same port."""

    state_dir: Path
    host_class: type[ActorHost] = ActorHost
    patch: Patch | None = None
    server: Server | None = None
    host: ActorHost | None = None
    url: str = ""

    async def start(self, port: int = 0) -> None:
        server = await new_server(name="station", port=port)
        host = await self.host_class.attach(
            server, state_dir=self.state_dir, definitions=[PUBLISHED_GRIPPER]
        )
        idx = await server.register_namespace("urn:example:station")
        station = await server.nodes.objects.add_object(ua.NodeId("Station", idx), "Station")
        tools = await station.add_object(ua.NodeId("Station/Tools", idx), "Tools")
        change = await tools.add_method(
            ua.NodeId("Station/Tools/Change", idx), "Change", _noop, [], []
        )
        actor = await host.actor(station)
        await actor.require("GripperClient", GRIPPER_URI, role="Default")
        await actor.provide("PickServer", PICK_URI)
        await actor.provide("ToolServer", TOOL_URI, implemented_by=[change], max_wirings=2)
        await actor.enable_wiring()
        conveyor = await station.add_object(ua.NodeId("Conveyor", idx), "Conveyor")
        belt = await host.actor(conveyor)
        await belt.require("Transport", TRANSPORT_URI)
        if self.patch is not None:
            await self.patch(host, actor)
        await server.start()
        await host.start()
        self.server, self.host, self.url = server, host, endpoint_url(server)

    async def stop(self) -> None:
        if self.host is not None:
            await self.host.stop()
        if self.server is not None:
            await stop_server(self.server)
        self.server = self.host = None

    async def restart(self) -> None:
        """Stop the server and start a new one on its port, from its state directory."""
        assert self.server is not None
        port = bound_port(self.server)
        await self.stop()
        await self.start(port)


async def _noop(parent: ua.NodeId) -> list[Any]:
    return []


@contextlib.asynccontextmanager
async def station(
    state_dir: Path, *, host_class: type[ActorHost] = ActorHost, patch: Patch | None = None
) -> AsyncIterator[Station]:
    """A started station (stopped on exit)."""
    running = Station(state_dir, host_class, patch)
    await running.start()
    try:
        yield running
    finally:
        await running.stop()


PrototypePatch = Callable[[ActorHost, dict[str, Node]], Awaitable[None]]
"""Changes the prototype station once built, before it starts (host, its units by name)."""


@contextlib.asynccontextmanager
async def prototype_station(*, patch: PrototypePatch | None = None) -> AsyncIterator[str]:
    """A server with two prototype units: Loader requires a gripper, Offer provides one."""
    server = await new_server(name="prototype")
    host = await ActorHost.attach(server, definitions=[PUBLISHED_GRIPPER])
    idx = await server.register_namespace("urn:example:prototype")
    loader = await server.nodes.objects.add_object(idx, "Loader")
    await host.prototype_unit(
        loader, capability_id="LOADER_CLIENT", type_uri=GRIPPER_URI, provided=False
    )
    offer = await server.nodes.objects.add_object(idx, "Offer")
    await offer.add_method(idx, "Grip", _noop, [], [])
    await offer.add_variable(idx, "Opened", True)
    await host.prototype_unit(
        offer, capability_id="OFFER_SERVER", type_uri=GRIPPER_URI, provided=True, wiring=False
    )
    if patch is not None:
        await patch(host, {"Loader": loader, "Offer": offer})
    await server.start()
    try:
        yield endpoint_url(server)
    finally:
        await host.stop()
        await stop_server(server)
