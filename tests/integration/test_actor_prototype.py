"""The prototype dialect: CAPABILITIES/CAPABILITY, WIRING_INFO and SET_WIRING, mixed with native."""

from __future__ import annotations

from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from dataclasses import dataclass

from asyncua import Client, Node, Server, ua

from tests.integration.sdk_cell import GRIPPER, gripper_server
from wired.actor import ActorHost, Capability, endpoint_url, new_server, stop_server
from wired.contract import Prototype


@dataclass
class Station:
    server: Server
    host: ActorHost
    client_unit: Capability
    server_unit: Capability
    url: str


@asynccontextmanager
async def station() -> AsyncIterator[Station]:
    """A server with two prototype functional units: one requires a gripper, one provides one."""
    server = await new_server(name="station")
    host = await ActorHost.attach(server, definitions=[GRIPPER])
    idx = await server.register_namespace("urn:example:station")
    loader = await server.nodes.objects.add_object(idx, "Loader")
    requiring = await host.prototype_unit(
        loader, capability_id="LOADER_CLIENT", type_uri=GRIPPER.type_uri, provided=False
    )
    offering = await server.nodes.objects.add_object(idx, "Offer")
    await offering.add_method(idx, "Grip", lambda parent: [], [], [])
    await offering.add_variable(idx, "Opened", True)
    providing = await host.prototype_unit(
        offering,
        capability_id="OFFER_SERVER",
        type_uri=GRIPPER.type_uri,
        provided=True,
        wiring=False,
    )
    await server.start()
    try:
        yield Station(server, host, requiring, providing, endpoint_url(server))
    finally:
        await host.stop()
        await stop_server(server)


async def _named(node: Node) -> dict[str, Node]:
    return {(await c.read_browse_name()).Name: c for c in await node.get_children()}


async def _set_wiring(client: Client, *args: str) -> str:
    loader = (await _named(client.nodes.objects))["Loader"]
    method = (await _named(loader))[Prototype.SET_WIRING]
    result = await loader.call_method(method, *args)
    assert isinstance(result, str)
    return result


async def _wiring_info(client: Client) -> list[str]:
    loader = (await _named(client.nodes.objects))["Loader"]
    info = await _named((await _named(loader))[Prototype.WIRING_INFO])
    return [
        await info[name].read_value()
        for name in (
            Prototype.REMOTE_CAPABILITY_ID,
            Prototype.REMOTE_ENDPOINT,
            Prototype.REMOTE_NODE_ID,
            Prototype.REMOTE_ROLE,
        )
    ]


async def test_prototype_unit_is_exposed_with_prototype_names() -> None:
    """A plain client finds CAPABILITIES/CAPABILITY with ID, TYPE, ROLE and an empty WIRING_INFO."""
    async with station() as st, Client(st.url) as client:
        loader = await _named((await _named(client.nodes.objects))["Loader"])
        assert {Prototype.CAPABILITIES, Prototype.WIRING_INFO, Prototype.SET_WIRING} <= set(loader)
        capability = (await _named(loader[Prototype.CAPABILITIES]))[Prototype.CAPABILITY]
        values = {n: await v.read_value() for n, v in (await _named(capability)).items()}
        assert values == {"ID": "LOADER_CLIENT", "TYPE": GRIPPER.type_uri, "ROLE": "Required"}
        assert (await _named(capability))["ID"].nodeid.to_string() == f"{st.client_unit.node_id}/ID"
        assert await _wiring_info(client) == ["", "", "", ""]
        offer = await _named((await _named(client.nodes.objects))["Offer"])
        assert Prototype.SET_WIRING not in offer  # wiring=False: provide only


async def test_set_wiring_answers_wiring_completed_and_fills_wiring_info() -> None:
    """SET_WIRING to a native provider answers "Wiring completed" and shows the wire."""
    async with gripper_server() as gripper, station() as st, Client(st.url) as client:
        args = ("LOADER_CLIENT", "GripServer", gripper.url, gripper.capability.node_id, "Default")
        assert await _set_wiring(client, *args) == Prototype.WIRING_COMPLETED
        assert await _wiring_info(client) == list(args[1:])


async def test_set_wiring_errors_are_text_and_empty_endpoint_unsets() -> None:
    """A refused SET_WIRING answers error text; an empty remote endpoint unsets the wire."""
    async with gripper_server() as gripper, station() as st, Client(st.url) as client:
        wrong = await _set_wiring(
            client, "LOADER_CLIENT", "Nope", gripper.url, gripper.capability.node_id, ""
        )
        assert wrong.startswith("BadTypeMismatch:")
        assert "not 'Nope'" in wrong
        other_unit = await _set_wiring(
            client, "SOMEONE_ELSE", "GripServer", gripper.url, "ns=2;i=1", ""
        )
        assert other_unit.startswith("BadInvalidArgument:")
        args = ("LOADER_CLIENT", "GripServer", gripper.url, gripper.capability.node_id, "")
        assert await _set_wiring(client, *args) == Prototype.WIRING_COMPLETED
        assert (
            await _set_wiring(client, "LOADER_CLIENT", "", "", "", "") == Prototype.WIRING_COMPLETED
        )
        assert await _wiring_info(client) == ["", "", "", ""]


async def test_native_requirer_resolves_prototype_members_beside_the_unit() -> None:
    """A native required capability wired to a prototype CAPABILITY finds members in its unit."""
    from tests.integration.sdk_cell import robot_server
    from wired.actor import Wire

    async with station() as st, robot_server() as robot:
        await robot.host.set_wiring(
            "GripperClient", Wire("OFFER_SERVER", st.url, st.server_unit.node_id, "Provided")
        )
        [active] = robot.gripper_client.wires.values()
        assert active.remote is not None
        assert active.remote.dialect == "prototype"
        async with Client(st.url) as client:
            names = {
                name: (await client.get_node(node_id).read_browse_name()).Name
                for name, node_id in active.members.items()
            }
        assert names == {"Grip": "Grip", "Opened": "Opened"}


async def test_prototype_set_wiring_with_wrong_argument_types_is_text_not_a_crash() -> None:
    """SET_WIRING with an Int32 argument answers BadInvalidArgument text."""
    async with station() as st, Client(st.url) as client:
        loader = (await _named(client.nodes.objects))["Loader"]
        method = (await _named(loader))[Prototype.SET_WIRING]
        result = await loader.call_method(
            method, ua.Variant(1, ua.VariantType.Int32), "a", "b", "c", "d"
        )
        assert result.startswith("BadInvalidArgument:")
