"""Reading one server's scan: typed capabilities, malformed properties, actor trees, addresses."""

from __future__ import annotations

import pytest

from wired.contract import Dialect, Native, Prototype
from wired.model import FindingKind, ServerScan, Value, analyse
from wired.model.address_space import BrowsedNode, BrowsedTree, assemble, variables_to_read
from wired.model.addressing import (
    endpoint_problem,
    is_node_id,
    normalise_endpoint,
    normalise_node_id,
)
from wired.model.scan import ScannedActor, ScannedCapability, ScannedWire

GOOD = {
    Native.ID: Value(type="String", value="C"),
    Native.TYPE: Value(type="String", value="urn:t:1"),
    Native.PROVIDED: Value(type="Boolean", value=False),
}


def one(
    properties: dict[str, Value], dialect: Dialect = Dialect.NATIVE, **extra: object
) -> ServerScan:
    """A server with one actor and one capability node with ``properties``."""
    cap = ScannedCapability(
        node_id="ns=1;s=C",
        browse_path=("Objects", "A", "Capabilities", "C"),
        actor_node_id="ns=1;s=A",
        dialect=dialect,
        properties=properties,
        **extra,  # type: ignore[arg-type]
    )
    actor = ScannedActor(node_id="ns=1;s=A", browse_path=("Objects", "A"), display_name="A")
    return ServerScan(endpoint="opc.tcp://a:1", actors=(actor,), capabilities=(cap,))


@pytest.mark.parametrize(
    ("change", "words"),
    [
        ({Native.ID: Value(type="Int32", value=4)}, "Id is a Int32, not a String"),
        (
            {Native.PROVIDED: Value(type="String", value="yes")},
            "Provided is a String, not a Boolean",
        ),
        ({Native.TYPE: Value(type="String", value="")}, "Type is empty"),
        ({Native.ID: Value(type="", node_class="Object")}, "Id is an Object node, not a variable"),
        ({Native.ID: Value(type="Null", status="BadNotReadable")}, "unreadable (BadNotReadable)"),
    ],
)
def test_unusable_required_property_drops_the_capability_with_a_finding(
    change: dict[str, Value], words: str
) -> None:
    """A missing or mistyped Id/Type/Provided is a malformed capability left out of the cell."""
    cell = analyse([one({**GOOD, **change})])
    [finding] = cell.findings
    assert finding.kind is FindingKind.MALFORMED_CAPABILITY
    assert words in finding.message
    assert list(cell.capabilities()) == []


def test_missing_required_property_is_named() -> None:
    """A capability without Provided says that Provided is missing."""
    properties = {k: v for k, v in GOOD.items() if k != Native.PROVIDED}
    [finding] = analyse([one(properties)]).findings
    assert "Provided is missing" in finding.message


@pytest.mark.parametrize(
    "change",
    [
        {Native.MAX_WIRINGS: Value(type="UInt32", value=0)},
        {Native.MAX_WIRINGS: Value(type="String", value="1")},
        {Native.ROLE: Value(type="Int32", value=3)},
        {Native.IMPLEMENTED_BY: Value(type="String", value="x", array=False)},
    ],
)
def test_bad_optional_property_keeps_the_capability_and_reports_it(
    change: dict[str, Value],
) -> None:
    """A bad Role/MaxWirings/ImplementedBy is reported, the capability itself is kept."""
    cell = analyse([one({**GOOD, **change})])
    assert [f.kind for f in cell.findings if f.kind is not FindingKind.UNWIRED_REQUIRED] == [
        FindingKind.MALFORMED_CAPABILITY
    ]
    assert [c.id for _, _, c in cell.capabilities()] == ["C"]


def test_prototype_role_must_be_a_direction() -> None:
    """A prototype ROLE other than Required/Provided is malformed."""
    properties = {
        Prototype.ID: Value(type="String", value="P"),
        Prototype.TYPE: Value(type="String", value="urn:t:1"),
        Prototype.ROLE: Value(type="String", value="Sideways"),
    }
    [finding] = analyse([one(properties, Dialect.PROTOTYPE)]).findings
    assert "ROLE is 'Sideways'" in finding.message


