"""Writing the information model into a vendor's node set: folders, capabilities, wires.

Each function adds the nodes of one element of ``wired.contract`` under a node the vendor
chose, with browse names and String NodeIds in the wired types namespace. Nothing here
decides anything; ``wired.actor.host`` calls these when capabilities are declared, and
``wired.actor.publishing`` when wires change.
"""

from __future__ import annotations

from collections.abc import Awaitable, Callable, Sequence
from dataclasses import dataclass
from importlib import resources
from typing import Any

from asyncua import Node, Server, ua
from asyncua.common.manage_nodes import delete_nodes

from wired.contract import (
    NODESET_FILE,
    TYPES_NAMESPACE_URI,
    Argument,
    Native,
    Prototype,
    TypeIds,
)

MethodHandler = Callable[..., Awaitable[Any]]


async def types_namespace(server: Server) -> int:
    """Import the wired ObjectTypes (once) and return the namespace index they live in."""
    namespaces = await server.get_namespace_array()
    if TYPES_NAMESPACE_URI not in namespaces:
        nodeset = resources.files("wired.actor").joinpath(NODESET_FILE)
        with resources.as_file(nodeset) as path:
            await server.import_xml(path)
        namespaces = await server.get_namespace_array()
    return int(namespaces.index(TYPES_NAMESPACE_URI))


def node_id(ns: int, *path: str) -> ua.NodeId:
    """A String NodeId in namespace ``ns`` made of path segments joined by ``/``."""
    return ua.NodeId("/".join(path), ns)


async def add_typed_object(
    server: Server, parent: Node, nid: ua.NodeId, name: str, type_id: ua.NodeId, ref: int
) -> Node:
    """An object of ``type_id`` under ``parent``, without asyncua instantiating the type.

    The SDK writes the children itself (their presence depends on the capability), so
    the HasTypeDefinition is set directly through AddNodes.
    """
    item = ua.AddNodesItem()
    item.RequestedNewNodeId = nid
    item.BrowseName = ua.QualifiedName(name, nid.NamespaceIndex)
    item.NodeClass = ua.NodeClass.Object
    item.ParentNodeId = parent.nodeid
    item.ReferenceTypeId = ua.NodeId(ref)
    item.TypeDefinition = type_id
    attributes = ua.ObjectAttributes()
    attributes.DisplayName = ua.LocalizedText(name)
    attributes.Description = ua.LocalizedText(name)
    attributes.EventNotifier = 0
    item.NodeAttributes = attributes
    [result] = await server.iserver.isession.add_nodes([item])
    result.StatusCode.check()
    return server.get_node(result.AddedNodeId)


async def find_child(parent: Node, name: str) -> Node | None:
    """The child of ``parent`` with browse name ``name`` (any namespace), if there is one."""
    for description in await parent.get_children_descriptions():
        if description.BrowseName.Name == name:
            return Node(parent.session, description.NodeId)
    return None


async def capabilities_folder(ns: int, actor: Node, folder_name: str, key: str) -> Node:
    """The actor's capabilities folder, created on first use."""
    existing = await find_child(actor, folder_name)
    if existing is not None:
        return existing
    return await actor.add_folder(node_id(ns, key, folder_name), ua.QualifiedName(folder_name, ns))


@dataclass(frozen=True, slots=True)
class NativeNodes:
    """The nodes of one native capability that change while it runs."""

    capability: Node
    wirings: Node


async def add_native_capability(
    server: Server,
    ns: int,
    folder: Node,
    *,
    capability_id: str,
    type_uri: str,
    provided: bool,
    role: str | None,
    implemented_by: Sequence[ua.NodeId],
    max_wirings: int | None,
    type_id: int = TypeIds.CAPABILITY_TYPE,
) -> NativeNodes:
    """A Capability object with its properties and an empty Wirings folder."""
    base = ("capability", capability_id)
    capability = await add_typed_object(
        server,
        folder,
        node_id(ns, *base),
        capability_id,
        ua.NodeId(type_id, ns),
        ua.ObjectIds.Organizes,
    )
    await add_property(capability, ns, base, Native.ID, capability_id, ua.VariantType.String)
    await add_property(capability, ns, base, Native.TYPE, type_uri, ua.VariantType.String)
    await add_property(capability, ns, base, Native.PROVIDED, provided, ua.VariantType.Boolean)
    if role is not None:
        await add_property(capability, ns, base, Native.ROLE, role, ua.VariantType.String)
    if implemented_by:
        await add_property(
            capability, ns, base, Native.IMPLEMENTED_BY, list(implemented_by), ua.VariantType.NodeId
        )
    if max_wirings is not None:
        await add_property(
            capability, ns, base, Native.MAX_WIRINGS, max_wirings, ua.VariantType.UInt32
        )
    wirings = await capability.add_folder(
        node_id(ns, *base, Native.WIRINGS), ua.QualifiedName(Native.WIRINGS, ns)
    )
    return NativeNodes(capability=capability, wirings=wirings)


async def add_property(
    parent: Node, ns: int, base: tuple[str, ...], name: str, value: Any, kind: ua.VariantType
) -> Node:
    """A property ``name`` of ``parent`` with a NodeId under ``base``."""
    return await parent.add_property(
        node_id(ns, *base, name), ua.QualifiedName(name, ns), ua.Variant(value, kind)
    )


