"""The published capability types: valid documents, loaded by the SDK, used by the kit."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from wired.actor.definitions import (
    DefinitionError,
    DefinitionRegistry,
    MemberKind,
    load_definition,
    parse_definition,
    published_definitions,
)
from wired.conformance.runner import published_members
from wired.sim.handover import INITIATE_INPUTS, RESULT_OUTPUTS, START_INPUTS
from wired.sim.protocol import SYNC, SYNC_V2

ROOT = Path(__file__).resolve().parents[2]
TYPES = ROOT / "wired/actor/types"
SCHEMA = TYPES / "capability-type.schema.json"


def _documents() -> list[Path]:
    return sorted(TYPES.glob("*.capability.json"))


def test_every_shipped_document_is_valid_against_the_schema() -> None:
    """Each *.capability.json validates against the JSON Schema, whose $id is the loader's."""
    jsonschema = pytest.importorskip("jsonschema")
    schema = json.loads(SCHEMA.read_text(encoding="utf-8"))
    jsonschema.Draft202012Validator.check_schema(schema)
    assert schema["$id"] == "urn:wired:schema:capability-type:1"
    assert len(_documents()) >= 3
    for path in _documents():
        jsonschema.validate(json.loads(path.read_text(encoding="utf-8")), schema)


def test_the_lab_cells_types_are_published_as_the_simulator_exposes_them() -> None:
    """pallet-sync:1 and :2, which the simulator's actors know, state the signatures its
    handover exposes: State a String, Initiate and Start of String arguments, one Result."""
    for definition in (SYNC, SYNC_V2):
        members = {m.browse_name: m for m in definition.members}
        assert list(members) == ["State", "Initiate", "Start"]
        assert (members["State"].kind, members["State"].data_type) == (
            MemberKind.VARIABLE,
            "String",
        )
        for name, inputs in (("Initiate", INITIATE_INPUTS), ("Start", START_INPUTS)):
            method = members[name]
            assert method.kind is MemberKind.METHOD
            assert method.signature
            assert [(a.name, a.data_type) for a in method.inputs] == [
                (argument, "String") for argument, _ in inputs
            ]
            assert [(a.name, a.data_type) for a in method.outputs] == [
                (argument, "String") for argument, _ in RESULT_OUTPUTS
            ]
    assert SYNC_V2.compatible_with == frozenset({SYNC.type_uri})


def test_compatibility_comes_from_the_published_documents() -> None:
    """pallet-sync:2's document declares :1 compatible, both ways; an unrelated type is not."""
    registry = DefinitionRegistry(published_definitions())
    one, two = SYNC.type_uri, SYNC_V2.type_uri
    assert registry.compatible(one, two)
    assert registry.compatible(two, one)
    assert not registry.compatible(one, "urn:example:capability:gripper:1")


def test_the_kit_exposes_the_published_members_with_their_signatures() -> None:
    """The kit's members of a published type carry each method's arguments and data types."""
    gripper = {d.type_uri: d for d in published_definitions()}["urn:example:capability:gripper:1"]
    members = {m.browse_name: m for m in published_members(gripper)}
    assert members["Grip"].node_class == "Method"
    assert members["Grip"].inputs == (("Close", "Boolean"),)
    assert (members["Opened"].node_class, members["Opened"].data_type) == ("Variable", "Boolean")


@pytest.mark.parametrize(
    ("change", "where"),
    [
        ({"version": "1"}, "version"),
        ({"members": [{"browseName": "X", "nodeClass": "Variable"}]}, "needs a dataType"),
        (
            {"members": [{"browseName": "X", "nodeClass": "Object", "dataType": "String"}]},
            "dataType",
        ),
        (
            {"members": [{"browseName": "X", "nodeClass": "Method", "inputArguments": [{}]}]},
            "lacks",
        ),
        ({"direction": "sideways"}, "direction"),
        ({"colour": "red"}, "unknown field colour"),
        ({"$schema": "urn:other"}, "$schema"),
    ],
)
def test_a_bad_document_is_refused_saying_where(change: dict[str, object], where: str) -> None:
    """A document the schema does not allow raises DefinitionError naming the fault."""
    document = {"type": "urn:t:1", "version": "1.0.0", "members": [], **change}
    with pytest.raises(DefinitionError, match=re.escape(where)):
        parse_definition(document)


def test_a_file_is_loaded_or_refused_with_its_path(tmp_path: Path) -> None:
    """load_definition reads a document from a file and names the file in its errors."""
    good = tmp_path / "t.capability.json"
    good.write_text(json.dumps({"type": "urn:t:1", "version": "1.0.0", "members": []}))
    assert load_definition(good).type_uri == "urn:t:1"
    bad = tmp_path / "bad.capability.json"
    bad.write_text("{")
    with pytest.raises(DefinitionError, match=r"bad\.capability\.json"):
        load_definition(bad)