def test_prototype_empty_wiring_info_is_unwired_not_malformed() -> None:
    """Four empty strings in WIRING_INFO mean no wire."""
    empty = {
        name: Value(type="String", value="")
        for name in (
            Prototype.REMOTE_CAPABILITY_ID,
            Prototype.REMOTE_ENDPOINT,
            Prototype.REMOTE_NODE_ID,
            Prototype.REMOTE_ROLE,
        )
    }
    properties = {
        Prototype.ID: Value(type="String", value="P"),
        Prototype.TYPE: Value(type="String", value="urn:t:1"),
        Prototype.ROLE: Value(type="String", value="Required"),
    }
    info = ScannedWire(
        node_id="ns=1;s=I", browse_path=("Objects", "A", "WIRING_INFO"), properties=empty
    )
    cell = analyse([one(properties, Dialect.PROTOTYPE, wires=(info,), lists_wires=True)])
    assert [f.kind for f in cell.findings] == [FindingKind.UNWIRED_REQUIRED]


def test_wire_with_garbage_endpoint_is_malformed() -> None:
    """A RemoteEndpoint that is not opc.tcp://host:port is a malformed wire, never contacted."""
    garbage = ScannedWire(
        node_id="ns=1;s=W",
        browse_path=("Objects", "W"),
        properties={
            Native.REMOTE_CAPABILITY_ID: Value(type="String", value="P"),
            Native.REMOTE_ENDPOINT: Value(type="String", value="http://x"),
            Native.REMOTE_NODE_ID: Value(type="String", value="ns=1;s=P"),
        },
    )
    cell = analyse([one(GOOD, wires=(garbage,))])
    kinds = {f.kind for f in cell.findings}
    assert FindingKind.MALFORMED_WIRE in kinds
    assert cell.wires == ()


def test_tree_yields_actors_capabilities_wires_and_only_their_variables() -> None:
    """From browsed nodes: the actor, the capability, its wire, and exactly what to read."""
    tree = BrowsedTree()
    rows = [
        ("i=84", None, "Root", "Object"),
        ("i=85", "i=84", "Objects", "Object"),
        ("A", "i=85", "Robot", "Object"),
        ("V", "A", "Speed", "Variable"),
        ("F", "A", "Capabilities", "Object"),
        ("C", "F", "Grip", "Object"),
        ("C.Id", "C", "Id", "Variable"),
        ("C.Type", "C", "Type", "Variable"),
        ("C.Provided", "C", "Provided", "Variable"),
        ("Ws", "C", "Wirings", "Object"),
        ("W1", "Ws", "Wiring1", "Object"),
        ("W1.E", "W1", "RemoteEndpoint", "Variable"),
    ]
    for node_id, parent, name, node_class in rows:
        tree.add(BrowsedNode(node_id, parent, name, name, node_class))
    assert variables_to_read(tree) == ["C.Id", "C.Type", "C.Provided", "W1.E"]
    scan = assemble("opc.tcp://a:1", tree, {"C.Id": Value(type="String", value="Grip")})
    [actor] = scan.actors
    assert (actor.node_id, actor.browse_path) == ("A", ("Objects", "Robot"))
    [cap] = scan.capabilities
    assert cap.browse_path == ("Objects", "Robot", "Capabilities", "Grip")
    assert cap.properties["Id"].value == "Grip"
    assert cap.properties["Type"].status == "BadNotRead"
    assert [w.node_id for w in cap.wires] == ["W1"]


def test_addresses_compare_in_normal_form() -> None:
    """Endpoints ignore case and trailing slash; NodeIds ignore ns=0; garbage stays itself."""
    assert normalise_endpoint("OPC.TCP://Host:4840/") == "opc.tcp://host:4840"
    assert normalise_endpoint("  nonsense ") == "nonsense"
    assert normalise_node_id("ns=0;i=85") == "i=85"
    assert endpoint_problem("opc.tcp://h:1") is None
    assert endpoint_problem("opc.tcp://h") == "it names no port"
    assert is_node_id("ns=2;s=capability/X")
    assert not is_node_id("capability/X")
