"""The actuator's fence: a call it stops right before the send never reaches the machine."""

from __future__ import annotations

from asyncua import Client

from tests.integration.sdk_cell import gripper_server, robot_server
from wired.contract import Dialect, Native
from wired.model.actual import Remote, Rewire
from wired.model.desired import Ref
from wired.model.plan import Action, DriftKind, Op
from wired.opcua.actuator import NOT_LEADER, Actuator


def _set_gripper(wiring_node_id: str, endpoint: str, gripper_node_id: str) -> Action:
    return Action(
        Op.SET,
        Ref("robot", "GripperClient"),
        Remote(endpoint, gripper_node_id, "GripServer", "Default"),
        Rewire(wiring_node_id, Dialect.NATIVE, frozenset({Native.SET_WIRING})),
        "+",
        DriftKind.MISSING_WIRE,
        "missing wire",
    )


async def test_a_fenced_call_is_not_sent_and_an_open_fence_lets_it_through() -> None:
    """With the fence closed the SetWiring answers NotLeader and the robot saw no call (no
    wire, no change told); opened again, the same call is made and the wire listed."""
    async with gripper_server() as gripper, robot_server() as robot:
        action = _set_gripper(robot.wiring.node_id, gripper.url, gripper.capability.node_id)
        closed: list[str | None] = ["this member does not lead"]
        actuator = Actuator(fence=lambda: closed[0])
        async with Client(robot.url) as client:
            fenced = await actuator.execute(client, action)
            assert (fenced.ok, fenced.status) == (False, NOT_LEADER)
            assert fenced.message == "this member does not lead"
            assert robot.changes == []
            assert robot.host.capability("GripperClient").wires == {}
            closed[0] = None
            made = await actuator.execute(client, action)
        assert made.ok, made
        assert [
            a.wire.remote_endpoint for a in robot.host.capability("GripperClient").wires.values()
        ] == [gripper.url]
