"""The SDK's Wiring endpoint over real OPC UA: what it exposes, accepts and refuses."""

from __future__ import annotations

import asyncio

import pytest
from asyncua import Client, ua

from tests.integration.sdk_cell import (
    GRIPPER_URI,
    call,
    gripper_server,
    listed_wires,
    robot_server,
    status_name,
    wire_gripper,
)
from wired.contract import WIRING_TYPE_URI, Native


async def _children_by_name(node: object) -> dict[str, object]:
    return {(await c.read_browse_name()).Name: c for c in await node.get_children()}  # type: ignore[attr-defined]


async def test_capability_tree_is_browsable_as_documented() -> None:
    """A plain client finds Capabilities under the actor, with each documented property."""
    async with robot_server() as robot, Client(robot.url) as client:
        objects = await _children_by_name(client.nodes.objects)
        actor = await _children_by_name(objects["Robot"])
        assert Native.CAPABILITIES in actor
        folder = await _children_by_name(actor[Native.CAPABILITIES])
        assert set(folder) == {"GripperClient", "PickServer", "Wiring"}
        gripper_client = await _children_by_name(folder["GripperClient"])
        values = {
            name: await gripper_client[name].read_value()
            for name in ("Id", "Type", "Provided", "Role")
        }  # type: ignore[attr-defined]
        assert values == {
            "Id": "GripperClient",
            "Type": GRIPPER_URI,
            "Provided": False,
            "Role": "Default",
        }
        assert Native.WIRINGS in gripper_client
        wiring = await _children_by_name(folder["Wiring"])
        assert await wiring["Type"].read_value() == WIRING_TYPE_URI  # type: ignore[attr-defined]
        assert await wiring["Provided"].read_value() is True  # type: ignore[attr-defined]
        assert {Native.SET_WIRING, Native.CLEAR_WIRING} <= set(wiring)
        implemented = await wiring[Native.IMPLEMENTED_BY].read_value()  # type: ignore[attr-defined]
        assert [n.to_string() for n in implemented] == [
            f"{robot.wiring.node_id}/SetWiring",
            f"{robot.wiring.node_id}/ClearWiring",
        ]


async def test_provided_capability_shows_max_wirings_and_implemented_by() -> None:
    """An exclusive provided capability exposes MaxWirings=1 and its ImplementedBy nodes."""
    async with gripper_server() as gripper, Client(gripper.url) as client:
        props = await _children_by_name(client.get_node(gripper.capability.node_id))
        assert await props["MaxWirings"].read_value() == 1  # type: ignore[attr-defined]
        assert (await props["MaxWirings"].read_data_type_as_variant_type()) == ua.VariantType.UInt32  # type: ignore[attr-defined]
        implemented = await props["ImplementedBy"].read_value()  # type: ignore[attr-defined]
        names = [(await client.get_node(n).read_browse_name()).Name for n in implemented]
        assert names == ["Grip", "Opened"]


async def test_set_wiring_records_lists_and_tells_the_subsystem() -> None:
    """SetWiring succeeds, the wire appears under Wirings, the callback gets resolved members."""
    async with gripper_server() as gripper, robot_server() as robot, Client(robot.url) as client:
        result = await wire_gripper(client, robot, gripper, role="Default")
        assert status_name(result) == "Good"
        assert await listed_wires(client, robot.gripper_client.node_id) == [
            {
                "RemoteCapabilityId": "GripServer",
                "RemoteEndpoint": gripper.url,
                "RemoteNodeId": gripper.capability.node_id,
                "RemoteRole": "Default",
            }
        ]
        [change] = robot.changes
        assert change.capability_id == "GripperClient"
        [active] = change.wires
        assert set(active.members) == {"Grip", "Opened"}
        async with Client(gripper.url) as remote:
            grip = remote.get_node(active.members["Grip"])
            assert (await grip.read_browse_name()).Name == "Grip"


async def test_setting_the_same_wire_again_changes_nothing() -> None:
    """A second identical SetWiring answers Good, lists the one wire, and neither tells the
    subsystem nor stores anything again (no model change for the daemon to re-browse)."""
    async with gripper_server() as gripper, robot_server() as robot, Client(robot.url) as client:
        assert status_name(await wire_gripper(client, robot, gripper, role="Default")) == "Good"
        assert status_name(await wire_gripper(client, robot, gripper, role="Default")) == "Good"
        assert len(await listed_wires(client, robot.gripper_client.node_id)) == 1
        assert len(robot.changes) == 1
        assert status_name(await wire_gripper(client, robot, gripper, role="Other")) == "Good"
        assert len(robot.changes) == 2  # a different role is a change


