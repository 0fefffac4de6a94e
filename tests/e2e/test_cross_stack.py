"""``wired run`` across two OPC UA stacks: the node-opcua reference actors (examples/node_opcua)
wired to SDK actors both ways, and a wire removed behind the daemon's back on each stack set
again.

The cell: the node-opcua robot requires a gripper (``GripperClient``) and gets the SDK
gripper's ``GripServer``; the SDK robot requires one too and gets the node-opcua gripper's
``GripperServer``. Every actor has a Wiring endpoint, so the daemon also lists each consumer
on its provider. Both SDK actors judge members from the published type file
(``wired/actor/types/gripper-1.capability.json``), as the node-opcua ones do.
"""

from __future__ import annotations

from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from asyncua import Client, ua

from tests.conformance.node_cell import GRIPPER_NODES, ROBOT_NODES, NodeCell, missing, node_cell
from tests.e2e.harness import Daemon, running_daemon
from tests.waits import eventually
from wired.actor import ActorHost, endpoint_url, new_server, stop_server
from wired.actor.definitions import published_definitions
from wired.contract import Native

GRIPPER_URI = "urn:example:capability:gripper:1"
READY_WITHIN = 60.0
"""Seconds to Ready: four servers scanned, four calls, each checked by a remote actor."""
REPAIR_WITHIN = 30.0
"""Seconds for a repair: the model-change event should bring it in one publishing interval;
the spec's 5 s resync is the bound if a server's event were lost."""

pytestmark = pytest.mark.skipif(missing() is not None, reason=missing() or "")


@dataclass
class SdkSide:
    """The SDK robot and gripper: their endpoints and their capabilities' NodeIds."""

    robot: str
    gripper: str
    robot_client: str
    robot_wiring: str
    gripper_server: str


async def _grip(parent: ua.NodeId, close: ua.Variant) -> list[Any]:
    return []


@asynccontextmanager
async def sdk_side() -> AsyncIterator[SdkSide]:
    """An SDK robot (requires a gripper) and an SDK gripper (provides one, members in
    ImplementedBy, with the published type's signatures), each with a Wiring endpoint."""
    [gripper_type] = [d for d in published_definitions() if d.type_uri == GRIPPER_URI]
    robot_server = await new_server(name="sdk-robot")
    gripper_server = await new_server(name="sdk-gripper")
    robot_host = await ActorHost.attach(robot_server, definitions=[gripper_type])
    gripper_host = await ActorHost.attach(gripper_server, definitions=[gripper_type])
    try:
        idx = await robot_server.register_namespace("urn:example:sdk-robot")
        robot_node = await robot_server.nodes.objects.add_object(
            ua.NodeId("SdkRobot", idx), "SdkRobot"
        )
        robot = await robot_host.actor(robot_node)
        client = await robot.require("GripperClient", GRIPPER_URI, role="Default")
        wiring = await robot.enable_wiring()

        idx = await gripper_server.register_namespace("urn:example:sdk-gripper")
        device = await gripper_server.nodes.objects.add_object(
            ua.NodeId("SdkGripper", idx), "SdkGripper"
        )
        close = ua.Argument()
        close.Name, close.DataType, close.ValueRank = "Close", ua.NodeId(ua.ObjectIds.Boolean), -1
        grip = await device.add_method(
            ua.NodeId("SdkGripper/Grip", idx), "Grip", _grip, [close], []
        )
        opened = await device.add_variable(
            ua.NodeId("SdkGripper/Opened", idx), "Opened", True, ua.VariantType.Boolean
        )
        gripper = await gripper_host.actor(device)
        provided = await gripper.provide(
            "GripServer", GRIPPER_URI, implemented_by=[grip, opened], max_wirings=1
        )
        await gripper.enable_wiring()
        for server, host in ((robot_server, robot_host), (gripper_server, gripper_host)):
            await server.start()
            await host.start()
        yield SdkSide(
            endpoint_url(robot_server),
            endpoint_url(gripper_server),
            client.node_id,
            wiring.node_id,
            provided.node_id,
        )
    finally:
        for server, host in ((robot_server, robot_host), (gripper_server, gripper_host)):
            await host.stop()
            await stop_server(server)


def spec_text(node: NodeCell, sdk: SdkSide) -> str:
    """Each stack's robot wired to the other stack's gripper."""
    return "\n".join(
        [
            "apiVersion: wired/v1",
            "kind: WiringSpec",
            "metadata: {name: cross-stack}",
            "servers:",
            f'  noderobot: {{endpoint: "{node.robot}"}}',
            f'  nodegripper: {{endpoint: "{node.gripper}"}}',
            f'  sdkrobot: {{endpoint: "{sdk.robot}"}}',
            f'  sdkgripper: {{endpoint: "{sdk.gripper}"}}',
            "wires:",
            "  - {required: noderobot/GripperClient, provided: sdkgripper/GripServer}",
            "  - {required: sdkrobot/GripperClient, provided: nodegripper/GripperServer}",
            "policy: {prune: false, resync: 5s}",
            "",
        ]
    )


