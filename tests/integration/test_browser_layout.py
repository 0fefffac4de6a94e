"""The scan on a session's last layout, and the targeted rescan of a wire list, equal the
level-by-level reference scan: on both dialects, the lab cell, after wires are set and
cleared, and after the address space grows.

The reference below is the browser's walk as it was before layouts: one Browse per level
from the Root, then one Read of every property, on the same Browse and Read primitives.
"""

from __future__ import annotations

from collections.abc import AsyncIterator
from dataclasses import dataclass, replace

import pytest
import pytest_asyncio
from asyncua import Client, Server, ua

from wired.actor import ActorHost, Wire, endpoint_url, new_server, stop_server
from wired.contract import Native
from wired.model.address_space import (
    BrowsedNode,
    BrowsedTree,
    assemble,
    variables_to_read,
    wants_variables,
)
from wired.model.scan import ServerScan
from wired.opcua.browser import ROOT, ServerBrowser, SessionMemory, value_of
from wired.opcua.settings import DiscoveryOptions
from wired.sim import start_cell

GRIPPER = "urn:test:gripper:1"
SYNC = "urn:test:pallet-sync:1"
NAMESPACE_ARRAY = ua.NodeId(ua.ObjectIds.Server_NamespaceArray)
SERVER_ARRAY = ua.NodeId(ua.ObjectIds.Server_ServerArray)

on_module_loop = pytest.mark.asyncio(loop_scope="module")


async def reference_scan(client: Client, endpoint: str) -> ServerScan:
    """The whole tree browsed level by level from the Root, then every property read, each
    answer decoded by asyncua."""
    session = client.uaclient
    tree = BrowsedTree()
    root_id = str(ROOT.to_string())
    tree.add(BrowsedNode(root_id, None, "Root", "Root", "Object"))
    ids: dict[str, ua.NodeId] = {}
    frontier: list[tuple[str, ua.NodeId, bool]] = [(root_id, ROOT, False)]
    skipped = DiscoveryOptions().skipped
    while frontier:
        parameters = ua.BrowseParameters()
        parameters.NodesToBrowse = [ServerBrowser._description(n, full) for _, n, full in frontier]
        answers = await session.browse(parameters)
        next_frontier: list[tuple[str, ua.NodeId, bool]] = []
        for (parent_id, _, _), answer in zip(frontier, answers, strict=True):
            assert not answer.ContinuationPoint
            parent = tree.nodes[parent_id]
            for reference in answer.References:
                target = reference.NodeId
                node_id = str(target.to_string())
                if getattr(target, "ServerIndex", 0) or node_id in tree.nodes or node_id in skipped:
                    continue
                name = reference.BrowseName.Name
                node = BrowsedNode(
                    node_id,
                    parent_id,
                    name,
                    reference.DisplayName.Text or name,
                    ua.NodeClass(reference.NodeClass).name,
                )
                tree.add(node)
                plain = ua.NodeId(target.Identifier, target.NamespaceIndex, target.NodeIdType)
                ids[node_id] = plain
                if node.node_class == "Object":
                    next_frontier.append((node_id, plain, wants_variables(node, parent)))
        frontier = next_frontier
    wanted = variables_to_read(tree)
    parameters = ua.ReadParameters()
    parameters.NodesToRead = [
        ServerBrowser._read_id(node)
        for node in [*(ids[n] for n in wanted), NAMESPACE_ARRAY, SERVER_ARRAY]
    ]
    *answers, namespaces, servers = [value_of(data) for data in await session.read(parameters)]
    assert isinstance(namespaces.value, tuple)
    assert isinstance(servers.value, tuple)
    return replace(
        assemble(endpoint, tree, dict(zip(wanted, answers, strict=True)), max_nodes=50_000),
        namespaces=tuple(str(uri) for uri in namespaces.value),
        application_uri=str(servers.value[0]),
    )


def same(scan: ServerScan | None) -> ServerScan | None:
    """The scan without its request count (the only thing a layout may change)."""
    return None if scan is None else replace(scan, requests=0)


@dataclass
class Machines:
    """Three servers of both dialects, their SDK hosts, and a client session to each."""

    servers: dict[str, Server]
    hosts: dict[str, ActorHost]
    urls: dict[str, str]
    clients: dict[str, Client]
    node_ids: dict[str, str]
    """Capability NodeIds by capability id."""


