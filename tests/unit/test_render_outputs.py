"""The renderers over a small fixed cell: golden DOT and Mermaid, tree, JSON and SVG.

The cell is rendered as discovery returns it (servers without names) and as ``wired
discover`` prints it (named by a spec, or as ``wired export`` names them). Regenerate the
golden files after an intended change with WIRED_UPDATE_GOLDEN=1.
"""

from __future__ import annotations

import io
import json
import os
import re
import shutil
import xml.etree.ElementTree as ET
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import pytest

from wired.commands import discover as command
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
from wired.render.names import name_servers, short_types
from wired.render.tree import WIDTH
from wired.spec import WiringSpec, load_spec_bytes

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


SPEC = f"""
apiVersion: wired/v1
kind: WiringSpec
metadata: {{name: small}}
servers:
  robot1: {{endpoint: "{A}"}}
  gripper1: {{endpoint: "{B}"}}
  spare: {{endpoint: "{DOWN}"}}
wires: []
"""


def spec() -> WiringSpec:
    """The spec naming the small cell's servers robot1, gripper1 and spare."""
    return load_spec_bytes(SPEC.encode(), source="small.yaml").spec


def named_cell() -> Cell:
    """The small cell with the spec's names, as ``wired discover --spec`` renders it."""
    return name_servers(small_cell(), known={s.endpoint: n for n, s in spec().servers.items()})


def discover(monkeypatch: pytest.MonkeyPatch, argv: list[str], *, with_spec: bool = False) -> str:
    """``wired discover`` on the small cell (no sockets): what it printed."""

    async def fake(endpoints: Sequence[str], **_: Any) -> Cell:
        return small_cell()

    monkeypatch.setattr(command, "discover", fake)
    out = io.StringIO()
    hooks: dict[str, Any] = {}
    if with_spec:
        hooks = {"spec_endpoints": lambda _: [A, B, DOWN], "spec_document": lambda _: spec()}
    command.discover_main(argv, stdout=out, stderr=io.StringIO(), **hooks)
    return out.getvalue()


def fits(line: str) -> bool:
    """At most WIDTH characters, unless one word of it, indented as it is, is longer alone."""
    body = line.lstrip("│├└─ ")
    indent = len(line) - len(body)
    return len(line) <= WIDTH or any(indent + len(word) > WIDTH for word in body.split())


Render = Callable[[Cell], str]


@pytest.mark.parametrize(
    ("name", "render", "cell"),
    [
        ("small.dot", render_dot, small_cell),
        ("small.mmd", render_mermaid, small_cell),
        ("small-named.dot", render_dot, named_cell),
        ("small-named.mmd", render_mermaid, named_cell),
        ("small.tree", render_tree, small_cell),
        ("small-named.tree", render_tree, named_cell),
    ],
)
def test_output_matches_golden_file(name: str, render: Render, cell: Callable[[], Cell]) -> None:
    """DOT, Mermaid and tree of the small cell, unnamed and named, are the reviewed files."""
    text = render(cell())
    path = GOLDEN / name
    if os.environ.get("WIRED_UPDATE_GOLDEN"):
        path.write_text(text, encoding="utf-8")
    assert text == path.read_text(encoding="utf-8")


def test_graph_colours_follow_figure_five() -> None:
    """Required capabilities are red, provided green, findings marked, in both formats."""
    dot, mermaid = render_dot(small_cell()), render_mermaid(small_cell())
    assert 'label="GripperClient\\ngrip:1\\nrole Default", fillcolor="#f4cccc"' in dot
    assert 'label="GripServer\\ngrip:1\\nrole Default", fillcolor="#d9ead3"' in dot
    assert "! dangling_wire" in dot
    assert ":::required" in mermaid
    assert ":::provided" in mermaid
    assert "linkStyle 1,3 stroke:#cc0000" in mermaid  # the dangling wire and the legend's


