"""The Wirings folder as wires come and go: exactly the wires held, no reference left dangling."""

from __future__ import annotations

from asyncua import Client, Server

from tests.integration.sdk_cell import gripper_server, listed_wires, robot_server
from wired.actor import Wire


def dangling(server: Server) -> set[str]:
    """References anywhere in the server's address space to a node that is not there
    (asyncua's own namespace 0 has a few, by the way it stores NodeIds: the test compares)."""
    space = server.iserver.aspace
    return {
        f"{source} -> {reference.NodeId}"
        for source in list(space.keys())
        for reference in space[source].references
        if reference.NodeId not in space
    }


async def test_replacing_and_clearing_wires_leaves_no_reference_to_a_deleted_node() -> None:
    """Set, set again (the list replaced), clear, set: the Wirings folder lists exactly the
    wires held each time, and no node of the address space refers to a deleted wire node."""
    async with gripper_server() as gripper, robot_server() as robot:
        wire = Wire("GripServer", gripper.url, gripper.capability.node_id, "")
        node_id = robot.gripper_client.node_id
        before = dangling(robot.server)
        async with Client(robot.url) as client:
            for change, held in (("set", 1), ("set", 1), ("clear", 0), ("set", 1)):
                if change == "set":
                    await robot.host.set_wiring("GripperClient", wire)
                else:
                    await robot.host.clear_wiring("GripperClient")
                shown = await listed_wires(client, node_id)
                assert len(shown) == held, change
                if held:
                    assert shown[0]["RemoteEndpoint"].rstrip("/") == gripper.url.rstrip("/")
                assert dangling(robot.server) == before, change