@pytest_asyncio.fixture(scope="module", loop_scope="module")
async def machines() -> AsyncIterator[Machines]:
    """Robot (native, a child actor), gripper (native and prototype), conveyor (prototype)."""
    names = ("robot", "gripper", "conveyor")
    servers = {n: await new_server(name=n) for n in names}
    hosts = {n: await ActorHost.attach(s) for n, s in servers.items()}
    ns = {n: await s.register_namespace(f"urn:test:{n}") for n, s in servers.items()}
    robot_node = await servers["robot"].nodes.objects.add_object(ns["robot"], "Robot")
    robot = await hosts["robot"].actor(robot_node)
    client_cap = await robot.require("GripperClient", GRIPPER, role="Default")
    await robot.enable_wiring()
    arm = await hosts["robot"].actor(await robot_node.add_object(ns["robot"], "Arm"))
    await arm.provide("ArmMotion", "urn:test:arm-motion:1", role="LEFT")
    vendor = await servers["gripper"].nodes.objects.add_object(ns["gripper"], "Vendor")
    gripper = await hosts["gripper"].actor(await vendor.add_object(ns["gripper"], "Gripper"))
    grip = await gripper.provide("GripServer", GRIPPER, max_wirings=1)
    await gripper.enable_wiring()
    turntable = await servers["gripper"].nodes.objects.add_object(ns["gripper"], "Turntable")
    provider = await hosts["gripper"].prototype_unit(
        await turntable.add_object(ns["gripper"], "TurningFU"),
        capability_id="TurntableSync",
        type_uri=SYNC,
        provided=True,
    )
    consumer = await hosts["conveyor"].prototype_unit(
        await servers["conveyor"].nodes.objects.add_object(ns["conveyor"], "ConveyorFU"),
        capability_id="ConveyorSync",
        type_uri=SYNC,
        provided=False,
    )
    for server in servers.values():
        await server.start()
    urls = {n: endpoint_url(s) for n, s in servers.items()}
    clients = {n: Client(url) for n, url in urls.items()}
    for client in clients.values():
        await client.connect()
    node_ids = {
        "GripperClient": client_cap.node_id,
        "GripServer": grip.node_id,
        "TurntableSync": provider.node_id,
        "ConveyorSync": consumer.node_id,
    }
    yield Machines(servers, hosts, urls, clients, node_ids)
    for client in clients.values():
        await client.disconnect()
    for name, server in servers.items():
        await hosts[name].stop()
        await stop_server(server)


async def wire_all(m: Machines) -> None:
    """Every wire the three servers can hold, listed at both ends."""
    await m.hosts["robot"].set_wiring(
        "GripperClient", Wire("GripServer", m.urls["gripper"], m.node_ids["GripServer"], "")
    )
    await m.hosts["gripper"].set_wiring(
        "GripServer",
        Wire("GripperClient", m.urls["robot"], m.node_ids["GripperClient"], "Default"),
    )
    await m.hosts["conveyor"].set_wiring(
        "ConveyorSync",
        Wire("TurntableSync", m.urls["gripper"], m.node_ids["TurntableSync"], "Provided"),
    )
    await m.hosts["gripper"].set_wiring(
        "TurntableSync",
        Wire("ConveyorSync", m.urls["conveyor"], m.node_ids["ConveyorSync"], "Required"),
    )


async def wires_folder(client: Client, capability_node_id: str) -> str:
    """The NodeId of a native capability's Wirings folder."""
    for child in await client.get_node(capability_node_id).get_children():
        if (await child.read_browse_name()).Name == Native.WIRINGS:
            return str(child.nodeid.to_string())
    raise AssertionError(f"{capability_node_id} has no Wirings folder")


@on_module_loop
async def test_a_layout_scan_equals_the_reference_in_two_requests(machines: Machines) -> None:
    """On both dialects, the first scan of a session and every one after (on its layout)
    equal the reference scan; once the layout is known a scan is one Browse and one Read."""
    await wire_all(machines)
    for name, client in machines.clients.items():
        memory = SessionMemory()
        reference = await reference_scan(client, machines.urls[name])
        assert reference.capabilities
        assert reference.namespaces
        for _ in range(2):
            browser = ServerBrowser(client.uaclient, options=DiscoveryOptions(), limits=memory)
            assert same(await browser.scan(machines.urls[name])) == same(reference), name
        again = ServerBrowser(client.uaclient, options=DiscoveryOptions(), limits=memory)
        await again.scan(machines.urls[name])
        assert again.requests == 2, name


