"""Discovery against SDK-built servers on loopback: the recovered cell equals what was exposed.

Three servers (port 0 on 127.0.0.1) expose both dialects, a child actor, wires set through
the SDK's own checked SetWiring path, listed by one or both ends. Discovery must recover
exactly the actors, capabilities and wires the SDK objects describe, with no finding.
"""

from __future__ import annotations

import socket
from collections.abc import AsyncIterator
from dataclasses import dataclass

import pytest
import pytest_asyncio
from asyncua import Server

from wired.actor import ActorHost, Wire, endpoint_url, new_server, stop_server
from wired.contract import Dialect
from wired.model import Actor, Cell, FindingKind, ReportedBy
from wired.model.addressing import normalise_endpoint
from wired.opcua import DiscoveryOptions, discover

GRIPPER = "urn:test:gripper:1"
MOTION = "urn:test:arm-motion:1"
SYNC = "urn:test:pallet-sync:1"

on_module_loop = pytest.mark.asyncio(loop_scope="module")


@dataclass
class Exposed:
    """The three running servers and what the SDK says each exposes."""

    urls: list[str]
    capabilities: set[tuple[str, str, str, str, bool, Dialect]]
    actors: set[tuple[str, str, str | None]]
    wires: set[tuple[str, str, str, str, ReportedBy]]