def test_tree_nests_servers_actors_capabilities_wires_and_findings() -> None:
    """The tree shows each level, the wire's far end, and the findings under their node."""
    tree = render_tree(small_cell())
    lines = tree.splitlines()
    assert lines[0] == f"{A}  (2 actors, 2 capabilities)"
    assert "└─ Robot  /Objects/Robot  [wiring: ClearWiring, SetWiring]" in lines
    assert any("GripperClient  required  urn:t:grip:1  role Default" in line for line in lines)
    assert any("-> gripper:4840/GripServer  listed by consumer only" in line for line in lines)
    number = next(i for i, line in enumerate(lines) if "! dangling_wire: MoveClient" in line)
    assert "no such node" in lines[number + 1]  # a long message folds, indented under it
    assert any(line.startswith(f"{DOWN}  UNREACHABLE") for line in lines)
    assert "\033[" not in tree


def test_tree_names_servers_and_far_ends_by_the_spec() -> None:
    """With the spec's names: each server line starts with its name, wires name server/Id."""
    lines = render_tree(named_cell()).splitlines()
    assert lines[0] == f"robot1  {A}  (2 actors, 2 capabilities)"
    assert f"gripper1  {B}  (1 actor, 1 capability)" in lines
    assert any(line.startswith(f"spare  {DOWN}  UNREACHABLE") for line in lines)
    assert "   │     -> gripper1/GripServer  listed by consumer only" in lines
    assert "         <- robot1/GripperClient  listed by consumer only" in lines
    assert not any("[ns=2;" in line for line in lines)  # a name says where: no NodeId


def test_a_far_end_not_found_gets_its_address_on_a_line_of_its_own() -> None:
    """The dangling end is named, marked not found, then its endpoint and NodeId below."""
    lines = render_tree(named_cell()).splitlines()
    number = next(i for i, line in enumerate(lines) if "-> gripper1/Mover (not found)" in line)
    assert "listed by consumer only  ! dangling_wire" in lines[number]
    assert lines[number + 1].strip() == f"at {B}  node ns=2;s=Gone"