@on_module_loop
async def test_wires_set_and_cleared_are_seen_by_both_scans(machines: Machines) -> None:
    """After wires are cleared and set again at both dialects, the scan on the old layout
    and the targeted rescan of each changed capability (or its Wirings folder) equal a
    reference scan made then."""
    await wire_all(machines)
    memory = SessionMemory()
    options = DiscoveryOptions()
    for name, client in machines.clients.items():
        await ServerBrowser(client.uaclient, options=options, limits=memory).scan(name)
    changed = {
        "robot": ["GripperClient"],
        "gripper": ["GripServer", "TurntableSync"],
        "conveyor": ["ConveyorSync"],
    }
    for step in ("clear", "set"):
        if step == "clear":
            for name, capabilities in changed.items():
                for capability in capabilities:
                    await machines.hosts[name].clear_wiring(capability)
        else:
            await wire_all(machines)
        for name, capabilities in changed.items():
            client = machines.clients[name]
            affected = [machines.node_ids[c] for c in capabilities]
            if step == "set":  # named by the native capabilities' Wirings folders instead
                native = ("GripperClient", "GripServer")
                affected = [
                    await wires_folder(client, node_id) if capability in native else node_id
                    for node_id, capability in zip(affected, capabilities, strict=True)
                ]
            reference = await reference_scan(client, name)
            rescan = ServerBrowser(client.uaclient, options=options, limits=memory)
            assert same(await rescan.rescan(name, affected)) == same(reference), (step, name)
            assert rescan.requests <= 4, (step, name)
            full = ServerBrowser(client.uaclient, options=options, limits=memory)
            assert same(await full.scan(name)) == same(reference), (step, name)
            listed = [
                value.value
                for c in reference.capabilities
                for wire in c.wires
                for value in wire.properties.values()
            ]
            assert (step == "set") == any(listed), (step, name)  # the change is in the scan


@on_module_loop
async def test_a_grown_address_space_is_walked_beyond_the_layout(machines: Machines) -> None:
    """Objects and a namespace added after the layout was made are found by the next scan
    as by the reference; a rescan then refuses (the namespace array moved), as it does for
    a node that is no capability, and a whole scan is due."""
    client, server = machines.clients["robot"], machines.servers["robot"]
    memory = SessionMemory()
    options = DiscoveryOptions()
    await ServerBrowser(client.uaclient, options=options, limits=memory).scan("robot")
    robot = machines.node_ids["GripperClient"]
    stranger = ServerBrowser(client.uaclient, options=options, limits=memory)
    assert await stranger.rescan("robot", ["ns=1;s=nothing-here"]) is None
    ns = await server.register_namespace("urn:test:robot:later")
    cell = await server.nodes.objects.add_object(ns, "LaterCell")
    await (await cell.add_object(ns, "Station")).add_variable(ns, "Speed", 1.5)
    rescan = ServerBrowser(client.uaclient, options=options, limits=memory)
    assert await rescan.rescan("robot", [robot]) is None
    reference = await reference_scan(client, "robot")
    assert "urn:test:robot:later" in reference.namespaces
    grown = ServerBrowser(client.uaclient, options=options, limits=memory)
    assert same(await grown.scan("robot")) == same(reference)
    assert grown.requests > 2  # the new objects were asked for beyond the layout


@on_module_loop
async def test_the_lab_cell_scans_equal_the_reference_when_wired() -> None:
    """Every machine of the lab cell (prototype stations, native turntables and plotters):
    the scan on its layout and, after the cell is wired, the rescan of each turntable
    capability whose wires changed equal the reference."""
    async with start_cell(proxies=False) as cell:
        options = DiscoveryOptions()
        memory = SessionMemory()
        clients = {m: Client(cell.endpoint(m)) for m in cell.machines}
        for client in clients.values():
            await client.connect()
        try:
            for machine, client in clients.items():
                reference = await reference_scan(client, machine)
                for _ in range(2):
                    browser = ServerBrowser(client.uaclient, options=options, limits=memory)
                    assert same(await browser.scan(machine)) == same(reference), machine
            await cell.wire_correctly()
            changed: dict[str, list[str]] = {}
            for wire in cell.plan():
                node_id = cell.capability_node_id(wire.turntable, wire.local_capability_id)
                changed.setdefault(wire.turntable, []).append(node_id)
            assert changed
            for turntable, affected in changed.items():
                client = clients[turntable]
                rescan = ServerBrowser(client.uaclient, options=options, limits=memory)
                scan = await rescan.rescan(turntable, affected)
                assert same(scan) == same(await reference_scan(client, turntable)), turntable
            for machine, client in clients.items():
                browser = ServerBrowser(client.uaclient, options=options, limits=memory)
                assert same(await browser.scan(machine)) == same(
                    await reference_scan(client, machine)
                )
        finally:
            for client in clients.values():
                await client.disconnect()
