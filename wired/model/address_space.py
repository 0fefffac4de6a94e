"""Finding the wiring model in a browsed node tree: which nodes are actors, capabilities, wires.

The browser walks a server level by level and records each node it reaches. These pure
functions tell it which nodes need their variables browsed, which variables to read in
its one batched Read, and how to put the values together into a ``ServerScan``. Browse
names are matched on their name only, whatever their namespace index.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field

from wired.contract import (
    NATIVE_CAPABILITY_PROPERTIES,
    NATIVE_WIRE_PROPERTIES,
    PROTOTYPE_CAPABILITY_VARIABLES,
    PROTOTYPE_WIRE_VARIABLES,
    Dialect,
    Native,
    Prototype,
)
from wired.model.scan import ScannedActor, ScannedCapability, ScannedWire, ServerScan, Value

OBJECT = "Object"
VARIABLE = "Variable"
METHOD = "Method"


@dataclass(frozen=True, slots=True)
class BrowsedNode:
    """One node as a Browse reference described it, and the node it was reached from."""

    node_id: str
    parent: str | None
    browse_name: str
    display_name: str
    node_class: str


@dataclass(slots=True)
class BrowsedTree:
    """The nodes a browse reached, in the order reached, with each node's children."""

    nodes: dict[str, BrowsedNode] = field(default_factory=dict)
    children: dict[str, list[str]] = field(default_factory=dict)

    def add(self, node: BrowsedNode) -> None:
        """Record ``node`` under its parent (the first path that reached it wins)."""
        self.nodes[node.node_id] = node
        if node.parent is not None:
            self.children.setdefault(node.parent, []).append(node.node_id)

    def kids(self, node_id: str) -> Iterator[BrowsedNode]:
        """The recorded children of ``node_id``."""
        for child in self.children.get(node_id, ()):
            yield self.nodes[child]

    def child(self, node_id: str, name: str) -> BrowsedNode | None:
        """The first child of ``node_id`` named ``name``, if any."""
        return next((kid for kid in self.kids(node_id) if kid.browse_name == name), None)

    def path(self, node_id: str) -> tuple[str, ...]:
        """Browse names from below the root down to ``node_id``."""
        names: list[str] = []
        current = self.nodes.get(node_id)
        while current is not None and current.parent is not None:
            names.append(current.browse_name)
            current = self.nodes.get(current.parent)
        return tuple(reversed(names))

    def ancestors(self, node_id: str) -> tuple[str, ...]:
        """NodeIds from the root down to the parent of ``node_id``."""
        chain: list[str] = []
        current = self.nodes.get(node_id)
        while current is not None and current.parent is not None:
            chain.append(current.parent)
            current = self.nodes.get(current.parent)
        return tuple(reversed(chain))


def wants_variables(node: BrowsedNode, parent: BrowsedNode | None) -> bool:
    """Whether browsing ``node`` must return its variables, not only objects and methods.

    Only capabilities, wire objects and WIRING_INFO folders have variables that matter;
    skipping the variables of every other node keeps vendor data out of the answers.
    """
    if node.browse_name == Prototype.WIRING_INFO:
        return True
    if parent is None:
        return False
    return parent.browse_name in (Native.CAPABILITIES, Prototype.CAPABILITIES, Native.WIRINGS)


@dataclass(frozen=True, slots=True)
class _Candidate:
    node: BrowsedNode
    actor: BrowsedNode
    dialect: Dialect


def _candidates(tree: BrowsedTree) -> list[_Candidate]:
    found: list[_Candidate] = []
    for folder in list(tree.nodes.values()):
        if folder.parent is None or folder.node_class != OBJECT:
            continue
        actor = tree.nodes.get(folder.parent)
        if actor is None:
            continue
        if folder.browse_name == Native.CAPABILITIES:
            for kid in tree.kids(folder.node_id):
                if kid.node_class == OBJECT:
                    found.append(_Candidate(kid, actor, Dialect.NATIVE))
        elif folder.browse_name == Prototype.CAPABILITIES:
            for kid in tree.kids(folder.node_id):
                if kid.node_class == OBJECT and kid.browse_name == Prototype.CAPABILITY:
                    found.append(_Candidate(kid, actor, Dialect.PROTOTYPE))
    return found


def _properties(tree: BrowsedTree, node_id: str, names: Sequence[str]) -> dict[str, BrowsedNode]:
    props: dict[str, BrowsedNode] = {}
    for kid in tree.kids(node_id):
        if kid.browse_name in names:
            props.setdefault(kid.browse_name, kid)
    return props


