"""The cell as a Graphviz DOT digraph: required capabilities red, provided green (Figure 5).

Servers (by name, then endpoint) and actors are clusters; a capability shows its Id and
short type name; a wire is an edge from consumer to provider saying which end lists it.
Anything with findings is drawn thick, with the kinds in its label; a wire with findings
is red and dashed. A legend cluster shows a sample of each and every type's full URI.
"""

from __future__ import annotations

from wired.model.cell import Cell
from wired.render.graph import Graph, GraphEdge, GraphGroup, GraphNode, build

REQUIRED = ('"#f4cccc"', '"#cc0000"')
PROVIDED = ('"#d9ead3"', '"#38761d"')
UNKNOWN = ('"#eeeeee"', '"#666666"')


def _quote(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'


def _node(node: GraphNode, indent: str) -> str:
    if node.note:
        label = _quote("\n".join(node.lines))
        return f"{indent}{_quote(node.id)} [label={label}, shape=plaintext];"
    fill, stroke = UNKNOWN if node.provided is None else PROVIDED if node.provided else REQUIRED
    lines = list(node.lines)
    attributes = [f"fillcolor={fill}", f"color={stroke}"]
    if node.provided is None:
        attributes.append('style="filled,dashed"')
    else:
        attributes.append('style="filled,rounded"')
    if node.findings:
        lines.append("! " + ", ".join(node.findings))
        attributes.append("penwidth=3")
    attributes.insert(0, f"label={_quote(chr(10).join(lines))}")
    return f"{indent}{_quote(node.id)} [{', '.join(attributes)}];"


def _group(group: GraphGroup, indent: str) -> list[str]:
    label = group.label
    if group.findings:
        label += "\n! " + ", ".join(group.findings)
    out = [
        f"{indent}subgraph {_quote('cluster_' + group.id)} {{",
        f"{indent}  label={_quote(label)};",
    ]
    if group.findings:
        out.append(f'{indent}  penwidth=3; color="#cc0000";')
    out.extend(_node(node, indent + "  ") for node in group.nodes)
    for child in group.groups:
        out.extend(_group(child, indent + "  "))
    out.append(f"{indent}}}")
    return out


def _edge(edge: GraphEdge) -> str:
    label = edge.label
    attributes = []
    if edge.findings:
        label += "\n! " + ", ".join(edge.findings)
        attributes += ['color="#cc0000"', "style=dashed", "penwidth=2"]
    attributes.insert(0, f"label={_quote(label)}")
    return f"  {_quote(edge.source)} -> {_quote(edge.target)} [{', '.join(attributes)}];"


def render_dot(cell: Cell) -> str:
    """The DOT source of the cell's architecture graph."""
    graph: Graph = build(cell)
    out = [
        "digraph cell {",
        "  rankdir=LR;",
        '  node [shape=box, fontname="Helvetica", fontsize=10];',
        '  edge [fontname="Helvetica", fontsize=9];',
    ]
    for group in graph.groups:
        out.extend(_group(group, "  "))
    out.extend(_node(node, "  ") for node in graph.loose)
    out.extend(_group(graph.legend, "  "))
    out.extend(_edge(edge) for edge in [*graph.edges, *graph.legend_edges])
    out.append("}")
    return "\n".join(out) + "\n"