async def delete_children(server: Server, parent: Node) -> None:
    """Delete every child of ``parent`` with everything below it.

    asyncua's DeleteNodes with DeleteTargetReferences looks at every reference of every
    node of the address space for each node deleted: 26 ms a wire list on an idle lab
    server, many times that on a box that serves fifty machines. The only references
    into a child's subtree from outside it are ``parent``'s to the child (asyncua keeps
    no inverse of a HasTypeDefinition): those are deleted here, both ways, and then the
    subtree's nodes, with their own references only.
    """
    children = await parent.get_children_descriptions()
    if not children:
        return
    session = server.iserver.isession
    unlinks = []
    for child in children:
        unlink = ua.DeleteReferencesItem()
        unlink.SourceNodeId = parent.nodeid
        unlink.ReferenceTypeId = child.ReferenceTypeId
        unlink.IsForward = True
        unlink.TargetNodeId = child.NodeId
        unlink.DeleteBidirectional = True
        unlinks.append(unlink)
    subtree: list[Node] = []
    for child in children:
        subtree += await _below_and_self(server.get_node(child.NodeId))
    for status in await session.delete_references(unlinks):
        status.check()
    await delete_nodes(session, subtree, recursive=False, delete_target_references=False)


async def _below_and_self(node: Node) -> list[Node]:
    """``node``'s hierarchical descendants, deepest first, then ``node``."""
    found: list[Node] = []
    for child in await node.get_children():
        found += await _below_and_self(child)
    return [*found, node]


async def replace_native_wires(
    server: Server, ns: int, nodes: NativeNodes, capability_id: str, wires: Sequence[Sequence[str]]
) -> None:
    """Make the Wirings folder list exactly ``wires`` (each: the four wire properties)."""
    await delete_children(server, nodes.wirings)
    for index, values in enumerate(wires, start=1):
        base = ("capability", capability_id, Native.WIRINGS, str(index))
        wire = await add_typed_object(
            server,
            nodes.wirings,
            node_id(ns, *base),
            f"Wiring{index}",
            ua.NodeId(TypeIds.WIRING_TYPE, ns),
            ua.ObjectIds.Organizes,
        )
        for name, value in zip(
            (
                Native.REMOTE_CAPABILITY_ID,
                Native.REMOTE_ENDPOINT,
                Native.REMOTE_NODE_ID,
                Native.REMOTE_ROLE,
            ),
            values,
            strict=True,
        ):
            await add_property(wire, ns, base, name, value, ua.VariantType.String)


def arguments(spec: Sequence[Argument]) -> list[ua.Argument]:
    """OPC UA Argument descriptions of String arguments, from the contract's list."""
    described = []
    for item in spec:
        argument = ua.Argument()
        argument.Name = item.name
        argument.DataType = ua.NodeId(ua.ObjectIds.String)
        argument.ValueRank = -1
        argument.Description = ua.LocalizedText(item.description)
        described.append(argument)
    return described


async def add_method(
    parent: Node,
    ns: int,
    base: tuple[str, ...],
    name: str,
    handler: MethodHandler,
    inputs: Sequence[Argument],
    outputs: Sequence[Argument] = (),
) -> Node:
    """A method node under ``parent`` whose calls go to ``handler(parent_id, *variants)``."""
    return await parent.add_method(
        node_id(ns, *base, name),
        ua.QualifiedName(name, ns),
        handler,
        arguments(inputs),
        arguments(outputs),
    )


@dataclass(frozen=True, slots=True)
class PrototypeNodes:
    """The nodes of one prototype functional unit that change while it runs."""

    capability: Node
    wire_variables: tuple[Node, Node, Node, Node]


async def add_prototype_unit(
    ns: int, unit: Node, *, capability_id: str, type_uri: str, provided: bool
) -> PrototypeNodes:
    """CAPABILITIES/CAPABILITY (ID, TYPE, ROLE) and WIRING_INFO under a functional unit."""
    base = ("prototype", capability_id)
    folder = await unit.add_folder(
        node_id(ns, *base, Prototype.CAPABILITIES), ua.QualifiedName(Prototype.CAPABILITIES, ns)
    )
    capability = await folder.add_object(
        node_id(ns, *base, Prototype.CAPABILITY), ua.QualifiedName(Prototype.CAPABILITY, ns)
    )
    role = Prototype.ROLE_PROVIDED if provided else Prototype.ROLE_REQUIRED
    for name, value in (
        (Prototype.ID, capability_id),
        (Prototype.TYPE, type_uri),
        (Prototype.ROLE, role),
    ):
        await capability.add_variable(
            node_id(ns, *base, Prototype.CAPABILITY, name),
            ua.QualifiedName(name, ns),
            ua.Variant(value, ua.VariantType.String),
        )
    info = await unit.add_folder(
        node_id(ns, *base, Prototype.WIRING_INFO), ua.QualifiedName(Prototype.WIRING_INFO, ns)
    )
    variables = []
    for name in (
        Prototype.REMOTE_CAPABILITY_ID,
        Prototype.REMOTE_ENDPOINT,
        Prototype.REMOTE_NODE_ID,
        Prototype.REMOTE_ROLE,
    ):
        variables.append(
            await info.add_variable(
                node_id(ns, *base, Prototype.WIRING_INFO, name),
                ua.QualifiedName(name, ns),
                ua.Variant("", ua.VariantType.String),
            )
        )
    first, second, third, fourth = variables
    return PrototypeNodes(capability=capability, wire_variables=(first, second, third, fourth))


async def write_prototype_wire(nodes: PrototypeNodes, values: Sequence[str]) -> None:
    """Show the unit's one wire in WIRING_INFO (four empty strings: unwired)."""
    for variable, value in zip(nodes.wire_variables, values, strict=True):
        await variable.write_value(ua.Variant(value, ua.VariantType.String))