def _native_wires(tree: BrowsedTree, capability: BrowsedNode) -> list[BrowsedNode]:
    wirings = tree.child(capability.node_id, Native.WIRINGS)
    if wirings is None:
        return []
    return [kid for kid in tree.kids(wirings.node_id) if kid.node_class == OBJECT]


def variables_to_read(tree: BrowsedTree) -> list[str]:
    """NodeIds of every capability and wire property, for one batched Read of their values."""
    wanted: list[str] = []
    for candidate in _candidates(tree):
        groups: list[tuple[BrowsedNode, tuple[str, ...]]]
        if candidate.dialect is Dialect.NATIVE:
            groups = [(candidate.node, NATIVE_CAPABILITY_PROPERTIES)]
            groups += [
                (wire, NATIVE_WIRE_PROPERTIES) for wire in _native_wires(tree, candidate.node)
            ]
        else:
            groups = [(candidate.node, PROTOTYPE_CAPABILITY_VARIABLES)]
            info = tree.child(candidate.actor.node_id, Prototype.WIRING_INFO)
            if info is not None:
                groups.append((info, PROTOTYPE_WIRE_VARIABLES))
        for owner, names in groups:
            for prop in _properties(tree, owner.node_id, names).values():
                if prop.node_class == VARIABLE:
                    wanted.append(prop.node_id)
    return list(dict.fromkeys(wanted))


def _values(
    tree: BrowsedTree, owner: BrowsedNode, names: Sequence[str], read: Mapping[str, Value]
) -> dict[str, Value]:
    values: dict[str, Value] = {}
    for name, prop in _properties(tree, owner.node_id, names).items():
        if prop.node_class != VARIABLE:
            values[name] = Value(type="", node_class=prop.node_class)
        else:
            values[name] = read.get(prop.node_id, Value(type="Null", status="BadNotRead"))
    return values


def _methods(tree: BrowsedTree, node_id: str) -> tuple[str, ...]:
    return tuple(kid.browse_name for kid in tree.kids(node_id) if kid.node_class == METHOD)


def assemble(
    endpoint: str,
    tree: BrowsedTree,
    read: Mapping[str, Value],
    *,
    truncated: bool = False,
    max_nodes: int = 0,
    requests: int = 0,
) -> ServerScan:
    """The scan of one server from its browsed tree and the values read for it."""
    capabilities: list[ScannedCapability] = []
    actors: dict[str, ScannedActor] = {}
    for candidate in _candidates(tree):
        actor = candidate.actor
        if actor.node_id not in actors:
            actors[actor.node_id] = ScannedActor(
                node_id=actor.node_id,
                browse_path=tree.path(actor.node_id),
                display_name=actor.display_name,
                ancestors=tree.ancestors(actor.node_id),
                methods=_methods(tree, actor.node_id),
            )
        node = candidate.node
        if candidate.dialect is Dialect.NATIVE:
            properties = _values(tree, node, NATIVE_CAPABILITY_PROPERTIES, read)
            wire_nodes = _native_wires(tree, node)
            wires = tuple(
                ScannedWire(
                    node_id=wire.node_id,
                    browse_path=tree.path(wire.node_id),
                    properties=_values(tree, wire, NATIVE_WIRE_PROPERTIES, read),
                )
                for wire in wire_nodes
            )
            lists = tree.child(node.node_id, Native.WIRINGS) is not None
        else:
            properties = _values(tree, node, PROTOTYPE_CAPABILITY_VARIABLES, read)
            info = tree.child(actor.node_id, Prototype.WIRING_INFO)
            wires = ()
            if info is not None:
                wires = (
                    ScannedWire(
                        node_id=info.node_id,
                        browse_path=tree.path(info.node_id),
                        properties=_values(tree, info, PROTOTYPE_WIRE_VARIABLES, read),
                    ),
                )
            lists = info is not None
        capabilities.append(
            ScannedCapability(
                node_id=node.node_id,
                browse_path=tree.path(node.node_id),
                actor_node_id=actor.node_id,
                dialect=candidate.dialect,
                properties=properties,
                methods=_methods(tree, node.node_id),
                wires=wires,
                lists_wires=lists,
            )
        )
    return ServerScan(
        endpoint=endpoint,
        actors=tuple(actors.values()),
        capabilities=tuple(capabilities),
        node_ids=frozenset(tree.nodes),
        truncated=truncated,
        max_nodes=max_nodes,
        nodes_browsed=len(tree.nodes),
        requests=requests,
    )
