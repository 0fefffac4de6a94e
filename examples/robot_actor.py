"""Example vendor actor: a robot that requires a gripper and provides picking.

Run it: ``python examples/robot_actor.py`` starts a gripper server and a robot server on
127.0.0.1, wires the robot's GripperClient to the gripper through the robot's Wiring
endpoint with a plain OPC UA client, prints what the robot's subsystem was told, and
stops. ``--serve`` keeps both servers running for a browser such as UaExpert.
"""

from __future__ import annotations

import asyncio
import sys

from asyncua import Client, ua

from wired.actor import (
    ActorHost,
    CapabilityDefinition,
    Member,
    MemberKind,
    WiringChange,
    endpoint_url,
    new_server,
    stop_server,
)

GRIPPER = CapabilityDefinition(
    "urn:example:capability:gripper:1",
    members=(Member("Grip", MemberKind.METHOD), Member("Opened", MemberKind.VARIABLE)),
)
PICK_URI = "urn:example:capability:pick:1"


async def grip(parent: ua.NodeId) -> list[ua.Variant]:
    return []


async def main(serve: bool) -> None:
    # The gripper vendor: a provided, exclusive capability; no Wiring endpoint.
    gripper = await new_server(name="gripper")
    g_host = await ActorHost.attach(gripper, definitions=[GRIPPER])
    idx = await gripper.register_namespace("urn:example:gripper")
    device = await gripper.nodes.objects.add_object(idx, "Gripper")
    members = [
        await device.add_method(idx, "Grip", grip),
        await device.add_variable(idx, "Opened", 1),
    ]
    g_actor = await g_host.actor(device)
    sync = await g_actor.provide(
        "GripServer", GRIPPER.type_uri, implemented_by=members, max_wirings=1
    )

    # The robot vendor: requires a gripper, provides picking, can be rewired.
    robot = await new_server(name="robot")
    r_host = await ActorHost.attach(robot, definitions=[GRIPPER])
    r_actor = await r_host.actor(await robot.nodes.objects.add_object(idx, "Robot"))
    arm = await r_actor.require("GripperClient", GRIPPER.type_uri, on_change=tell_subsystem)
    await r_actor.provide("PickServer", PICK_URI, max_wirings=1)
    wiring = await r_actor.enable_wiring()

    for server, host in ((gripper, g_host), (robot, r_host)):
        await server.start()
        await host.start()  # restores persisted wirings (none here: no state_dir)
    print(f"gripper at {endpoint_url(gripper)}, robot at {endpoint_url(robot)}")
    async with Client(endpoint_url(robot)) as client:  # an External Wiring Client
        await client.get_node(wiring.node_id).call_method(
            ua.NodeId.from_string(f"{wiring.node_id}/SetWiring"),
            arm.id,
            sync.id,
            endpoint_url(gripper),
            sync.node_id,
            "Default",
        )
    print(f"robot {arm.id}: {len(arm.wires)} wire(s)")
    if serve:
        await asyncio.Event().wait()  # until Ctrl-C
    for server in (gripper, robot):
        await stop_server(server)


async def tell_subsystem(change: WiringChange) -> None:
    """The subsystem logic learns where the remote members are."""
    for active in change.wires:
        members = ", ".join(f"{k}={v}" for k, v in active.members.items())
        print(
            f"subsystem: {change.capability_id} uses {active.wire.remote_capability_id} ({members})"
        )


if __name__ == "__main__":
    asyncio.run(main(serve="--serve" in sys.argv))
