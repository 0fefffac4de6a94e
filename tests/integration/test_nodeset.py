"""The shipped NodeSet2 file: it imports into a real asyncua server and matches the contract.

The server binds port 0 on loopback, so the operating system picks a free port. One server
serves the whole module: the tests only read it, and starting asyncua takes over a second.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import AsyncIterator
from dataclasses import dataclass
from pathlib import Path

import pytest
import pytest_asyncio
from asyncua import Client, Node, Server, ua

from wired import contract
from wired.contract import Native

# The path is computed from the contract module rather than through importlib.resources,
# so that the test does not depend on wired.actor being an importable package.
NODESET: Path = Path(contract.__file__).parent / "actor" / contract.NODESET_FILE

UA_NS = "http://opcfoundation.org/UA/2011/03/UANodeSet.xsd"
TYPES_NS = "http://opcfoundation.org/UA/2008/02/Types.xsd"
XML_NS: dict[str, str] = {"n": UA_NS, "t": TYPES_NS}

MANDATORY = ua.NodeId(ua.ObjectIds.ModellingRule_Mandatory)
OPTIONAL = ua.NodeId(ua.ObjectIds.ModellingRule_Optional)

#: The event loop of the module-wide server: every test that talks to it must run on it.
on_module_loop = pytest.mark.asyncio(loop_scope="module")


@dataclass(frozen=True, slots=True)
class TypesSession:
    """A client connected to a server holding the imported types, and their namespace index."""

    client: Client
    ns: int

    def type_node(self, identifier: int) -> Node:
        """The node of one ObjectType of the shipped file, by its numeric id."""
        return self.client.get_node(ua.NodeId(identifier, self.ns))


@pytest_asyncio.fixture(scope="module", loop_scope="module")
async def types_session() -> AsyncIterator[TypesSession]:
    """A running server with the NodeSet2 imported, and a plain client connected to it."""
    server = Server()
    await server.init()
    server.set_endpoint("opc.tcp://127.0.0.1:0")
    await server.import_xml(str(NODESET))
    await server.start()
    try:
        port: int = server.bserver._server.sockets[0].getsockname()[1]
        async with Client(f"opc.tcp://127.0.0.1:{port}") as client:
            ns = await client.get_namespace_index(contract.TYPES_NAMESPACE_URI)
            yield TypesSession(client=client, ns=ns)
    finally:
        await server.stop()


async def children_by_name(node: Node, reference_type: int) -> dict[str, Node]:
    """The targets of the forward references of one reference type from ``node``, by name."""
    children = await node.get_children(refs=reference_type)
    return {(await child.read_browse_name()).Name: child for child in children}


async def modelling_rule(node: Node) -> ua.NodeId:
    """The single modelling rule of an instance declaration."""
    refs = await node.get_references(refs=ua.ObjectIds.HasModellingRule)
    assert len(refs) == 1, f"{node} has {len(refs)} modelling rules"
    return refs[0].NodeId


def xml_input_argument_names(method: str) -> list[str]:
    """The argument names of a method's InputArguments, read from the XML file itself."""
    root = ET.parse(NODESET).getroot()
    method_ids = [
        el.attrib["NodeId"]
        for el in root.findall("n:UAMethod", XML_NS)
        if el.attrib["BrowseName"] == f"1:{method}"
    ]
    assert len(method_ids) == 1, f"{method} is declared {len(method_ids)} times"
    arguments = [
        el
        for el in root.findall("n:UAVariable", XML_NS)
        if el.attrib.get("ParentNodeId") == method_ids[0]
        and el.attrib["BrowseName"] == "InputArguments"
    ]
    assert len(arguments) == 1, f"{method} has {len(arguments)} InputArguments"
    names = arguments[0].findall(".//t:Argument/t:Name", XML_NS)
    return [name.text or "" for name in names]


# ----------------------------------------------------------------- the file itself


def test_file_declares_only_the_types_namespace() -> None:
    """The NamespaceUris of the file hold exactly the contract's types namespace."""
    root = ET.parse(NODESET).getroot()
    uris = [el.text for el in root.findall("n:NamespaceUris/n:Uri", XML_NS)]
    models = [el.attrib["ModelUri"] for el in root.findall("n:Models/n:Model", XML_NS)]

    assert uris == [contract.TYPES_NAMESPACE_URI]
    assert models == [contract.TYPES_NAMESPACE_URI]


@pytest.mark.parametrize(
    ("method", "inputs"),
    [
        (Native.SET_WIRING, contract.SET_WIRING_INPUTS),
        (Native.CLEAR_WIRING, contract.CLEAR_WIRING_INPUTS),
    ],
)
def test_xml_input_arguments_follow_contract(
    method: str, inputs: tuple[contract.Argument, ...]
) -> None:
    """The InputArguments of each method in the XML name the contract's arguments in order."""
    assert xml_input_argument_names(method) == [argument.name for argument in inputs]


# ------------------------------------------------------------- imported into a server


