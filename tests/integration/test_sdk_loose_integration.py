"""IM-51: with ``publish_resolved`` a required capability's wire is written where a PLC reads it.

A plain asyncua client reads the ``Resolved`` variables of the robot's GripperClient, as
IEC 61131 logic on the robot's controller would; every server binds 127.0.0.1 port 0.
"""

from __future__ import annotations

from collections.abc import Awaitable, Callable
from pathlib import Path

import pytest
from asyncua import Client, ua

from tests.integration.sdk_cell import status_name, wire_gripper
from tests.integration.sdk_typed_cell import (
    GRIPPER_URI,
    PUBLISHED_GRIPPER,
    Members,
    TypedRobot,
    clear,
    typed_gripper,
    typed_robot,
    wires_of,
)
from tests.waits import eventually
from wired.actor import ActorHost, CapabilityDefinition, Member, MemberKind, new_server
from wired.conformance import RunOptions, run_conformance
from wired.contract import TYPES_NAMESPACE_URI

UNWIRED = {"RemoteEndpoint": "", "Grip": "", "Opened": ""}


async def resolved(client: Client, robot: TypedRobot) -> dict[str, str]:
    """The Resolved variables of GripperClient by browse name, each found at its fixed NodeId."""
    ns = (await client.get_namespace_array()).index(TYPES_NAMESPACE_URI)
    values: dict[str, str] = {}
    for name in ("RemoteEndpoint", "Grip", "Opened"):
        node = client.get_node(ua.NodeId(f"capability/GripperClient/Resolved/{name}", ns))
        assert (await node.read_browse_name()).Name == name
        assert await node.read_data_type() == ua.NodeId(ua.ObjectIds.String)
        access = (await node.read_attribute(ua.AttributeIds.UserAccessLevel)).Value.Value
        assert access & ua.AccessLevel.CurrentRead.mask
        assert not access & ua.AccessLevel.CurrentWrite.mask
        values[name] = await node.read_value()
    return values


async def test_resolved_variables_follow_set_replace_and_clear() -> None:
    """Set fills the endpoint and member NodeIds, a rewire replaces them, a clear empties them."""
    async with (
        typed_gripper() as first,
        typed_gripper() as second,
        typed_robot(publish_resolved=True) as robot,
        Client(robot.url) as client,
    ):
        assert await resolved(client, robot) == UNWIRED
        assert status_name(await wire_gripper(client, robot, first)) == "Good"
        assert await resolved(client, robot) == {
            "RemoteEndpoint": first.url,
            "Grip": first.grip,
            "Opened": first.opened,
        }
        assert status_name(await wire_gripper(client, robot, second)) == "Good"
        assert await resolved(client, robot) == {
            "RemoteEndpoint": second.url,
            "Grip": second.grip,
            "Opened": second.opened,
        }
        assert status_name(await clear(client, robot)) == "Good"
        assert await resolved(client, robot) == UNWIRED


async def test_the_endpoint_is_emptied_first_and_written_last() -> None:
    """On a rewire RemoteEndpoint turns empty before any member changes and is written last."""
    async with (
        typed_gripper() as first,
        typed_gripper(implemented_by=False) as second,
        typed_robot(publish_resolved=True) as robot,
        Client(robot.url) as client,
    ):
        assert status_name(await wire_gripper(client, robot, first)) == "Good"
        nodes = robot.gripper_client.resolved
        assert nodes is not None
        written: list[tuple[str, object]] = []

        def recorder(name: str) -> Callable[[int, ua.DataValue], Awaitable[None]]:
            async def record(handle: int, value: ua.DataValue) -> None:
                written.append((name, value.Value.Value if value.Value is not None else None))

            return record

        space = robot.server.iserver.aspace
        for name, node in (("RemoteEndpoint", nodes.endpoint), *nodes.members.items()):
            space.add_datachange_callback(node.nodeid, ua.AttributeIds.Value, recorder(name))
        assert status_name(await wire_gripper(client, robot, second)) == "Good"
        changed = {
            name: new
            for name, old, new in (
                ("Grip", first.grip, second.grip),
                ("Opened", first.opened, second.opened),
            )
            if old != new
        }
        assert changed  # the two grippers' members have other NodeIds
        assert written[0] == ("RemoteEndpoint", "")
        assert written[-1] == ("RemoteEndpoint", second.url)
        assert dict(written[1:-1]) == changed
        assert len(written) == len(changed) + 2


