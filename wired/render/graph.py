"""The cell as a graph, shared by the DOT and Mermaid renderers: groups, nodes and edges.

Servers and actors are nested groups, capabilities are nodes (the Wiring capability is
shown on its actor's label instead), wires are edges from the consumer to the provider.
A wire end that was not discovered (dangling or foreign) becomes a loose node. Node
identifiers follow the cell's order, so the same cell always gives the same text.

Servers are labelled by name, then endpoint; capabilities by Id and short type name; an
edge says which end lists the wire (``wired.render.names``). Each full type URI is
written once, in the legend (``Graph.types`` and the ``LEGEND_*`` words), which both
renderers draw.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from wired.contract import WIRING_TYPE_URI
from wired.model.addressing import normalise_endpoint, normalise_node_id
from wired.model.cell import Actor, Cell, Finding, WireEnd
from wired.render.names import LISTED_BY, server_labels, short_types

LEGEND_WIRE = (
    "a wire, from the required end to the provided one,",
    "saying which end lists it: consumer only, provider only or both ends",
)


@dataclass(frozen=True, slots=True)
class GraphNode:
    """A capability (``provided`` True/False) or an undiscovered wire end (None)."""

    id: str
    lines: tuple[str, ...]
    provided: bool | None
    findings: tuple[str, ...] = ()
    note: bool = False
    """Plain text (the legend's list of types), not a capability."""


@dataclass(slots=True)
class GraphGroup:
    """A server or an actor, holding capabilities and child groups."""

    id: str
    label: str
    nodes: list[GraphNode] = field(default_factory=list)
    groups: list[GraphGroup] = field(default_factory=list)
    findings: tuple[str, ...] = ()


@dataclass(frozen=True, slots=True)
class GraphEdge:
    """A wire from the consumer's node to the provider's node."""

    source: str
    target: str
    label: str
    findings: tuple[str, ...] = ()


@dataclass(slots=True)
class Graph:
    """Everything a graph renderer draws."""

    groups: list[GraphGroup] = field(default_factory=list)
    loose: list[GraphNode] = field(default_factory=list)
    edges: list[GraphEdge] = field(default_factory=list)
    types: list[tuple[str, str]] = field(default_factory=list)
    """(short name, type URI) of each type shown, in order of first appearance."""
    legend: GraphGroup = field(default_factory=lambda: GraphGroup("legend", "Legend"))
    legend_edges: list[GraphEdge] = field(default_factory=list)
    """Drawn after ``edges``: an edge's number in ``[*edges, *legend_edges]`` is stable."""


def _kinds(findings: tuple[Finding, ...]) -> tuple[str, ...]:
    return tuple(sorted({f.kind.value for f in findings}))


def _legend(graph: Graph) -> None:
    """Samples of each kind of node and edge, and the full URI of each short type name."""
    graph.legend.nodes += [
        GraphNode("legend_required", ("required capability",), False),
        GraphNode("legend_provided", ("provided capability",), True),
        GraphNode("legend_finding", ("with findings",), False, ("finding kinds",)),
        GraphNode("legend_unknown", ("not found: only a wire names it",), None),
    ]
    if graph.types:
        lines = ("types:", *(f"{short} = {uri}" for short, uri in graph.types))
        graph.legend.nodes.append(GraphNode("legend_types", lines, None, note=True))
    graph.legend_edges += [
        GraphEdge("legend_required", "legend_provided", "\n".join(LEGEND_WIRE)),
        GraphEdge("legend_finding", "legend_unknown", "a wire with findings", ("finding kinds",)),
    ]


def build(cell: Cell) -> Graph:
    """The graph of ``cell``."""
    graph = Graph()
    ids: dict[tuple[str, str], str] = {}
    names = server_labels(cell)
    shown = [c.type for _, _, c in cell.capabilities() if c.type != WIRING_TYPE_URI]
    short = short_types(shown)
    graph.types = [(short[uri], uri) for uri in dict.fromkeys(shown)]

    def actor_group(server_index: int, path: list[int], endpoint: str, actor: Actor) -> GraphGroup:
        key = f"s{server_index}a" + "_".join(str(p) for p in path)
        label = actor.display_name
        if actor.wiring is not None and actor.wiring.methods:
            label += " (rewirable)"
        group = GraphGroup(
            id=key, label=label, findings=_kinds(cell.findings_at(endpoint, actor.browse_path))
        )
        index = 0
        for capability in actor.capabilities:
            if capability.type == WIRING_TYPE_URI:
                continue
            node_id = f"{key}c{index}"
            index += 1
            ids[(normalise_endpoint(endpoint), normalise_node_id(capability.node_id))] = node_id
            lines = [capability.id, short[capability.type]]
            if capability.role:
                lines.append(f"role {capability.role}")
            found = _kinds(cell.findings_at(endpoint, capability.browse_path))
            group.nodes.append(GraphNode(node_id, tuple(lines), capability.provided, found))
        for number, child in enumerate(actor.children):
            group.groups.append(actor_group(server_index, [*path, number], endpoint, child))
        return group

    for server_index, server in enumerate(cell.servers):
        name = server.name or server.endpoint
        label = name if server.reachable else f"{name} (unreachable)"
        if server.name:
            label += f"\n{server.endpoint}"
        server_findings = tuple(
            f for f in cell.findings if f.server == server.endpoint and f.browse_path is None
        )
        group = GraphGroup(id=f"s{server_index}", label=label, findings=_kinds(server_findings))
        if not server.reachable:
            group.nodes.append(GraphNode(f"s{server_index}x", ("unreachable",), None))
        for number, actor in enumerate(server.actors):
            group.groups.append(actor_group(server_index, [number], server.endpoint, actor))
        graph.groups.append(group)

    def node_of(end: WireEnd) -> str:
        key = (end.endpoint, end.node_id)
        if key not in ids:
            ids[key] = f"r{len(graph.loose)}"
            lines = (f"{end.capability_id}?", names.get(end.endpoint, end.endpoint), end.node_id)
            graph.loose.append(GraphNode(ids[key], lines, None))
        return ids[key]

    for wire in cell.wires:
        graph.edges.append(
            GraphEdge(
                source=node_of(wire.consumer),
                target=node_of(wire.provider),
                label=LISTED_BY[wire.reported_by],
                findings=tuple(kind.value for kind in wire.findings),
            )
        )
    _legend(graph)
    return graph
