"""The actor's record of Wiring calls names each calling session and the outcome."""

from __future__ import annotations

import time

from asyncua import Client

from tests.integration.sdk_cell import call, gripper_server, robot_server, wire_gripper


def named(url: str, name: str) -> Client:
    """A client whose sessions are called ``name Session<n>``."""
    client = Client(url)
    client.name = client.description = name
    return client


async def test_calls_are_recorded_with_the_calling_session_and_outcome() -> None:
    """Two clients call; the robot's record says which one made each call and how it ended."""
    async with (
        gripper_server() as gripper,
        robot_server() as robot,
        named(robot.url, "wired box-a") as box_a,
        named(robot.url, "wired box-b") as box_b,
    ):
        before = time.time()
        assert (await wire_gripper(box_a, robot, gripper)).StatusCode.is_good()
        refused = await call(
            box_b, robot.wiring, "SetWiring", "NoSuch", "X", gripper.url, "i=85", ""
        )
        assert not refused.StatusCode.is_good()
        cleared = await call(
            box_b,
            robot.wiring,
            "ClearWiring",
            "GripperClient",
            gripper.url,
            gripper.capability.node_id,
        )
        assert cleared.StatusCode.is_good()
        records = list(robot.host.calls)
        assert [(r.method, r.caller, r.local_id, r.outcome) for r in records] == [
            ("SetWiring", "wired box-a Session1", "GripperClient", "Good"),
            ("SetWiring", "wired box-b Session1", "NoSuch", "BadInvalidArgument"),
            ("ClearWiring", "wired box-b Session1", "GripperClient", "Good"),
        ]
        assert before <= records[0].at <= records[1].at <= records[2].at <= time.time()
    # The gripper was only read (checked by the robot's wiring client), never called.
    assert list(gripper.host.calls) == []