async def test_a_refused_wire_leaves_the_resolved_variables_as_they_were() -> None:
    """A SetWiring refused for a signature (IM-50) changes none of the variables (IM-24)."""
    wrong = Members(opened=ua.Variant(1, ua.VariantType.Int32))
    async with (
        typed_gripper() as good,
        typed_gripper(wrong) as bad,
        typed_robot(publish_resolved=True) as robot,
        Client(robot.url) as client,
    ):
        assert status_name(await wire_gripper(client, robot, good)) == "Good"
        before = await resolved(client, robot)
        assert status_name(await wire_gripper(client, robot, bad)) == "BadTypeMismatch"
        assert await resolved(client, robot) == before
        assert before["RemoteEndpoint"] == good.url


async def test_resolved_variables_are_restored_from_the_stored_wire(tmp_path: Path) -> None:
    """After a restart the stored wire is checked again and its members written again."""
    async with typed_gripper() as gripper:
        async with (
            typed_robot(publish_resolved=True, state_dir=tmp_path) as robot,
            Client(robot.url) as client,
        ):
            assert status_name(await wire_gripper(client, robot, gripper)) == "Good"
        async with (
            typed_robot(publish_resolved=True, state_dir=tmp_path) as again,
            Client(again.url) as client,
        ):
            assert await resolved(client, again) == {
                "RemoteEndpoint": gripper.url,
                "Grip": gripper.grip,
                "Opened": gripper.opened,
            }


async def test_an_unreachable_remote_at_restart_fills_them_once_it_resolves(
    tmp_path: Path,
) -> None:
    """A restored wire whose remote is away shows nothing until the background re-check."""
    async with typed_gripper() as gripper:
        port = int(gripper.url.rsplit(":", 1)[1])
        async with (
            typed_robot(publish_resolved=True, state_dir=tmp_path) as robot,
            Client(robot.url) as client,
        ):
            assert status_name(await wire_gripper(client, robot, gripper)) == "Good"
    async with (
        typed_robot(publish_resolved=True, state_dir=tmp_path) as again,
        Client(again.url) as client,
    ):
        assert len(await wires_of(client, again)) == 1  # kept while its remote is away
        assert await resolved(client, again) == UNWIRED
        async with typed_gripper(port=port) as back:
            filled = {"RemoteEndpoint": back.url, "Grip": back.grip, "Opened": back.opened}

            async def written() -> bool:
                return await resolved(client, again) == filled

            await eventually(written, within=10, what="the re-checked wire's members written")


async def test_without_the_option_there_is_no_resolved_object() -> None:
    """A required capability declared without publish_resolved has no Resolved child."""
    async with typed_robot() as robot, Client(robot.url) as client:
        children = await client.get_node(robot.gripper_client.node_id).get_children()
        names = {(await child.read_browse_name()).Name for child in children}
        assert "Resolved" not in names
        assert "Wirings" in names


async def test_a_member_named_like_the_endpoint_variable_is_refused_at_declaration() -> None:
    """A type with a member RemoteEndpoint cannot be published resolved: the names would clash."""
    clashing = CapabilityDefinition(
        "urn:example:capability:clash:1",
        members=(Member("RemoteEndpoint", MemberKind.VARIABLE, data_type="String"),),
    )
    server = await new_server(name="clash")
    host = await ActorHost.attach(server, definitions=[clashing])
    actor = await host.actor(await server.nodes.objects.add_object(host.ns, "Clash"))
    with pytest.raises(ValueError, match="RemoteEndpoint"):
        await actor.require("Client", clashing.type_uri, publish_resolved=True)


async def test_the_kit_passes_a_robot_that_publishes_resolved_members() -> None:
    """The conformance kit's cases all pass on a robot with the option and signature checks."""
    assert PUBLISHED_GRIPPER.type_uri == GRIPPER_URI
    async with typed_gripper() as gripper, typed_robot(publish_resolved=True) as robot:
        report = await run_conformance(robot.url, RunOptions(write=True, remotes=[gripper.url]))
    assert report.failures == ()
    assert report.restored is True
