"""Each refusal of SetWiring, as the status code a plain OPC UA client actually receives."""

from __future__ import annotations

import socket

import pytest
from asyncua import Client, ua

from tests.integration.sdk_cell import (
    GRIPPER,
    call,
    gripper_server,
    listed_wires,
    robot_server,
    status_name,
    wire_gripper,
)
from wired.actor import ActorHost, CapabilityDefinition, endpoint_url, new_server, stop_server


def _free_port() -> int:
    """A port nobody listens on (bound then released)."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


@pytest.mark.parametrize(
    ("args", "expected", "bad_argument"),
    [
        (("NoSuchCapability", "GripServer", "{url}", "{node}", ""), "BadInvalidArgument", 0),
        (("Wiring", "GripServer", "{url}", "{node}", ""), "BadInvalidArgument", 0),
        (("GripperClient", "", "{url}", "{node}", ""), "BadInvalidArgument", 1),
        (
            ("GripperClient", "GripServer", "http://127.0.0.1:80", "{node}", ""),
            "BadInvalidArgument",
            2,
        ),
        (
            ("GripperClient", "GripServer", "opc.tcp://no-port", "{node}", ""),
            "BadInvalidArgument",
            2,
        ),
        (("GripperClient", "GripServer", "{url}", "ns=2;x=what", ""), "BadInvalidArgument", 3),
        (
            ("GripperClient", "GripServer", "{url}", "ns=2;s=capability/Missing", ""),
            "BadNodeIdUnknown",
            3,
        ),
        (("GripperClient", "GripServer", "{url}", "i=85", ""), "BadTypeMismatch", 3),
        (("GripperClient", "OtherId", "{url}", "{node}", ""), "BadTypeMismatch", 1),
    ],
    ids=[
        "unknown-local-capability",
        "wiring-capability-itself",
        "empty-remote-id",
        "not-opc-tcp",
        "no-port",
        "unparseable-node-id",
        "remote-node-missing",
        "remote-not-a-capability",
        "remote-id-differs",
    ],
)
async def test_set_wiring_refuses_bad_arguments_with_a_status_code(
    args: tuple[str, ...], expected: str, bad_argument: int
) -> None:
    """SetWiring returns the documented Bad code, marks the argument at fault, records nothing."""
    async with gripper_server() as gripper, robot_server() as robot, Client(robot.url) as client:
        filled = [a.format(url=gripper.url, node=gripper.capability.node_id) for a in args]
        result = await call(client, robot.wiring, "SetWiring", *filled)
        assert status_name(result) == expected
        marked = [i for i, code in enumerate(result.InputArgumentResults) if not code.is_good()]
        assert marked == [bad_argument]
        assert await listed_wires(client, robot.gripper_client.node_id) == []
        assert robot.changes == []


async def test_wrong_direction_is_a_type_mismatch() -> None:
    """Wiring a provided capability to another provided one is refused with BadTypeMismatch."""
    async with gripper_server() as gripper, robot_server() as robot, Client(robot.url) as client:
        # The robot's PickServer is provided; so is the gripper's GripServer.
        result = await call(
            client,
            robot.wiring,
            "SetWiring",
            "PickServer",
            "GripServer",
            gripper.url,
            gripper.capability.node_id,
            "",
        )
        assert status_name(result) == "BadTypeMismatch"


async def test_wrong_type_is_a_type_mismatch() -> None:
    """Wiring GripperClient to a provided capability of another type is BadTypeMismatch."""
    async with robot_server() as other, robot_server() as robot, Client(robot.url) as client:
        # other's PickServer is provided but of the pick type, not the gripper type.
        result = await call(
            client,
            robot.wiring,
            "SetWiring",
            "GripperClient",
            "PickServer",
            other.url,
            other.pick.node_id,
            "",
        )
        assert status_name(result) == "BadTypeMismatch"


async def test_unreachable_remote_is_a_communication_error() -> None:
    """A remote endpoint with nothing listening is refused with BadCommunicationError."""
    async with robot_server(check_timeout=1.0) as robot, Client(robot.url) as client:
        result = await call(
            client,
            robot.wiring,
            "SetWiring",
            "GripperClient",
            "GripServer",
            f"opc.tcp://127.0.0.1:{_free_port()}",
            "ns=2;s=capability/GripServer",
            "",
        )
        assert status_name(result) == "BadCommunicationError"


async def test_remote_lacking_a_required_member_is_a_type_mismatch() -> None:
    """A provider of the right type that lacks a member the definition requires is refused."""
    server = await new_server(name="half-gripper")
    host = await ActorHost.attach(server, definitions=[GRIPPER])
    idx = await server.register_namespace("urn:example:half")
    device = await server.nodes.objects.add_object(idx, "HalfGripper")
    await device.add_variable(idx, "Opened", True)  # but no Grip method
    actor = await host.actor(device)
    capability = await actor.provide("GripServer", GRIPPER.type_uri)
    await server.start()
    try:
        async with robot_server() as robot, Client(robot.url) as client:
            result = await call(
                client,
                robot.wiring,
                "SetWiring",
                "GripperClient",
                "GripServer",
                endpoint_url(server),
                capability.node_id,
                "",
            )
            assert status_name(result) == "BadTypeMismatch"
    finally:
        await stop_server(server)


async def test_members_are_found_by_browse_name_beside_the_capability() -> None:
    """Without ImplementedBy, the members are resolved among the remote actor's children."""
    server = await new_server(name="plain-gripper")
    host = await ActorHost.attach(server, definitions=[GRIPPER])
    idx = await server.register_namespace("urn:example:plain")
    device = await server.nodes.objects.add_object(idx, "PlainGripper")
    grip = await device.add_method(idx, "Grip", lambda parent: [], [], [])
    await device.add_variable(idx, "Opened", False)
    actor = await host.actor(device)
    capability = await actor.provide("GripServer", GRIPPER.type_uri)
    await server.start()
    try:
        async with robot_server() as robot, Client(robot.url) as client:
            result = await call(
                client,
                robot.wiring,
                "SetWiring",
                "GripperClient",
                "GripServer",
                endpoint_url(server),
                capability.node_id,
                "",
            )
            assert status_name(result) == "Good"
            assert robot.changes[-1].wires[0].members["Grip"] == grip.nodeid.to_string()
    finally:
        await stop_server(server)


