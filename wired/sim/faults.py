"""Malformed capabilities: what a buggy vendor server exposes, for discovery to cope with.

Written with plain asyncua calls on purpose: the SDK refuses to build such nodes. A
malformation lasts until the machine restarts (its node set is built afresh).
"""

from __future__ import annotations

import enum

from asyncua import Node, Server, ua

from wired.contract import Native, Prototype
from wired.sim.protocol import SYNC_TYPE_URI

BROKEN_ID = "BrokenSync"


class Malformation(enum.StrEnum):
    """What is wrong with the capability."""

    MISSING_ID = "missing_id"
    """No ``Id`` (prototype: ``ID``)."""
    PROVIDED_WRONG_TYPE = "provided_wrong_type"
    """``Provided`` is a String instead of a Boolean (prototype: ``ROLE`` is a Boolean)."""


async def malform(
    server: Server, capability_node_id: str, malformation: Malformation, *, in_place: bool
) -> str:
    """Break the capability at ``capability_node_id``, or add a broken one beside it.

    Returns the NodeId of the malformed capability.
    """
    capability = server.get_node(capability_node_id)
    children = await _children(capability)
    prototype = Prototype.ROLE in children and Native.PROVIDED not in children
    if in_place:
        await _break(server, capability, children, malformation, prototype=prototype)
        return capability_node_id
    folder = await capability.get_parent()
    assert folder is not None, "a capability always has a parent folder"
    if prototype:
        unit = await folder.get_parent()
        assert unit is not None, "a prototype CAPABILITIES folder always has a unit"
        folder = await _native_folder(unit, capability.nodeid.NamespaceIndex)
    return await _add_broken(folder, malformation)


async def _break(
    server: Server,
    capability: Node,
    children: dict[str, ua.NodeId],
    malformation: Malformation,
    *,
    prototype: bool,
) -> None:
    if malformation is Malformation.MISSING_ID:
        await server.delete_nodes([server.get_node(children[_id_name(prototype)])])
        return
    name = Prototype.ROLE if prototype else Native.PROVIDED
    old = children[name]
    await server.delete_nodes([server.get_node(old)])
    # The same NodeId and browse name, but the data type a consumer does not expect.
    value = ua.Variant(True, ua.VariantType.Boolean) if prototype else ua.Variant("true")
    qualified = ua.QualifiedName(name, old.NamespaceIndex)
    if prototype:
        await capability.add_variable(old, qualified, value)
    else:
        await capability.add_property(old, qualified, value)


async def _add_broken(folder: Node, malformation: Malformation) -> str:
    ns = folder.nodeid.NamespaceIndex
    index = len(await folder.get_children()) + 1
    base = f"malformed/{malformation.value}/{index}"
    broken = await folder.add_object(
        ua.NodeId(base, ns), ua.QualifiedName(f"{BROKEN_ID}{index}", ns)
    )
    provided = (
        ua.Variant("true", ua.VariantType.String)
        if malformation is Malformation.PROVIDED_WRONG_TYPE
        else ua.Variant(True, ua.VariantType.Boolean)
    )
    properties = [
        (Native.TYPE, ua.Variant(SYNC_TYPE_URI, ua.VariantType.String)),
        (Native.PROVIDED, provided),
    ]
    if malformation is not Malformation.MISSING_ID:
        properties.insert(0, (Native.ID, ua.Variant(f"{BROKEN_ID}{index}", ua.VariantType.String)))
    for name, value in properties:
        await broken.add_property(
            ua.NodeId(f"{base}/{name}", ns), ua.QualifiedName(name, ns), value
        )
    await broken.add_folder(
        ua.NodeId(f"{base}/{Native.WIRINGS}", ns), ua.QualifiedName(Native.WIRINGS, ns)
    )
    return str(broken.nodeid.to_string())


async def _native_folder(unit: Node, ns: int) -> Node:
    """The unit's native ``Capabilities`` folder, made if it has none."""
    for description in await unit.get_children_descriptions():
        if description.BrowseName.Name == Native.CAPABILITIES:
            return Node(unit.session, description.NodeId)
    path = f"{unit.nodeid.Identifier}/{Native.CAPABILITIES}"
    return await unit.add_folder(ua.NodeId(path, ns), ua.QualifiedName(Native.CAPABILITIES, ns))


async def _children(node: Node) -> dict[str, ua.NodeId]:
    return {d.BrowseName.Name: d.NodeId for d in await node.get_children_descriptions()}


def _id_name(prototype: bool) -> str:
    return Prototype.ID if prototype else Native.ID
