"""Wirings survive restarts of the actor server, and are re-validated when restored."""

from __future__ import annotations

import asyncio
import json
import socket
from pathlib import Path

from asyncua import Client

from tests.integration.sdk_cell import (
    call,
    gripper_server,
    listed_wires,
    robot_server,
    status_name,
    wire_gripper,
)
from wired.actor.host import STORE_FILE


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


async def test_wire_survives_a_restart_of_the_actor_server(tmp_path: Path) -> None:
    """A wire set before a restart is listed again and handed to the subsystem after it."""
    async with gripper_server() as gripper:
        async with robot_server(state_dir=tmp_path) as robot, Client(robot.url) as client:
            result = await wire_gripper(client, robot, gripper, role="Default")
            assert status_name(result) == "Good"
        async with robot_server(state_dir=tmp_path) as again, Client(again.url) as client:
            wires = await listed_wires(client, again.gripper_client.node_id)
            assert [w["RemoteEndpoint"] for w in wires] == [gripper.url]
            [change] = again.changes
            assert set(change.wires[0].members) == {"Grip", "Opened"}
            assert again.host.issues == []


async def test_restored_wire_with_unreachable_remote_stays_and_is_rechecked(tmp_path: Path) -> None:
    """A restored wire whose remote is down stays listed, and is verified once it returns."""
    port = _free_port()
    async with gripper_server(port=port) as gripper:
        node_id = gripper.capability.node_id
        async with robot_server(state_dir=tmp_path) as robot, Client(robot.url) as client:
            args = ("GripperClient", "GripServer", gripper.url, node_id, "")
            assert status_name(await call(client, robot.wiring, "SetWiring", *args)) == "Good"
    async with robot_server(state_dir=tmp_path, check_timeout=0.5) as robot:
        async with Client(robot.url) as client:
            assert len(await listed_wires(client, robot.gripper_client.node_id)) == 1
        [active] = robot.gripper_client.wires.values()
        assert active.remote is None
        async with gripper_server(port=port):
            for _ in range(400):  # rechecks back off: 1, 3, 7, 15 s after the start
                [active] = robot.gripper_client.wires.values()
                if active.remote is not None:
                    break
                await asyncio.sleep(0.05)
            assert active.remote is not None
            assert set(active.members) == {"Grip", "Opened"}
            assert robot.changes[-1].wires[0].remote is not None


async def test_restored_wire_now_refused_is_dropped_and_reported(tmp_path: Path) -> None:
    """A stored wire whose remote is no longer the capability it named is dropped, with an issue."""
    async with gripper_server() as gripper:
        (tmp_path / STORE_FILE).write_text(
            json.dumps(
                {
                    "version": 1,
                    "capabilities": {
                        "GripperClient": [
                            {
                                "remote_capability_id": "SomethingElse",
                                "remote_endpoint": gripper.url,
                                "remote_node_id": gripper.capability.node_id,
                                "remote_role": "",
                            }
                        ]
                    },
                }
            )
        )
        async with robot_server(state_dir=tmp_path) as robot:
            assert robot.gripper_client.wires == {}
            [issue] = robot.host.issues
            assert "GripperClient: dropped BadTypeMismatch" in issue.message
        stored = json.loads((tmp_path / STORE_FILE).read_text())
        assert stored["capabilities"] == {}


async def test_unknown_and_corrupt_store_entries_do_not_stop_the_actor(tmp_path: Path) -> None:
    """Entries for capabilities the actor lacks are reported; the actor still starts and wires."""
    async with gripper_server() as gripper:
        (tmp_path / STORE_FILE).write_text(
            json.dumps({"version": 1, "capabilities": {"Vanished": [], "GripperClient": [42]}})
        )
        async with robot_server(state_dir=tmp_path) as robot, Client(robot.url) as client:
            messages = sorted(issue.message for issue in robot.host.issues)
            assert messages == [
                "GripperClient[0]: a wire must be an object, not int",
                "Vanished: no such capability here",
            ]
            result = await wire_gripper(client, robot, gripper)
            assert status_name(result) == "Good"