async def test_compatible_types_are_accepted() -> None:
    """A remote of another type that the local definition declares compatible is accepted."""
    legacy = "urn:example:capability:gripper:0"
    definition = CapabilityDefinition(
        GRIPPER.type_uri, members=GRIPPER.members, compatible_with=frozenset({legacy})
    )
    server = await new_server(name="legacy-gripper")
    host = await ActorHost.attach(server)
    idx = await server.register_namespace("urn:example:legacy")
    device = await server.nodes.objects.add_object(idx, "LegacyGripper")
    await device.add_method(idx, "Grip", lambda parent: [], [], [])
    await device.add_variable(idx, "Opened", False)
    capability = await (await host.actor(device)).provide("GripServer", legacy)
    await server.start()
    robot_server_ = await new_server(name="robot")
    robot_host = await ActorHost.attach(robot_server_, definitions=[definition])
    robot_node = await robot_server_.nodes.objects.add_object(idx, "Robot")
    robot = await robot_host.actor(robot_node)
    await robot.require("GripperClient", GRIPPER.type_uri)
    await robot_server_.start()
    try:
        from wired.actor import Wire

        await robot_host.set_wiring(
            "GripperClient", Wire("GripServer", endpoint_url(server), capability.node_id)
        )
        assert len(robot_host.capability("GripperClient").wires) == 1
    finally:
        await stop_server(server)
        await stop_server(robot_server_)


async def test_allow_list_refuses_endpoints_not_listed() -> None:
    """With an allow-list, the internal wiring client never contacts an unlisted endpoint."""
    async with gripper_server() as gripper:
        async with (
            robot_server(allowed_endpoints=["opc.tcp://127.0.0.1:4999"]) as robot,
            Client(robot.url) as client,
        ):
            result = await wire_gripper(client, robot, gripper)
            assert status_name(result) == "BadInvalidArgument"
            assert result.InputArgumentResults[2].is_good() is False
        async with (
            robot_server(allowed_endpoints=[gripper.url + "/"]) as robot,
            Client(robot.url) as client,
        ):
            result = await wire_gripper(client, robot, gripper)
            assert status_name(result) == "Good"


async def test_wrong_argument_count_and_types_are_invalid_arguments() -> None:
    """A call with too few arguments or a non-String argument is BadInvalidArgument, not a crash."""
    async with robot_server() as robot, Client(robot.url) as client:
        short = await call(client, robot.wiring, "SetWiring", "GripperClient")
        assert status_name(short) in {"BadInvalidArgument", "BadArgumentsMissing"}
        request = ua.CallMethodRequest()
        request.ObjectId = ua.NodeId.from_string(robot.wiring.node_id)
        request.MethodId = ua.NodeId.from_string(f"{robot.wiring.node_id}/SetWiring")
        request.InputArguments = [ua.Variant(7, ua.VariantType.Int32)] + [
            ua.Variant("x", ua.VariantType.String)
        ] * 4
        [result] = await client.uaclient.call([request])
        assert status_name(result) == "BadInvalidArgument"