def closed_port() -> int:
    """A loopback port nothing listens on (bound, then released)."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


@pytest_asyncio.fixture(scope="module", loop_scope="module")
async def cell() -> AsyncIterator[Exposed]:
    """Robot (native, with a child actor), gripper (native + prototype), conveyor (prototype)."""
    servers: list[Server] = [await new_server(name=n) for n in ("robot", "gripper", "conveyor")]
    hosts = [await ActorHost.attach(s) for s in servers]
    robot_s, gripper_s, conveyor_s = servers
    robot_h, gripper_h, conveyor_h = hosts
    ns = [await s.register_namespace(f"urn:test:{i}") for i, s in enumerate(servers)]

    robot_node = await robot_s.nodes.objects.add_object(ns[0], "Robot")
    robot = await robot_h.actor(robot_node)
    client = await robot.require("GripperClient", GRIPPER, role="Default")
    await robot.enable_wiring()
    arm = await robot_h.actor(await robot_node.add_object(ns[0], "Arm"))
    motion = await arm.provide("ArmMotion", MOTION, role="LEFT")

    vendor = await gripper_s.nodes.objects.add_object(ns[1], "Vendor")
    for number in range(5):  # vendor nodes to browse through
        await (await vendor.add_object(ns[1], f"Axis{number}")).add_variable(ns[1], "Pos", 0.0)
    gripper_node = await vendor.add_object(ns[1], "Gripper")
    grip_method = await gripper_node.add_method(ns[1], "Grip", lambda parent: [])
    gripper = await gripper_h.actor(gripper_node)
    server_cap = await gripper.provide(
        "GripServer", GRIPPER, max_wirings=1, implemented_by=[grip_method]
    )
    await gripper.enable_wiring()
    turntable = await gripper_s.nodes.objects.add_object(ns[1], "Turntable")
    sync_provider = await gripper_h.prototype_unit(
        await turntable.add_object(ns[1], "TurningFU"),
        capability_id="TurntableSync",
        type_uri=SYNC,
        provided=True,
    )
    conveyor_unit = await conveyor_s.nodes.objects.add_object(ns[2], "ConveyorFU")
    sync_consumer = await conveyor_h.prototype_unit(
        conveyor_unit, capability_id="ConveyorSync", type_uri=SYNC, provided=False
    )
    for server in servers:
        await server.start()
    urls = [endpoint_url(s) for s in servers]
    robot_url, gripper_url, conveyor_url = urls
    await robot_h.set_wiring(
        "GripperClient", Wire("GripServer", gripper_url, server_cap.node_id, "")
    )
    await gripper_h.set_wiring(
        "GripServer", Wire("GripperClient", robot_url, client.node_id, "Default")
    )
    await conveyor_h.set_wiring(
        "ConveyorSync", Wire("TurntableSync", gripper_url, sync_provider.node_id, "Provided")
    )
    await gripper_h.set_wiring(
        "TurntableSync", Wire("ConveyorSync", conveyor_url, sync_consumer.node_id, "Required")
    )
    capabilities = {
        (url, c.id, c.type, c.node_id, c.provided, c.dialect)
        for url, host in zip(urls, hosts, strict=True)
        for c in host.capabilities.values()
    } | {
        (url, a.wiring.id, a.wiring.type, a.wiring.node_id, True, Dialect.NATIVE)
        for url, host in zip(urls, hosts, strict=True)
        for a in host.actors
        if a.wiring is not None
    }
    actors = {
        (robot_url, "/Objects/Robot", None),
        (robot_url, "/Objects/Robot/Arm", "/Objects/Robot"),
        (gripper_url, "/Objects/Vendor/Gripper", None),
        (gripper_url, "/Objects/Turntable/TurningFU", None),
        (conveyor_url, "/Objects/ConveyorFU", None),
    }
    wires = {
        ("GripperClient", robot_url, "GripServer", gripper_url, ReportedBy.BOTH),
        ("ConveyorSync", conveyor_url, "TurntableSync", gripper_url, ReportedBy.BOTH),
    }
    assert motion.provided
    yield Exposed(urls=urls, capabilities=capabilities, actors=actors, wires=wires)
    for host, server in zip(hosts, servers, strict=True):
        await host.stop()
        await stop_server(server)


def recovered_capabilities(found: Cell) -> set[tuple[str, str, str, str, bool, Dialect]]:
    """The (server, id, type, node, provided, dialect) of every discovered capability."""
    return {
        (s.endpoint, c.id, c.type, c.node_id, c.provided, c.dialect)
        for s, _, c in found.capabilities()
    }


def recovered_actors(found: Cell) -> set[tuple[str, str, str | None]]:
    """The (server, path, parent actor's path) of every discovered actor."""
    result: set[tuple[str, str, str | None]] = set()

    def visit(endpoint: str, actor: Actor, parent: str | None) -> None:
        result.add((endpoint, actor.browse_path, parent))
        for child in actor.children:
            visit(endpoint, child, actor.browse_path)

    for server in found.servers:
        for root in server.actors:
            visit(server.endpoint, root, None)
    return result


@on_module_loop
async def test_recovers_exposed_capabilities_of_both_dialects(cell: Exposed) -> None:
    """Every capability the SDK exposes is discovered with its id, type, node, side and dialect."""
    found = await discover(cell.urls)
    assert recovered_capabilities(found) == cell.capabilities


@on_module_loop
async def test_recovers_actor_tree_with_child_actor(cell: Exposed) -> None:
    """Actors are the parents of capabilities folders, and a nested one is a child actor."""
    found = await discover(cell.urls)
    assert recovered_actors(found) == cell.actors


@on_module_loop
async def test_recovers_wires_with_reporting_sides(cell: Exposed) -> None:
    """Wires listed by both ends merge into one wire reported by both, across dialects."""
    found = await discover(cell.urls)
    wires = {
        (
            w.consumer.capability_id,
            w.consumer.endpoint,
            w.provider.capability_id,
            w.provider.endpoint,
            w.reported_by,
        )
        for w in found.wires
    }
    assert wires == cell.wires
    assert all(w.resolved for w in found.wires)


@on_module_loop
async def test_consistent_cell_has_no_findings(cell: Exposed) -> None:
    """A cell wired through the SDK's checked path has nothing wrong with it."""
    found = await discover(cell.urls)
    assert found.findings == ()


@on_module_loop
async def test_records_details_of_capabilities_and_wiring_endpoints(cell: Exposed) -> None:
    """Role, MaxWirings, ImplementedBy and the Wiring endpoint's methods come through."""
    found = await discover(cell.urls)
    by_id = {c.id: c for _, _, c in found.capabilities()}
    assert by_id["GripServer"].max_wirings == 1
    assert len(by_id["GripServer"].implemented_by) == 1
    assert by_id["GripperClient"].role == "Default"
    assert by_id["ArmMotion"].role == "LEFT"
    endpoints = {
        a.browse_path: a.wiring.methods
        for s in found.servers
        for a in s.all_actors()
        if a.wiring is not None
    }
    assert endpoints == {
        "/Objects/Robot": ("ClearWiring", "SetWiring"),
        "/Objects/Vendor/Gripper": ("ClearWiring", "SetWiring"),
        "/Objects/Turntable/TurningFU": ("SET_WIRING",),
        "/Objects/ConveyorFU": ("SET_WIRING",),
    }


@on_module_loop
async def test_unreachable_server_does_not_hide_the_others(cell: Exposed) -> None:
    """A closed port is reported unreachable while the listed servers are still recovered."""
    dead = f"opc.tcp://127.0.0.1:{closed_port()}"
    found = await discover(
        [cell.urls[0], dead, *cell.urls[1:]], options=DiscoveryOptions(timeout=3)
    )
    assert [s.reachable for s in found.servers] == [True, False, True, True]
    assert recovered_capabilities(found) == cell.capabilities
    assert [f.kind for f in found.findings] == [FindingKind.SERVER_UNREACHABLE]
    assert found.findings[0].server == dead


@on_module_loop
async def test_each_server_is_scanned_in_few_requests(cell: Exposed) -> None:
    """Requests per server stay at tree depth plus a small constant, whatever the nodes."""
    found = await discover(cell.urls)
    for server in found.servers:
        assert server.requests <= 10, server


@on_module_loop
async def test_same_endpoint_twice_is_scanned_once(cell: Exposed) -> None:
    """Two spellings of one endpoint are one server in the cell."""
    shouting = cell.urls[0].upper().replace("OPC.TCP", "opc.tcp") + "/"
    found = await discover([cell.urls[0], shouting])
    assert [normalise_endpoint(s.endpoint) for s in found.servers] == [cell.urls[0]]
