"""The cell as a Mermaid flowchart: required capabilities red, provided green (Figure 5).

The same graph as the DOT output, for Markdown pages that render Mermaid: servers (by
name, then endpoint) and actors are subgraphs, capabilities show their Id and short type
name, wires are arrows from consumer to provider saying which end lists them, findings
are marked with a thick dashed border (nodes) or a red dashed line (wires). A legend
subgraph shows a sample of each and every type's full URI.
"""

from __future__ import annotations

from wired.model.cell import Cell
from wired.render.graph import GraphGroup, GraphNode, build

CLASSES = (
    "  classDef required fill:#f4cccc,stroke:#cc0000,color:#000",
    "  classDef provided fill:#d9ead3,stroke:#38761d,color:#000",
    "  classDef unknown fill:#eeeeee,stroke:#666666,stroke-dasharray:4 4,color:#000",
    "  classDef finding stroke-width:4px,stroke-dasharray:6 3",
    "  classDef note fill:#ffffff,stroke:#ffffff,color:#000",
)


def _text(text: str) -> str:
    """Mermaid label text: quotes and markup characters as entities."""
    return (
        text.replace("&", "#amp;").replace('"', "#quot;").replace("<", "#lt;").replace(">", "#gt;")
    )


def _label(lines: list[str]) -> str:
    return '"' + "<br/>".join(_text(line) for line in lines) + '"'


def _node(node: GraphNode, indent: str) -> str:
    kind = "unknown" if node.provided is None else "provided" if node.provided else "required"
    if node.note:
        kind = "note"
    lines = list(node.lines)
    if node.findings:
        lines.append("! " + ", ".join(node.findings))
    return f"{indent}{node.id}[{_label(lines)}]:::{kind}"


def _group(group: GraphGroup, indent: str, marked: list[str]) -> list[str]:
    lines = group.label.split("\n")
    if group.findings:
        lines.append("! " + ", ".join(group.findings))
        marked.append(group.id)
    out = [f"{indent}subgraph {group.id}[{_label(lines)}]"]
    for node in group.nodes:
        out.append(_node(node, indent + "  "))
        if node.findings:
            marked.append(node.id)
    for child in group.groups:
        out.extend(_group(child, indent + "  ", marked))
    out.append(f"{indent}end")
    return out


def render_mermaid(cell: Cell) -> str:
    """The Mermaid source of the cell's architecture graph."""
    graph = build(cell)
    marked: list[str] = []
    out = ["flowchart LR"]
    for group in graph.groups:
        out.extend(_group(group, "  ", marked))
    for node in graph.loose:
        out.append(_node(node, "  "))
    out.extend(_group(graph.legend, "  ", marked))
    red: list[int] = []
    for number, edge in enumerate([*graph.edges, *graph.legend_edges]):
        lines = edge.label.split("\n")
        if edge.findings:
            lines[-1] += " ! " + ", ".join(edge.findings)
            red.append(number)
        out.append(f"  {edge.source} -->|{_label(lines)}| {edge.target}")
    out.extend(CLASSES)
    if marked:
        out.append(f"  class {','.join(marked)} finding")
    if red:
        numbers = ",".join(str(n) for n in red)
        out.append(f"  linkStyle {numbers} stroke:#cc0000,stroke-width:2px,stroke-dasharray:5 5")
    return "\n".join(out) + "\n"
