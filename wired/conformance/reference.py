"""The kit's reference server: the counterparts of the write cases, built with the SDK.

One asyncua server on ``host`` (127.0.0.1 unless told), port 0, exposing the planned
reference capabilities under one actor. Good counterparts list their members in
ImplementedBy, and those members live outside the actor, so the bare counterpart (no
ImplementedBy) cannot find them by browse name. The actor node itself is the "not a
capability" remote; a NodeId nobody created is the missing one.

STYLE.md names the SDK and the simulator as the only server-side users of asyncua; this
module is a third, on purpose: the counterparts are SDK actors exactly as a vendor builds
them (``ActorHost``), and only the member nodes need the plain asyncua node API.
"""

from __future__ import annotations

import contextlib
from collections.abc import AsyncIterator, Mapping
from dataclasses import dataclass
from typing import Any

from asyncua import Node, ua

from wired.actor import ActorHost, endpoint_url, new_server, stop_server
from wired.conformance.subjects import Member, ReferenceCapability, ReferencePlan, Remote

NAMESPACE_URI = "urn:wired:conformance:reference"
ACTOR_NAME = "ConformanceReference"


@dataclass(frozen=True, slots=True)
class ReferenceServer:
    """The started reference server: where each planned capability lives."""

    endpoint: str
    node_ids: Mapping[str, str]
    """Reference capability Id to its NodeId."""
    actor_node_id: str
    missing_node_id: str

    def remote(self, capability_id: str) -> Remote:
        """The SetWiring arguments that name reference capability ``capability_id``."""
        return Remote(capability_id, self.endpoint, self.node_ids[capability_id], "Conformance")

    def not_a_capability(self) -> Remote:
        """A remote that exists but is an actor, not a capability."""
        return Remote(ACTOR_NAME, self.endpoint, self.actor_node_id, "")

    def missing(self) -> Remote:
        """A remote whose node does not exist."""
        return Remote("ConformanceMissing", self.endpoint, self.missing_node_id, "")


async def _noop(parent: ua.NodeId, *args: Any) -> list[Any]:
    return []


def _arguments(signature: tuple[tuple[str, str], ...]) -> list[ua.Argument]:
    found = []
    for name, data_type in signature:
        argument = ua.Argument()
        argument.Name = name
        argument.DataType = ua.NodeId(getattr(ua.ObjectIds, data_type))
        argument.ValueRank = -1
        found.append(argument)
    return found


async def _member(parent: Node, ns: int, owner: str, member: Member) -> Node:
    node_id = ua.NodeId(f"conformance/members/{owner}/{member.browse_name}", ns)
    name = ua.QualifiedName(member.browse_name, ns)
    if member.node_class == "Method":
        inputs, outputs = _arguments(member.inputs), _arguments(member.outputs)
        return await parent.add_method(node_id, name, _noop, inputs, outputs)
    if member.node_class == "Variable":
        kind = getattr(ua.VariantType, member.data_type or "Int32")
        return await parent.add_variable(node_id, name, ua.Variant(_default(kind), kind))
    return await parent.add_object(node_id, name)


def _default(kind: ua.VariantType) -> Any:
    """A value of built-in type ``kind`` for a member variable: what it holds is no matter."""
    defaults: dict[ua.VariantType, Any] = {
        ua.VariantType.Boolean: False,
        ua.VariantType.String: "",
        ua.VariantType.Float: 0.0,
        ua.VariantType.Double: 0.0,
        ua.VariantType.NodeId: ua.NodeId(),
        ua.VariantType.LocalizedText: ua.LocalizedText(""),
        ua.VariantType.ByteString: b"",
    }
    return defaults.get(kind, 0)


async def _expose(host: ActorHost, plan: ReferencePlan, ns: int) -> tuple[dict[str, str], str]:
    objects = host.server.nodes.objects
    actor_node = await objects.add_object(ua.NodeId("conformance/actor", ns), ACTOR_NAME)
    members_root = await objects.add_object(ua.NodeId("conformance/members", ns), "Members")
    actor = await host.actor(actor_node)
    node_ids: dict[str, str] = {}
    for capability in plan.capabilities:
        node_ids[capability.id] = await _declare(actor, members_root, ns, capability)
    return node_ids, actor_node.nodeid.to_string()


async def _declare(actor: Any, members_root: Node, ns: int, wanted: ReferenceCapability) -> str:
    implemented = []
    if wanted.members:
        holder = await members_root.add_object(
            ua.NodeId(f"conformance/members/{wanted.id}", ns), wanted.id
        )
        implemented = [await _member(holder, ns, wanted.id, m) for m in wanted.members]
    if wanted.provided:
        made = await actor.provide(wanted.id, wanted.type, implemented_by=implemented)
    else:
        made = await actor.require(wanted.id, wanted.type, implemented_by=implemented)
    return str(made.node_id)


@contextlib.asynccontextmanager
async def reference_server(plan: ReferencePlan, *, host: str) -> AsyncIterator[ReferenceServer]:
    """The started reference server of ``plan`` on ``host``, port 0; stopped on exit."""
    server = await new_server(name="wired-conformance-reference", host=host)
    actor_host = await ActorHost.attach(server)
    ns = await server.register_namespace(NAMESPACE_URI)
    node_ids, actor_id = await _expose(actor_host, plan, ns)
    await server.start()
    try:
        yield ReferenceServer(
            endpoint=endpoint_url(server, host),
            node_ids=node_ids,
            actor_node_id=actor_id,
            missing_node_id=ua.NodeId("conformance/no-such-node", ns).to_string(),
        )
    finally:
        await actor_host.stop()
        await stop_server(server)
