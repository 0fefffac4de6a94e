"""Every finding kind, each produced by a fault injected into SDK-built servers on loopback.

The faults are written with raw asyncua next to what the SDK exposes: wires the SDK's
checked SetWiring would refuse, capabilities with missing or mistyped properties, a
duplicate Id. Each kind must appear in the cell, in the tree output and in the JSON.
"""

from __future__ import annotations

import json
import socket
from collections.abc import AsyncIterator
from dataclasses import dataclass

import pytest
import pytest_asyncio
from asyncua import Node, Server

from wired.actor import ActorHost, Wire, endpoint_url, new_server, stop_server
from wired.contract import Native
from wired.model import Cell, FindingKind
from wired.opcua import DiscoveryOptions, discover
from wired.render import render_json, render_tree

GRIPPER = "urn:test:gripper:1"
FOREIGN = "opc.tcp://192.0.2.1:4840"  # TEST-NET-1: never routed, and never contacted

on_module_loop = pytest.mark.asyncio(loop_scope="module")


@dataclass
class Faulty:
    """The running faulty cell: endpoints to discover and the unreachable one."""

    urls: list[str]
    dead: str


def closed_port() -> int:
    """A loopback port nothing listens on (bound, then released)."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


async def add_wire(wirings: Node, ns: int, name: str, values: dict[str, object]) -> None:
    """A wire object written behind the SDK's back (so that no check refuses it)."""
    wire = await wirings.add_object(ns, name)
    for key, value in values.items():
        await wire.add_property(ns, key, value)


async def wire_to(wirings: Node, ns: int, name: str, cap_id: str, url: str, node: str) -> None:
    """A native wire naming ``cap_id`` at ``node`` on ``url``."""
    await add_wire(
        wirings,
        ns,
        name,
        {
            Native.REMOTE_CAPABILITY_ID: cap_id,
            Native.REMOTE_ENDPOINT: url,
            Native.REMOTE_NODE_ID: node,
            Native.REMOTE_ROLE: "",
        },
    )


async def raw_capability(folder: Node, ns: int, name: str, props: dict[str, object]) -> Node:
    """A capability object with exactly ``props`` (any types) and a Wirings folder."""
    node = await folder.add_object(ns, name)
    for key, value in props.items():
        await node.add_property(ns, key, value)
    await node.add_folder(ns, Native.WIRINGS)
    return node


@pytest_asyncio.fixture(scope="module", loop_scope="module")
async def faulty() -> AsyncIterator[Faulty]:
    """A robot wired every wrong way to a gripper server, plus one server that is down."""
    robot_s: Server = await new_server(name="robot")
    gripper_s: Server = await new_server(name="gripper")
    robot_h = await ActorHost.attach(robot_s)
    gripper_h = await ActorHost.attach(gripper_s)
    rns = await robot_s.register_namespace("urn:test:robot")
    gns = await gripper_s.register_namespace("urn:test:gripper")

    robot = await robot_h.actor(await robot_s.nodes.objects.add_object(rns, "Robot"))
    await robot.enable_wiring()
    caps = {
        name: await robot.require(name, GRIPPER)
        for name in (
            "Unwired",
            "Good",
            "Foreign",
            "ToDeadServer",
            "ToMissingNode",
            "ToVendorNode",
            "WrongId",
            "First",
            "Second",
            "BadWire",
        )
    }
    mistyped = await robot.require("Mistyped", "urn:test:camera:1")
    both_provided = await robot.provide("AlsoProvided", GRIPPER)

    gripper_node = await gripper_s.nodes.objects.add_object(gns, "Gripper")
    gripper = await gripper_h.actor(gripper_node)
    grip = await gripper.provide("GripServer", GRIPPER)
    exclusive = await gripper.provide("Exclusive", GRIPPER, max_wirings=1)
    await gripper.enable_wiring()  # so the gripper's silence about a consumer is a finding
    legacy = await gripper_s.nodes.objects.add_object(gns, "Legacy")
    folder = await legacy.add_folder(gns, Native.CAPABILITIES)
    await raw_capability(folder, gns, "NoId", {Native.TYPE: GRIPPER, Native.PROVIDED: True})
    await raw_capability(
        folder,
        gns,
        "StringProvided",
        {Native.ID: "S", Native.TYPE: GRIPPER, Native.PROVIDED: "yes"},
    )
    for name in ("DupA", "DupB"):
        await raw_capability(
            folder, gns, name, {Native.ID: "Dup", Native.TYPE: GRIPPER, Native.PROVIDED: True}
        )

    await robot_s.start()
    await gripper_s.start()
    robot_url, gripper_url = endpoint_url(robot_s), endpoint_url(gripper_s)
    dead = f"opc.tcp://127.0.0.1:{closed_port()}"
    await robot_h.set_wiring("Good", Wire("GripServer", gripper_url, grip.node_id))
    await gripper_h.set_wiring("GripServer", Wire("Good", robot_url, caps["Good"].node_id))

    def wirings(capability: object) -> Node:
        return capability.nodes.wirings  # type: ignore[attr-defined, no-any-return]

    vendor = gripper_node.nodeid.to_string()
    await wire_to(wirings(caps["Foreign"]), rns, "W", "Far", FOREIGN, "ns=2;s=Far")
    await wire_to(wirings(caps["ToDeadServer"]), rns, "W", "X", dead, "ns=2;s=X")
    await wire_to(wirings(caps["ToMissingNode"]), rns, "W", "X", gripper_url, "ns=2;s=Nope")
    await wire_to(wirings(caps["ToVendorNode"]), rns, "W", "Gripper", gripper_url, vendor)
    await wire_to(wirings(caps["WrongId"]), rns, "W", "NotIt", gripper_url, grip.node_id)
    await wire_to(wirings(caps["First"]), rns, "W", "Exclusive", gripper_url, exclusive.node_id)
    await wire_to(wirings(caps["Second"]), rns, "W", "Exclusive", gripper_url, exclusive.node_id)
    await wire_to(wirings(mistyped), rns, "W", "GripServer", gripper_url, grip.node_id)
    await wire_to(wirings(both_provided), rns, "W", "GripServer", gripper_url, grip.node_id)
    await wire_to(wirings(caps["BadWire"]), rns, "W", "GripServer", "garbage!!", grip.node_id)
    yield Faulty(urls=[robot_url, gripper_url, dead], dead=dead)
    for host, server in ((robot_h, robot_s), (gripper_h, gripper_s)):
        await host.stop()
        await stop_server(server)


