"""The renderers over a small fixed cell: golden DOT and Mermaid, tree, JSON and SVG.

Regenerate the golden files after an intended change with WIRED_UPDATE_GOLDEN=1.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import pytest

from wired.contract import WIRING_TYPE_URI, Dialect, Native
from wired.model import Cell, ServerScan, Value, analyse
from wired.model.scan import ScannedActor, ScannedCapability, ScannedWire
from wired.render import (
    GraphvizError,
    json_schema,
    parse_json,
    render_dot,
    render_json,
    render_mermaid,
    render_svg,
    render_tree,
)

GOLDEN = Path(__file__).resolve().parents[1] / "golden"
A, B, DOWN = "opc.tcp://robot:4840", "opc.tcp://gripper:4840", "opc.tcp://down:4840"


def _cap(
    node: str,
    cap_id: str,
    type_uri: str,
    provided: bool,
    actor: str,
    path: tuple[str, ...],
    wires: tuple[ScannedWire, ...] = (),
    methods: tuple[str, ...] = (),
) -> ScannedCapability:
    return ScannedCapability(
        node_id=node,
        browse_path=(*path, "Capabilities", cap_id),
        actor_node_id=actor,
        dialect=Dialect.NATIVE,
        properties={
            Native.ID: Value(type="String", value=cap_id),
            Native.TYPE: Value(type="String", value=type_uri),
            Native.PROVIDED: Value(type="Boolean", value=provided),
            Native.ROLE: Value(type="String", value="Default"),
        },
        wires=wires,
        methods=methods,
        lists_wires=True,
    )


def _wire(node: str, cap_id: str, endpoint: str, remote: str) -> ScannedWire:
    return ScannedWire(
        node_id=node,
        browse_path=("Objects", node),
        properties={
            Native.REMOTE_CAPABILITY_ID: Value(type="String", value=cap_id),
            Native.REMOTE_ENDPOINT: Value(type="String", value=endpoint),
            Native.REMOTE_NODE_ID: Value(type="String", value=remote),
        },
    )


def small_cell() -> Cell:
    """Robot (with a child Arm) wired to a gripper, a dangling wire, a server that is down."""
    robot = ("Objects", "Robot")
    arm = (*robot, "Arm")
    scans = [
        ServerScan(
            endpoint=A,
            actors=(
                ScannedActor("ns=2;s=Robot", robot, "Robot"),
                ScannedActor("ns=2;s=Arm", arm, "Arm", ancestors=("i=84", "i=85", "ns=2;s=Robot")),
            ),
            capabilities=(
                _cap(
                    "ns=2;s=Grip",
                    "GripperClient",
                    "urn:t:grip:1",
                    False,
                    "ns=2;s=Robot",
                    robot,
                    (_wire("ns=2;s=W1", "GripServer", B, "ns=2;s=GripServer"),),
                ),
                _cap(
                    "ns=2;s=Wiring",
                    "Wiring",
                    WIRING_TYPE_URI,
                    True,
                    "ns=2;s=Robot",
                    robot,
                    methods=(Native.SET_WIRING, Native.CLEAR_WIRING),
                ),
                _cap(
                    "ns=2;s=Move",
                    "MoveClient",
                    "urn:t:move:1",
                    False,
                    "ns=2;s=Arm",
                    arm,
                    (_wire("ns=2;s=W2", "Mover", B, "ns=2;s=Gone"),),
                ),
            ),
            node_ids=frozenset({"ns=2;s=Robot"}),
        ),
        ServerScan(
            endpoint=B,
            actors=(ScannedActor("ns=2;s=Gripper", ("Objects", "Gripper"), "Gripper"),),
            capabilities=(
                _cap(
                    "ns=2;s=GripServer",
                    "GripServer",
                    "urn:t:grip:1",
                    True,
                    "ns=2;s=Gripper",
                    ("Objects", "Gripper"),
                ),
            ),
        ),
        ServerScan(endpoint=DOWN, error="connection refused"),
    ]
    return analyse(scans)


@pytest.mark.parametrize(
    ("name", "render"), [("small.dot", render_dot), ("small.mmd", render_mermaid)]
)
def test_graph_output_matches_golden_file(name: str, render: object) -> None:
    """DOT and Mermaid of the small cell are exactly the reviewed golden files."""
    text = render(small_cell())  # type: ignore[operator]
    path = GOLDEN / name
    if os.environ.get("WIRED_UPDATE_GOLDEN"):
        path.write_text(text, encoding="utf-8")
    assert text == path.read_text(encoding="utf-8")


def test_graph_colours_follow_figure_five() -> None:
    """Required capabilities are red, provided green, findings marked, in both formats."""
    dot, mermaid = render_dot(small_cell()), render_mermaid(small_cell())
    assert 'label="GripperClient\\nurn:t:grip:1\\nrole Default", fillcolor="#f4cccc"' in dot
    assert 'label="GripServer\\nurn:t:grip:1\\nrole Default", fillcolor="#d9ead3"' in dot
    assert "! dangling_wire" in dot
    assert ":::required" in mermaid
    assert ":::provided" in mermaid
    assert "linkStyle 1 stroke:#cc0000" in mermaid


def test_tree_nests_servers_actors_capabilities_wires_and_findings() -> None:
    """The tree shows each level, the wire's far end, and the findings under their node."""
    tree = render_tree(small_cell())
    lines = tree.splitlines()
    assert lines[0] == f"{A}  (2 actors, 2 capabilities)"
    assert "└─ Robot  /Objects/Robot  [wiring: ClearWiring, SetWiring]" in lines
    assert any("GripperClient  required  urn:t:grip:1  role Default" in line for line in lines)
    assert any(f"-> GripServer @ {B}" in line for line in lines)
    assert any("! dangling_wire" in line and "no such node" in line for line in lines)
    assert any(line.startswith(f"{DOWN}  UNREACHABLE") for line in lines)
    assert "\033[" not in tree


def test_tree_colours_only_when_asked() -> None:
    """ANSI colour codes appear with colour=True and never otherwise."""
    assert "\033[31mrequired\033[0m" in render_tree(small_cell(), colour=True)


def test_json_document_is_versioned_and_round_trips() -> None:
    """The JSON starts with the schema version and parses back into the same cell."""
    cell = small_cell()
    text = render_json(cell)
    document = json.loads(text)
    assert next(iter(document)) == "schema"
    assert document["schema"] == "wired.discovery/v1"
    assert parse_json(text) == cell
    schema = json_schema()
    assert {"schema", "servers", "wires", "findings", "summary"} <= set(schema["properties"])


def test_svg_without_graphviz_says_how_to_get_it() -> None:
    """A missing dot program is a clear GraphvizError, not a crash."""
    with pytest.raises(GraphvizError, match="apt-get install graphviz"):
        render_svg("digraph {}", program="no-such-dot-program")


@pytest.mark.skipif(shutil.which("dot") is None, reason="Graphviz is not installed")
def test_svg_renders_the_dot_output() -> None:
    """With Graphviz installed the DOT output renders to an SVG document."""
    svg = render_svg(render_dot(small_cell()))
    assert svg.lstrip().startswith("<?xml")
    assert "GripperClient" in svg