async def listed(endpoint: str, capability: str) -> list[tuple[str, str, str]]:
    """The wires a capability lists, each (RemoteCapabilityId, RemoteEndpoint, RemoteNodeId)."""
    async with Client(endpoint, timeout=5) as client:
        folder = None
        for child in await client.get_node(capability).get_children():
            if (await child.read_browse_name()).Name == Native.WIRINGS:
                folder = child
        assert folder is not None, f"{capability} on {endpoint} has no Wirings folder"
        wires = []
        for wire in await folder.get_children():
            values = {}
            for prop in await wire.get_children():
                values[(await prop.read_browse_name()).Name] = await prop.read_value()
            wires.append(
                (
                    values[Native.REMOTE_CAPABILITY_ID],
                    values[Native.REMOTE_ENDPOINT].rstrip("/"),
                    values[Native.REMOTE_NODE_ID],
                )
            )
        return wires


async def clear_wiring(endpoint: str, wiring: str, capability_id: str) -> str:
    """ClearWiring of every wire of ``capability_id``, called as any client would; its status."""
    async with Client(endpoint, timeout=5) as client:
        request = ua.CallMethodRequest()
        request.ObjectId = ua.NodeId.from_string(wiring)
        request.MethodId = ua.NodeId.from_string(f"{wiring}/{Native.CLEAR_WIRING}")
        request.InputArguments = [
            ua.Variant(value, ua.VariantType.String) for value in (capability_id, "", "")
        ]
        [result] = await client.uaclient.call([request])
        return str(result.StatusCode.name)


def applied(daemon: Daemon, server: str, capability: str) -> int:
    """How many calls the daemon made (successfully) on ``server``'s ``capability``."""
    return sum(
        1
        for e in daemon.named("wire.applied")
        if e.get("server") == server and e.get("capability") == capability
    )


async def removed_and_repaired(
    daemon: Daemon,
    server: str,
    endpoint: str,
    wiring: str,
    capability: str,
    wire: tuple[str, str, str],
) -> None:
    """Clear the robot's GripperClient behind the daemon's back; wait until the daemon has
    set ``wire`` again, with one call."""
    calls = applied(daemon, server, "GripperClient")
    assert await clear_wiring(endpoint, wiring, "GripperClient") == "Good"
    assert await listed(endpoint, capability) == []

    async def repaired() -> bool:
        return await listed(endpoint, capability) == [wire]

    await eventually(
        repaired,
        within=REPAIR_WITHIN,
        what=f"the daemon sets {server}/GripperClient's wire again",
        interval=0.2,
    )
    await eventually(
        lambda: applied(daemon, server, "GripperClient") > calls,
        within=REPAIR_WITHIN,
        what=f"the daemon's wire.applied event of {server}/GripperClient",
    )
    assert applied(daemon, server, "GripperClient") == calls + 1


async def test_daemon_wires_both_stacks_and_repairs_each(tmp_path: Path) -> None:
    """The daemon wires node-opcua to SDK actors both ways, is Ready, and sets again a wire
    cleared behind its back on the node-opcua robot and one cleared on the SDK robot."""
    async with node_cell(tmp_path / "node") as node, sdk_side() as sdk:
        spec = tmp_path / "spec.yaml"
        spec.write_text(spec_text(node, sdk))
        node_client = f"{ROBOT_NODES}/GripperClient"
        node_wiring = f"{ROBOT_NODES}/Wiring"
        node_server = f"{GRIPPER_NODES}/GripperServer"
        to_sdk_gripper = ("GripServer", sdk.gripper, sdk.gripper_server)
        to_node_gripper = ("GripperServer", node.gripper, node_server)
        async with running_daemon(spec, ready_within=READY_WITHIN) as daemon:
            await daemon.ready(within=READY_WITHIN)
            assert await listed(node.robot, node_client) == [to_sdk_gripper]
            assert await listed(sdk.robot, sdk.robot_client) == [to_node_gripper]
            # Each provider with a Wiring endpoint lists its consumer, across the stacks too.
            assert [w[0] for w in await listed(node.gripper, node_server)] == ["GripperClient"]
            assert [w[0] for w in await listed(sdk.gripper, sdk.gripper_server)] == [
                "GripperClient"
            ]

            await removed_and_repaired(
                daemon, "noderobot", node.robot, node_wiring, node_client, to_sdk_gripper
            )
            await removed_and_repaired(
                daemon, "sdkrobot", sdk.robot, sdk.robot_wiring, sdk.robot_client, to_node_gripper
            )
            await daemon.ready(within=REPAIR_WITHIN)