def kinds_of(cell: Cell, capability_id: str | None) -> set[tuple[FindingKind, str]]:
    """The (kind, reason) of the findings on one capability."""
    return {(f.kind, f.reason) for f in cell.findings if f.capability_id == capability_id}


async def discovered(faulty: Faulty, **options: float) -> Cell:
    """The faulty cell as discovery sees it."""
    return await discover(faulty.urls, options=DiscoveryOptions(timeout=3, **options))  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("capability_id", "expected"),
    [
        ("Unwired", {(FindingKind.UNWIRED_REQUIRED, "NoWire")}),
        ("Foreign", {(FindingKind.FOREIGN_WIRE, "EndpointNotDiscovered")}),
        ("ToDeadServer", {(FindingKind.DANGLING_WIRE, "RemoteUnreachable")}),
        ("ToMissingNode", {(FindingKind.DANGLING_WIRE, "RemoteNodeMissing")}),
        ("ToVendorNode", {(FindingKind.DANGLING_WIRE, "NotACapability")}),
        (
            "WrongId",
            {
                (FindingKind.DANGLING_WIRE, "IdDiffers"),
                (FindingKind.SIDES_DISAGREE, "ProviderSilent"),
            },
        ),
        (
            "Mistyped",
            {
                (FindingKind.TYPE_MISMATCH, "IncompatibleTypes"),
                (FindingKind.SIDES_DISAGREE, "ProviderSilent"),
            },
        ),
        ("AlsoProvided", {(FindingKind.WRONG_DIRECTION, "SameDirection")}),
        ("Exclusive", {(FindingKind.OVER_MAX_WIRINGS, "TooManyConsumers")}),
        ("First", {(FindingKind.SIDES_DISAGREE, "ProviderSilent")}),
        (
            "BadWire",
            {
                (FindingKind.MALFORMED_WIRE, "BadProperties"),
                (FindingKind.UNWIRED_REQUIRED, "NoWire"),
            },
        ),
        ("Dup", {(FindingKind.DUPLICATE_CAPABILITY_ID, "DuplicateId")}),
        ("S", {(FindingKind.MALFORMED_CAPABILITY, "NotUsable")}),
        ("Good", set()),
        ("GripServer", set()),
    ],
)
@on_module_loop
async def test_injected_fault_yields_its_finding(
    faulty: Faulty, capability_id: str, expected: set[tuple[FindingKind, str]]
) -> None:
    """Each injected fault is found on the capability it was injected into, and nothing else."""
    cell = await discovered(faulty)
    assert kinds_of(cell, capability_id) == expected


@on_module_loop
async def test_capability_without_id_is_left_out_with_a_finding(faulty: Faulty) -> None:
    """A capability missing its Id is not in the cell but named by its browse path."""
    cell = await discovered(faulty)
    [finding] = [f for f in cell.findings if f.browse_path and f.browse_path.endswith("/NoId")]
    assert finding.kind is FindingKind.MALFORMED_CAPABILITY
    assert "Id is missing" in finding.message
    assert all(not c.browse_path.endswith("/NoId") for _, _, c in cell.capabilities())


@on_module_loop
async def test_every_finding_kind_appears_in_tree_and_json(faulty: Faulty) -> None:
    """All twelve kinds occur (node limit with a low max_nodes) and both outputs show them."""
    cell = await discovered(faulty)
    limited = await discovered(faulty, max_nodes=30)
    kinds = {f.kind for f in cell.findings} | {f.kind for f in limited.findings}
    assert kinds == set(FindingKind)
    for one in (cell, limited):
        tree = render_tree(one)
        unfolded = " ".join(line.lstrip("│ ") for line in tree.splitlines())  # lines of ≤100
        document = json.loads(render_json(one))
        assert document["schema"] == "wired.discovery/v1"
        assert {f["kind"] for f in document["findings"]} == {f.kind.value for f in one.findings}
        for finding in one.findings:
            assert f"! {finding.kind.value}" in tree
            assert finding.message in unfolded


@on_module_loop
async def test_foreign_endpoint_is_never_contacted(faulty: Faulty) -> None:
    """A wire to a server outside the list leaves that server out of the cell entirely."""
    cell = await discovered(faulty)
    assert FOREIGN not in {s.endpoint for s in cell.servers}
    [wire] = [w for w in cell.wires if w.provider.endpoint == FOREIGN]
    assert not wire.provider.discovered
    assert wire.findings == (FindingKind.FOREIGN_WIRE,)


@on_module_loop
async def test_node_limit_stops_the_browse_with_a_finding(faulty: Faulty) -> None:
    """A low node limit truncates a server's browse and says so."""
    cell = await discovered(faulty, max_nodes=30)
    truncated = [s for s in cell.servers if s.truncated]
    assert truncated
    assert all(s.nodes_browsed <= 30 for s in truncated)
    assert FindingKind.NODE_LIMIT_REACHED in {f.kind for f in cell.findings}
