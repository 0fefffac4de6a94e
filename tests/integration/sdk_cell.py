"""A two-server cell built with the SDK, shared by the SDK's integration tests.

A gripper server provides ``GripServer`` (exclusive); a robot server requires
``GripperClient`` and has a Wiring endpoint. Both run on 127.0.0.1 with port 0.
"""

from __future__ import annotations

from collections.abc import AsyncIterator, Sequence
from contextlib import asynccontextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

from asyncua import Client, Node, Server, ua

from wired.actor import (
    ActorHost,
    Capability,
    CapabilityDefinition,
    Member,
    MemberKind,
    UserDirectory,
    WiringChange,
    endpoint_url,
    new_server,
    stop_server,
)
from wired.actor.definitions import published_definition
from wired.actor.remote import ClientSetup
from wired.contract import Native

GRIPPER_URI = "urn:example:capability:gripper:1"
PICK_URI = "urn:example:capability:pick:1"
GRIPPER = CapabilityDefinition(
    GRIPPER_URI,
    members=(Member("Grip", MemberKind.METHOD), Member("Opened", MemberKind.VARIABLE)),
)
"""The gripper type as a vendor's own code may give it: members by name and node class."""
PUBLISHED_GRIPPER: CapabilityDefinition = published_definition(GRIPPER_URI)
"""The gripper type as wired publishes it: ``Grip(Close: Boolean)``, ``Opened: Boolean``,
whose signatures a robot knowing it checks (IM-50)."""


def argument(name: str, data_type: int) -> ua.Argument:
    """An OPC UA Argument description: ``name`` of the DataType ``ns=0;i=<data_type>``."""
    described = ua.Argument()
    described.Name = name
    described.DataType = ua.NodeId(data_type)
    described.ValueRank = -1
    return described


@dataclass
class Gripper:
    """The providing side."""

    server: Server
    host: ActorHost
    capability: Capability
    url: str


@dataclass
class Robot:
    """The requiring side, with its Wiring endpoint and what its subsystem was told."""

    server: Server
    host: ActorHost
    gripper_client: Capability
    pick: Capability
    wiring: Capability
    url: str
    changes: list[WiringChange] = field(default_factory=list)


@asynccontextmanager
async def gripper_server(
    *, port: int = 0, max_wirings: int | None = 1, server: Server | None = None
) -> AsyncIterator[Gripper]:
    """A started gripper server whose GripServer capability lists its members.

    ``server``: a new, not yet started server to build on (e.g. a secured one).
    """
    server = server or await new_server(name="gripper", port=port)
    host = await ActorHost.attach(server, definitions=[GRIPPER])
    idx = await server.register_namespace("urn:example:gripper")
    device = await server.nodes.objects.add_object(idx, "Gripper")
    mechanics = await device.add_object(idx, "Mechanics")
    close = [argument("Close", ua.ObjectIds.Boolean)]  # the published signature
    grip = await mechanics.add_method(idx, "Grip", _noop, close, [])
    opened = await mechanics.add_variable(idx, "Opened", True)
    actor = await host.actor(device)
    capability = await actor.provide(
        "GripServer",
        GRIPPER_URI,
        role="Default",
        implemented_by=[grip, opened],
        max_wirings=max_wirings,
    )
    await server.start()
    try:
        yield Gripper(server, host, capability, endpoint_url(server))
    finally:
        await host.stop()
        await stop_server(server)


@asynccontextmanager
async def robot_server(
    *,
    state_dir: Path | None = None,
    users: UserDirectory | None = None,
    allowed_endpoints: Sequence[str] | None = None,
    check_timeout: float = 2.0,
    port: int = 0,
    client_setup: ClientSetup | None = None,
    server: Server | None = None,
    definitions: Sequence[CapabilityDefinition] = (GRIPPER,),
) -> AsyncIterator[Robot]:
    """A started robot server: requires a gripper, provides picking, can be rewired.

    ``server``: a new, not yet started server to build on (e.g. a secured one);
    ``definitions``: the types its internal wiring client knows (``PUBLISHED_GRIPPER`` to
    check the gripper's signatures).
    """
    server = server or await new_server(name="robot", port=port)
    host = await ActorHost.attach(
        server,
        state_dir=state_dir,
        definitions=definitions,
        users=users,
        allowed_endpoints=allowed_endpoints,
        check_timeout=check_timeout,
        client_setup=client_setup,
    )
    idx = await server.register_namespace("urn:example:robot")
    robot_node = await server.nodes.objects.add_object(idx, "Robot")
    actor = await host.actor(robot_node)
    changes: list[WiringChange] = []

    async def remember(change: WiringChange) -> None:
        changes.append(change)

    client_cap = await actor.require(
        "GripperClient", GRIPPER_URI, role="Default", on_change=remember
    )
    pick = await actor.provide("PickServer", PICK_URI, on_change=remember)
    wiring = await actor.enable_wiring()
    await server.start()
    await host.start()
    try:
        yield Robot(server, host, client_cap, pick, wiring, endpoint_url(server), changes)
    finally:
        await host.stop()
        await stop_server(server)


async def _noop(parent: ua.NodeId, *args: Any) -> list[Any]:
    return []


async def call(client: Client, wiring: Capability, method: str, *args: str) -> ua.CallMethodResult:
    """Call a Wiring method and return the full result (status and argument results)."""
    request = ua.CallMethodRequest()
    request.ObjectId = ua.NodeId.from_string(wiring.node_id)
    request.MethodId = ua.NodeId.from_string(f"{wiring.node_id}/{method}")
    request.InputArguments = [ua.Variant(arg, ua.VariantType.String) for arg in args]
    [result] = await client.uaclient.call([request])
    return result


class Rewirable(Protocol):
    """A started robot of these tests: its Wiring capability (``Robot``, ``TypedRobot``)."""

    wiring: Capability


class Providing(Protocol):
    """A started gripper of these tests: its endpoint and GripServer (``Gripper``,
    ``TypedGripper``)."""

    url: str
    capability: Capability


async def wire_gripper(
    client: Client, robot: Rewirable, gripper: Providing, *, role: str = ""
) -> ua.CallMethodResult:
    """SetWiring of the robot's GripperClient to the gripper's GripServer, as a client would."""
    return await call(
        client,
        robot.wiring,
        "SetWiring",
        "GripperClient",
        "GripServer",
        gripper.url,
        gripper.capability.node_id,
        role,
    )


async def listed_wires(client: Client, capability_node_id: str) -> list[dict[str, str]]:
    """The wires shown under a capability's Wirings folder, read with a plain client."""
    capability = client.get_node(capability_node_id)
    folder = await _child(capability, Native.WIRINGS)
    wires = []
    for wire in await folder.get_children():
        values = {}
        for prop in await wire.get_children():
            name = (await prop.read_browse_name()).Name
            values[name] = await prop.read_value()
        wires.append(values)
    return wires


async def _child(node: Node, name: str) -> Node:
    for child in await node.get_children():
        if (await child.read_browse_name()).Name == name:
            return child
    raise AssertionError(f"{node} has no child {name}")


def status_name(result: ua.CallMethodResult) -> str:
    """The name of a call's status code, e.g. 'Good' or 'BadTypeMismatch'."""
    return str(result.StatusCode.name)