@on_module_loop
@pytest.mark.parametrize(
    ("identifier", "browse_name", "supertype"),
    [
        (contract.TypeIds.CAPABILITY_TYPE, Native.CAPABILITY_TYPE, None),
        (
            contract.TypeIds.WIRING_CAPABILITY_TYPE,
            Native.WIRING_CAPABILITY_TYPE,
            contract.TypeIds.CAPABILITY_TYPE,
        ),
        (contract.TypeIds.WIRING_TYPE, Native.WIRING_TYPE, None),
    ],
)
async def test_object_types_sit_at_contract_ids(
    types_session: TypesSession, identifier: int, browse_name: str, supertype: int | None
) -> None:
    """Each ObjectType is at its contract id with its contract name and supertype."""
    node = types_session.type_node(identifier)
    expected_supertype = (
        ua.NodeId(ua.ObjectIds.BaseObjectType)
        if supertype is None
        else ua.NodeId(supertype, types_session.ns)
    )

    name = await node.read_browse_name()
    supertypes = await node.get_references(
        refs=ua.ObjectIds.HasSubtype, direction=ua.BrowseDirection.Inverse
    )

    assert await node.read_node_class() == ua.NodeClass.ObjectType
    assert name == ua.QualifiedName(browse_name, types_session.ns)
    assert [ref.NodeId for ref in supertypes] == [expected_supertype]


@on_module_loop
async def test_capability_type_declares_native_properties(types_session: TypesSession) -> None:
    """CapabilityType has every native property, mandatory exactly when the contract requires it."""
    node = types_session.type_node(contract.TypeIds.CAPABILITY_TYPE)

    properties = await children_by_name(node, ua.ObjectIds.HasProperty)

    assert set(properties) == set(contract.NATIVE_CAPABILITY_PROPERTIES)
    for name, child in properties.items():
        expected = MANDATORY if name in contract.NATIVE_REQUIRED_PROPERTIES else OPTIONAL
        assert await modelling_rule(child) == expected, name
        assert (await child.read_browse_name()).NamespaceIndex == types_session.ns


@on_module_loop
async def test_capability_property_data_types(types_session: TypesSession) -> None:
    """The native properties carry the data types and value ranks the paper gives them."""
    node = types_session.type_node(contract.TypeIds.CAPABILITY_TYPE)
    expected: dict[str, tuple[int, int]] = {
        Native.ID: (ua.ObjectIds.String, -1),
        Native.TYPE: (ua.ObjectIds.String, -1),
        Native.PROVIDED: (ua.ObjectIds.Boolean, -1),
        Native.ROLE: (ua.ObjectIds.String, -1),
        Native.IMPLEMENTED_BY: (ua.ObjectIds.NodeId, 1),
        Native.MAX_WIRINGS: (ua.ObjectIds.UInt32, -1),
    }

    properties = await children_by_name(node, ua.ObjectIds.HasProperty)

    actual = {
        name: ((await child.read_data_type()).Identifier, await child.read_value_rank())
        for name, child in properties.items()
    }
    assert actual == expected


@on_module_loop
async def test_capability_type_has_mandatory_wirings_folder(types_session: TypesSession) -> None:
    """CapabilityType has a mandatory Wirings component of FolderType."""
    node = types_session.type_node(contract.TypeIds.CAPABILITY_TYPE)

    components = await children_by_name(node, ua.ObjectIds.HasComponent)

    assert set(components) == {Native.WIRINGS}
    wirings = components[Native.WIRINGS]
    assert await wirings.read_type_definition() == ua.NodeId(ua.ObjectIds.FolderType)
    assert await modelling_rule(wirings) == MANDATORY


@on_module_loop
async def test_wiring_capability_type_declares_methods(types_session: TypesSession) -> None:
    """WiringCapabilityType has the mandatory SetWiring and ClearWiring methods."""
    node = types_session.type_node(contract.TypeIds.WIRING_CAPABILITY_TYPE)

    components = await children_by_name(node, ua.ObjectIds.HasComponent)

    assert set(components) == {Native.SET_WIRING, Native.CLEAR_WIRING}
    for name, method in components.items():
        assert await method.read_node_class() == ua.NodeClass.Method, name
        assert await modelling_rule(method) == MANDATORY, name


@on_module_loop
@pytest.mark.parametrize(
    ("method", "inputs"),
    [
        (Native.SET_WIRING, contract.SET_WIRING_INPUTS),
        (Native.CLEAR_WIRING, contract.CLEAR_WIRING_INPUTS),
    ],
)
async def test_served_input_arguments_follow_contract(
    types_session: TypesSession, method: str, inputs: tuple[contract.Argument, ...]
) -> None:
    """A client reads each method's InputArguments as the contract's scalar String arguments."""
    node = types_session.type_node(contract.TypeIds.WIRING_CAPABILITY_TYPE)
    method_node = await node.get_child(ua.QualifiedName(method, types_session.ns))

    arguments_node = await method_node.get_child(ua.QualifiedName("InputArguments", 0))
    arguments: list[ua.Argument] = await arguments_node.read_value()

    assert [(a.Name, a.Description.Text) for a in arguments] == [
        (i.name, i.description) for i in inputs
    ]
    assert {(a.DataType, a.ValueRank) for a in arguments} == {(ua.NodeId(ua.ObjectIds.String), -1)}


@on_module_loop
async def test_wiring_type_declares_wire_properties(types_session: TypesSession) -> None:
    """WiringType has the wire properties as Strings, with only RemoteRole optional."""
    node = types_session.type_node(contract.TypeIds.WIRING_TYPE)

    properties = await children_by_name(node, ua.ObjectIds.HasProperty)

    assert set(properties) == set(contract.NATIVE_WIRE_PROPERTIES)
    for name, child in properties.items():
        expected = OPTIONAL if name == Native.REMOTE_ROLE else MANDATORY
        assert await modelling_rule(child) == expected, name
        assert await child.read_data_type() == ua.NodeId(ua.ObjectIds.String), name