def test_discover_names_servers_by_the_spec_in_every_format(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """--spec: tree, JSON, DOT and Mermaid all call the servers robot1, gripper1, spare."""
    tree = discover(monkeypatch, ["--spec", "small.yaml"], with_spec=True)
    assert tree.splitlines()[0].startswith(f"robot1  {A}  ")
    document = json.loads(discover(monkeypatch, ["--spec", "s", "--json"], with_spec=True))
    assert [(s["name"], s["endpoint"]) for s in document["servers"]] == [
        ("robot1", A),
        ("gripper1", B),
        ("spare", DOWN),
    ]
    dot = discover(monkeypatch, ["--spec", "s", "--format", "dot"], with_spec=True)
    assert f'label="robot1\\n{A}";' in dot
    assert f'label="spare (unreachable)\\n{DOWN}\\n! server_unreachable";' in dot
    mermaid = discover(monkeypatch, ["--spec", "s", "--format", "mermaid"], with_spec=True)
    assert f'subgraph s1["gripper1<br/>{B}"]' in mermaid


def test_discover_without_a_spec_names_servers_as_export_does_else_host_port(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """No spec: the names wired export makes from the actors; a silent server: host:port."""
    document = json.loads(discover(monkeypatch, [A, B, DOWN, "--json"]))
    assert [s["name"] for s in document["servers"]] == ["robot", "gripper", "down:4840"]
    tree = discover(monkeypatch, [A, B, DOWN]).splitlines()
    assert tree[0].startswith(f"robot  {A}  ")
    assert any("-> gripper/GripServer  listed by consumer only" in line for line in tree)
    assert any(line.startswith(f"down:4840  {DOWN}  UNREACHABLE") for line in tree)


def test_which_end_lists_a_wire_is_said_in_words() -> None:
    """Edges and wire lines say 'listed by ...', never the JSON's requiring/both."""
    dot = render_dot(named_cell())
    edges = re.findall(r'^  "(\w+)" -> "(\w+)" \[label="([^"]*)"', dot, re.MULTILINE)
    labels = {label for source, _, label in edges if not source.startswith("legend_")}
    assert labels == {"listed by consumer only", "listed by consumer only\\n! dangling_wire"}
    mermaid = render_mermaid(named_cell())
    tree = render_tree(named_cell())
    for text in (dot, mermaid, tree):
        assert not re.search(r"\b(requiring|providing|both)\b(?! ends)", text)


def test_summary_line_counts_what_the_server_lines_count() -> None:
    """Actors and capabilities summed over the servers' lines are the footer's (no Wiring)."""
    lines = render_tree(small_cell()).splitlines()
    heads = [re.search(r"\((\d+) actors?, (\d+) capabilit(?:y|ies)\)$", line) for line in lines]
    counts = [(int(m[1]), int(m[2])) for m in heads if m]
    assert counts == [(2, 2), (1, 1)]
    footer = re.fullmatch(r".*, (\d+) actors?, (\d+) capabilit(?:y|ies), .*", lines[-1])
    assert footer is not None
    assert (int(footer[1]), int(footer[2])) == (3, 3)
    assert small_cell().summary.capabilities == 4  # the JSON still counts the Wiring one


def test_tree_lines_fit_even_with_long_endpoints_and_node_ids() -> None:
    """Long hosts, NodeIds and messages fold at spaces; only a single longer word goes over."""
    long_a = "opc.tcp://robot-cell-7-line-2.production.plant-north.example.com:4840"
    long_b = "opc.tcp://gripper-cell-7-line-2.production.plant-north.example.com:4840"
    document = render_json(small_cell()).replace(A, long_a).replace(B, long_b)
    document = document.replace("ns=2;s=Gone", "ns=2;s=" + "Gone/" * 30)
    tree = render_tree(parse_json(document))
    assert max(len(line) for line in tree.splitlines()) > WIDTH  # the 150-character NodeId
    assert all(fits(line) for line in tree.splitlines()), tree


def test_short_type_names_are_unique_tails_of_their_uris() -> None:
    """The shortest tail no other type shares, keeping a version with the name before it."""
    assert short_types(
        [
            "urn:factory-in-a-box:capability:pallet-sync:1",
            "urn:a:grip:1",
            "urn:b:grip:1",
            "http://vendor.example/UA/Move",
        ]
    ) == {
        "urn:factory-in-a-box:capability:pallet-sync:1": "pallet-sync:1",
        "urn:a:grip:1": "a:grip:1",
        "urn:b:grip:1": "b:grip:1",
        "http://vendor.example/UA/Move": "Move",
    }


def test_graph_legend_gives_each_full_type_uri_once() -> None:
    """Nodes show short type names; the legend maps each to its URI, written only there."""
    for text in (render_dot(named_cell()), render_mermaid(named_cell())):
        assert text.count("urn:t:grip:1") == 1
        assert text.count("urn:t:move:1") == 1
        assert "grip:1 = urn:t:grip:1" in text
        assert "Legend" in text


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


def test_json_server_name_is_added_beside_the_endpoint_and_defaults_to_null() -> None:
    """Server.name is a new field (null when unnamed); endpoint stays; old documents parse."""
    named = json.loads(render_json(named_cell()))
    assert named["servers"][0]["endpoint"] == A
    assert named["servers"][0]["name"] == "robot1"
    assert json.loads(render_json(small_cell()))["servers"][0]["name"] is None
    old = json.loads(render_json(small_cell()))
    for server in old["servers"]:
        del server["name"]
    assert parse_json(json.dumps(old)) == small_cell()
    assert "name" in json_schema()["$defs"]["Server"]["properties"]


def test_svg_without_graphviz_says_how_to_get_it() -> None:
    """A missing dot program is a clear GraphvizError, not a crash."""
    with pytest.raises(GraphvizError, match="apt-get install graphviz"):
        render_svg("digraph {}", program="no-such-dot-program")


@pytest.mark.skipif(shutil.which("dot") is None, reason="Graphviz is not installed")
def test_svg_has_a_legend_short_types_names_and_plain_edge_words() -> None:
    """The SVG (parsed as XML) names servers, shows short types, a legend and 'listed by'."""
    svg = render_svg(render_dot(named_cell()))
    assert svg.lstrip().startswith("<?xml")
    root = ET.fromstring(svg)
    texts = [e.text or "" for e in root.iter("{http://www.w3.org/2000/svg}text")]
    assert "GripperClient" in texts
    assert {"robot1", "gripper1", "Legend", "grip:1", "move:1"} <= set(texts)
    assert "grip:1 = urn:t:grip:1" in texts
    assert sum("urn:t:grip:1" in text for text in texts) == 1  # the URN once, in the legend
    assert "urn:t:grip:1" not in svg.replace("grip:1 = urn:t:grip:1", "")
    assert texts.count("listed by consumer only") == 2
    assert not {"requiring", "providing", "both"} & set(texts)
