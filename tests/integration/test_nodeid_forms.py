"""NodeIds compared as nodes on real servers: a wire written ``nsu=<uri>;...`` is in place.

An SDK robot is wired to an SDK gripper with the gripper capability's NodeId written with
its namespace URI instead of its index; discovery must resolve that wire to the capability
it finds as ``ns=<index>;...``, and ``wired plan`` must see nothing to change.
"""

from __future__ import annotations

import io
from pathlib import Path

from asyncua import Client, ua

from tests.integration.sdk_cell import Gripper, call, gripper_server, robot_server, status_name
from wired.commands.plan import plan_once
from wired.model.actual import actual_from_cell
from wired.model.desired import Desired, DesiredWire, Ref
from wired.model.plan import plan
from wired.opcua.discovery import Discoverer

SPEC = """\
apiVersion: wired/v1
kind: WiringSpec
metadata: {{name: nodeid-forms}}
servers:
  gripper: {{endpoint: "{gripper}"}}
  robot:   {{endpoint: "{robot}"}}
wires:
  - {{required: robot/GripperClient, provided: gripper/GripServer}}
policy: {{prune: true}}
"""


async def by_uri(gripper: Gripper) -> str:
    """The gripper capability's NodeId written ``nsu=<uri>;...``, from the server's array."""
    node_id = ua.NodeId.from_string(gripper.capability.node_id)
    async with Client(gripper.url) as client:
        namespaces = await client.get_namespace_array()
    return f"nsu={namespaces[node_id.NamespaceIndex]};s={node_id.Identifier}"


async def test_a_wire_by_namespace_uri_is_discovered_and_planned_as_in_place(
    tmp_path: Path,
) -> None:
    """An SDK actor wired with ``nsu=`` is found wired to GripServer and plan has no changes."""
    async with gripper_server() as gripper, robot_server() as robot:
        remote = await by_uri(gripper)
        assert remote.startswith("nsu=")
        assert remote != gripper.capability.node_id
        async with Client(robot.url) as client:
            args = ("GripperClient", "GripServer", gripper.url, remote, "Default")
            assert status_name(await call(client, robot.wiring, "SetWiring", *args)) == "Good"

        cell = await Discoverer().discover([gripper.url, robot.url])
        assert all(len(s.namespaces) > 2 for s in cell.servers)
        [wire] = cell.wires
        assert (wire.consumer.capability_id, wire.provider.capability_id) == (
            "GripperClient",
            "GripServer",
        )
        assert wire.provider.discovered
        assert wire.provider.node_id == gripper.capability.node_id
        assert cell.findings == ()

        desired = Desired(
            endpoints={"gripper": gripper.url, "robot": robot.url},
            wires=(DesiredWire(Ref("robot", "GripperClient"), Ref("gripper", "GripServer")),),
        )
        assert plan(desired, actual_from_cell(cell, desired)).actions == ()

        spec = tmp_path / "cell.yaml"
        spec.write_text(SPEC.format(gripper=gripper.url, robot=robot.url))
        out = io.StringIO()
        assert await plan_once(spec, detailed_exitcode=True, out=out) == 0, out.getvalue()


async def test_the_sdk_refuses_a_namespace_uri_the_remote_lacks() -> None:
    """SetWiring with ``nsu=`` naming no namespace of the remote is BadNodeIdUnknown."""
    async with gripper_server() as gripper, robot_server() as robot, Client(robot.url) as client:
        node_id = ua.NodeId.from_string(gripper.capability.node_id)
        remote = f"nsu=urn:nobody:here;s={node_id.Identifier}"
        args = ("GripperClient", "GripServer", gripper.url, remote, "")
        result = await call(client, robot.wiring, "SetWiring", *args)
        assert status_name(result) == "BadNodeIdUnknown"
        assert robot.changes == []