async def test_set_wiring_on_required_replaces_the_previous_wire() -> None:
    """A second SetWiring on a required capability replaces its wire rather than adding one."""
    async with (
        gripper_server() as first,
        gripper_server() as second,
        robot_server() as robot,
        Client(robot.url) as client,
    ):
        for gripper in (first, second):
            result = await wire_gripper(client, robot, gripper)
            assert status_name(result) == "Good"
        wires = await listed_wires(client, robot.gripper_client.node_id)
        assert [w["RemoteEndpoint"] for w in wires] == [second.url]


async def test_clear_wiring_removes_one_or_all_wires() -> None:
    """ClearWiring with an endpoint removes that wire; with an empty endpoint removes all."""
    async with gripper_server() as gripper, robot_server() as robot, Client(robot.url) as client:
        args = ("GripperClient", "GripServer", gripper.url, gripper.capability.node_id, "")
        assert status_name(await call(client, robot.wiring, "SetWiring", *args)) == "Good"
        other = await call(
            client,
            robot.wiring,
            "ClearWiring",
            "GripperClient",
            "opc.tcp://127.0.0.1:9",
            "ns=1;i=1",
        )
        assert status_name(other) == "Good"
        assert len(await listed_wires(client, robot.gripper_client.node_id)) == 1
        one = await call(
            client,
            robot.wiring,
            "ClearWiring",
            "GripperClient",
            gripper.url,
            gripper.capability.node_id,
        )
        assert status_name(one) == "Good"
        assert await listed_wires(client, robot.gripper_client.node_id) == []
        assert status_name(await call(client, robot.wiring, "SetWiring", *args)) == "Good"
        every = await call(client, robot.wiring, "ClearWiring", "GripperClient", "", "")
        assert status_name(every) == "Good"
        assert await listed_wires(client, robot.gripper_client.node_id) == []
        assert robot.changes[-1].wires == ()


async def test_provided_capability_accepts_consumers_up_to_max_wirings() -> None:
    """SetWiring on a provided capability adds consumers; past MaxWirings: BadTooManyOperations."""
    async with (
        robot_server() as consumer_a,
        robot_server() as consumer_b,
        gripper_server(max_wirings=1) as gripper,
    ):
        # The gripper has no Wiring endpoint: wire its provided side in-process.
        from wired.actor import Refused, Wire

        await gripper.host.set_wiring(
            "GripServer",
            Wire("GripperClient", consumer_a.url, consumer_a.gripper_client.node_id, "Default"),
        )
        with pytest.raises(Refused) as refused:
            await gripper.host.set_wiring(
                "GripServer",
                Wire("GripperClient", consumer_b.url, consumer_b.gripper_client.node_id, "Default"),
            )
        assert refused.value.refusal == "BadTooManyOperations"
        assert len(gripper.capability.wires) == 1


async def test_concurrent_set_wiring_on_one_capability_is_serialised() -> None:
    """Ten concurrent SetWiring calls on one required capability leave exactly one wire."""
    async with (
        gripper_server() as first,
        gripper_server() as second,
        robot_server() as robot,
        Client(robot.url) as client,
    ):
        targets = [first, second] * 5
        results = await asyncio.gather(
            *(
                call(
                    client,
                    robot.wiring,
                    "SetWiring",
                    "GripperClient",
                    "GripServer",
                    g.url,
                    g.capability.node_id,
                    "",
                )
                for g in targets
            )
        )
        assert {status_name(r) for r in results} == {"Good"}
        wires = await listed_wires(client, robot.gripper_client.node_id)
        assert len(wires) == 1
        assert len(robot.gripper_client.wires) == 1
        assert (
            wires[0]["RemoteEndpoint"]
            == next(iter(robot.gripper_client.wires.values())).wire.remote_endpoint
        )


async def test_rewiring_emits_a_model_change_event() -> None:
    """A client subscribed to the Server object's events hears of each change of wires."""
    async with gripper_server() as gripper, robot_server() as robot, Client(robot.url) as client:
        heard: asyncio.Queue[object] = asyncio.Queue()

        class Handler:
            def event_notification(self, event: object) -> None:
                heard.put_nowait(event)

        subscription = await client.create_subscription(20, Handler())
        await subscription.subscribe_events(
            client.nodes.server, ua.NodeId(ua.ObjectIds.GeneralModelChangeEventType)
        )
        result = await wire_gripper(client, robot, gripper)
        assert status_name(result) == "Good"
        event = await asyncio.wait_for(heard.get(), timeout=5)
        [change] = event.Changes  # type: ignore[attr-defined]
        assert change.Affected.to_string() == robot.gripper_client.node_id
        await robot.host.clear_wiring("GripperClient")
        event = await asyncio.wait_for(heard.get(), timeout=5)
        assert "GripperClient" in event.Message.Text  # type: ignore[attr-defined]
