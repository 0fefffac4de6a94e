"""A robot and grippers on the *published* gripper type, for the signature and loose tests.

The robot knows ``urn:example:capability:gripper:1`` from its published file
(``Grip(Close: Boolean)`` with no outputs, ``Opened: Boolean``), so its internal wiring
client checks signatures (IM-50); each gripper is built with the members a test gives it.
Every server binds 127.0.0.1 port 0 and is stopped by the context that started it.
"""

from __future__ import annotations

from collections.abc import AsyncIterator, Sequence
from contextlib import asynccontextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from asyncua import Client, Server, ua

from tests.integration.sdk_cell import (
    GRIPPER_URI,
    PUBLISHED_GRIPPER,
    argument,
    call,
    listed_wires,
)
from wired.actor import (
    ActorHost,
    Capability,
    CapabilityDefinition,
    WiringChange,
    endpoint_url,
    new_server,
    stop_server,
)


@dataclass(frozen=True)
class Members:
    """How a gripper's Grip and Opened look; the defaults are the published type's."""

    grip_inputs: Sequence[ua.Argument] = (argument("Close", ua.ObjectIds.Boolean),)
    grip_outputs: Sequence[ua.Argument] = ()
    opened: ua.Variant = field(default_factory=lambda: ua.Variant(True, ua.VariantType.Boolean))
    opened_data_type: int | None = None
    """A DataType other than the value's (e.g. a subtype); None: the value's own."""


@dataclass
class TypedGripper:
    """A started gripper: where to wire it, and the NodeIds of its members."""

    url: str
    capability: Capability
    grip: str
    opened: str


@asynccontextmanager
async def typed_gripper(
    members: Members = Members(), *, implemented_by: bool = True, port: int = 0
) -> AsyncIterator[TypedGripper]:
    """A gripper providing GripServer with ``members`` (in ImplementedBy, or beside it).

    ``port``: 0 for any free one; a gripper started again on its old port is the same
    remote to wires stored elsewhere (its NodeIds are the same too).
    """
    server = await new_server(name="typed-gripper", port=port)
    host = await ActorHost.attach(server)
    idx = await server.register_namespace("urn:example:typed-gripper")
    device = await server.nodes.objects.add_object(idx, "Gripper")
    holder = await device.add_object(idx, "Mechanics") if implemented_by else device
    grip = await holder.add_method(
        idx, "Grip", _noop, list(members.grip_inputs), list(members.grip_outputs)
    )
    extra: dict[str, Any] = {}
    if members.opened_data_type is not None:
        extra["datatype"] = ua.NodeId(members.opened_data_type)
    opened = await holder.add_variable(idx, "Opened", members.opened, **extra)
    actor = await host.actor(device)
    capability = await actor.provide(
        "GripServer", GRIPPER_URI, implemented_by=[grip, opened] if implemented_by else ()
    )
    await server.start()
    try:
        yield TypedGripper(
            endpoint_url(server), capability, grip.nodeid.to_string(), opened.nodeid.to_string()
        )
    finally:
        await host.stop()
        await stop_server(server)


@dataclass
class TypedRobot:
    """A started robot whose GripperClient requires the published gripper type."""

    server: Server
    host: ActorHost
    gripper_client: Capability
    wiring: Capability
    url: str
    changes: list[WiringChange] = field(default_factory=list)


@asynccontextmanager
async def typed_robot(
    *,
    publish_resolved: bool = False,
    state_dir: Path | None = None,
    definitions: Sequence[CapabilityDefinition] = (PUBLISHED_GRIPPER,),
) -> AsyncIterator[TypedRobot]:
    """A robot requiring GripperClient (``publish_resolved`` as given), rewirable, restored."""
    server = await new_server(name="typed-robot")
    host = await ActorHost.attach(server, state_dir=state_dir, definitions=definitions)
    idx = await server.register_namespace("urn:example:typed-robot")
    actor = await host.actor(await server.nodes.objects.add_object(idx, "Robot"))
    changes: list[WiringChange] = []

    async def remember(change: WiringChange) -> None:
        changes.append(change)

    required = await actor.require(
        "GripperClient", GRIPPER_URI, on_change=remember, publish_resolved=publish_resolved
    )
    wiring = await actor.enable_wiring()
    await server.start()
    await host.start()
    try:
        yield TypedRobot(server, host, required, wiring, endpoint_url(server), changes)
    finally:
        await host.stop()
        await stop_server(server)


async def clear(client: Client, robot: TypedRobot) -> ua.CallMethodResult:
    """ClearWiring of every wire of the robot's GripperClient, through ``client``."""
    return await call(client, robot.wiring, "ClearWiring", "GripperClient", "", "")


async def wires_of(client: Client, robot: TypedRobot) -> list[dict[str, str]]:
    """The wires the robot's GripperClient lists, read through ``client``."""
    return await listed_wires(client, robot.gripper_client.node_id)


async def _noop(parent: ua.NodeId, *args: Any) -> list[Any]:
    return []
