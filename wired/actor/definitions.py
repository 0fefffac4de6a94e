"""Capability definitions: what members a capability type has, and which types are compatible.

The paper's capabilities are published like XML schemas, identified by a type URI. The
internal wiring client must be capability-aware: before it accepts a wire of a required
capability, it resolves every member (method, variable, object) that the type defines on
the remote side, and checks the signature the definition states (a method's arguments, a
variable's data type; ``signatures``). A vendor registers the definitions its subsystem
logic relies on.

Definitions are published as JSON documents, one per type URI (``docs/information-model.md``,
*Published capability types*; the schema is ``types/capability-type.schema.json``). Those
wired ships live in ``types/``: ``published_definitions()`` loads them, ``load_definition``
loads any other, checked as the schema says.
"""

from __future__ import annotations

import enum
import functools
import json
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Final

SCHEMA_ID: Final = "urn:wired:schema:capability-type:1"
"""The ``$schema`` (and the JSON Schema's ``$id``) of a capability type definition document."""
TYPES_PACKAGE: Final = "wired.actor"
TYPES_FOLDER: Final = "types"
DEFINITION_SUFFIX: Final = ".capability.json"
DATA_TYPES: Final = frozenset(
    {
        "Boolean",
        "SByte",
        "Byte",
        "Int16",
        "UInt16",
        "Int32",
        "UInt32",
        "Int64",
        "UInt64",
        "Float",
        "Double",
        "String",
        "DateTime",
        "Guid",
        "ByteString",
        "NodeId",
        "LocalizedText",
    }
)
DIRECTIONS: Final = ("provided", "required", "either")


class MemberKind(enum.StrEnum):
    """The OPC UA node class a member must have."""

    METHOD = "Method"
    VARIABLE = "Variable"
    OBJECT = "Object"


@dataclass(frozen=True, slots=True)
class Argument:
    """A method member's input or output argument: its name and built-in data type."""

    name: str
    data_type: str


@dataclass(frozen=True, slots=True)
class Member:
    """One member of a capability type: its browse name and node class (and signature)."""

    browse_name: str
    kind: MemberKind
    data_type: str = ""
    """A variable's built-in data type ("" where the definition does not say)."""
    inputs: tuple[Argument, ...] = ()
    outputs: tuple[Argument, ...] = ()
    signature: bool = False
    """Whether ``inputs`` and ``outputs`` are a method's whole signature, checked on the remote.

    A published document always states it (absent argument lists are empty); in Python it
    is implied by giving any argument, and set explicitly for a method of no arguments.
    """

    def __post_init__(self) -> None:
        if self.inputs or self.outputs:
            object.__setattr__(self, "signature", True)


@dataclass(frozen=True, slots=True)
class CapabilityDefinition:
    """A capability type: its URI, its members, and the other URIs it may be wired to."""

    type_uri: str
    members: tuple[Member, ...] = ()
    compatible_with: frozenset[str] = field(default_factory=frozenset)
    description: str = ""
    version: str = ""
    direction: str = "either"


class DefinitionRegistry:
    """The capability definitions an actor knows, keyed by type URI."""

    def __init__(self, definitions: Iterable[CapabilityDefinition] = ()) -> None:
        self._by_uri: dict[str, CapabilityDefinition] = {}
        for definition in definitions:
            self.register(definition)

    def register(self, definition: CapabilityDefinition) -> None:
        """Add a definition; a second one for the same URI is a programming error."""
        if definition.type_uri in self._by_uri:
            raise ValueError(f"capability type {definition.type_uri!r} is defined twice")
        self._by_uri[definition.type_uri] = definition

    def get(self, type_uri: str) -> CapabilityDefinition | None:
        """The definition of ``type_uri``, or None for a type this actor does not know."""
        return self._by_uri.get(type_uri)

    def members(self, type_uri: str) -> tuple[Member, ...]:
        """The members a capability of ``type_uri`` must have (none for an unknown type)."""
        definition = self._by_uri.get(type_uri)
        return definition.members if definition else ()

    def compatible(self, local_type: str, remote_type: str) -> bool:
        """Whether a capability of ``local_type`` may be wired to one of ``remote_type``.

        Equal URIs are compatible; otherwise either definition must name the other.
        """
        if local_type == remote_type:
            return True
        for one, other in ((local_type, remote_type), (remote_type, local_type)):
            definition = self._by_uri.get(one)
            if definition and other in definition.compatible_with:
                return True
        return False

    def as_mapping(self) -> Mapping[str, CapabilityDefinition]:
        """A read-only view of all definitions."""
        return dict(self._by_uri)


class DefinitionError(ValueError):
    """A capability type definition document that the schema does not allow; says where."""


def _fields(where: str, data: Any, required: set[str], allowed: set[str]) -> dict[str, Any]:
    if not isinstance(data, dict):
        raise DefinitionError(f"{where}: must be an object, not {type(data).__name__}")
    missing = required - data.keys()
    if missing:
        raise DefinitionError(f"{where}: lacks {', '.join(sorted(missing))}")
    unknown = data.keys() - allowed
    if unknown:
        raise DefinitionError(f"{where}: unknown field {', '.join(sorted(unknown))}")
    return data


def _text(where: str, value: Any, *, empty: bool = False) -> str:
    if not isinstance(value, str) or (not empty and not value):
        raise DefinitionError(f"{where}: must be a non-empty string")
    return value


def _data_type(where: str, value: Any) -> str:
    if value not in DATA_TYPES:
        raise DefinitionError(f"{where}: {value!r} is not a built-in data type name")
    return str(value)


def _arguments(where: str, value: Any) -> tuple[Argument, ...]:
    if not isinstance(value, list):
        raise DefinitionError(f"{where}: must be a list")
    found = []
    for index, item in enumerate(value):
        here = f"{where}[{index}]"
        data = _fields(here, item, {"name", "dataType"}, {"name", "dataType", "description"})
        found.append(
            Argument(_text(f"{here}.name", data["name"]), _data_type(here, data["dataType"]))
        )
    return tuple(found)


def _member(where: str, item: Any) -> Member:
    allowed = {"browseName", "nodeClass", "description", "dataType"}
    allowed |= {"inputArguments", "outputArguments"}
    data = _fields(where, item, {"browseName", "nodeClass"}, allowed)
    try:
        kind = MemberKind(data["nodeClass"])
    except ValueError:
        raise DefinitionError(f"{where}.nodeClass: {data['nodeClass']!r}") from None
    method_only = {"inputArguments", "outputArguments"} & data.keys()
    if kind is not MemberKind.METHOD and method_only:
        raise DefinitionError(f"{where}: arguments on a {kind.value}")
    if kind is MemberKind.VARIABLE and "dataType" not in data:
        raise DefinitionError(f"{where}: a Variable needs a dataType")
    if kind is not MemberKind.VARIABLE and "dataType" in data:
        raise DefinitionError(f"{where}: dataType on a {kind.value}")
    return Member(
        _text(f"{where}.browseName", data["browseName"]),
        kind,
        _data_type(f"{where}.dataType", data["dataType"]) if "dataType" in data else "",
        _arguments(f"{where}.inputArguments", data.get("inputArguments", [])),
        _arguments(f"{where}.outputArguments", data.get("outputArguments", [])),
        signature=kind is MemberKind.METHOD,
    )


def parse_definition(data: Any, *, where: str = "definition") -> CapabilityDefinition:
    """The definition a parsed JSON document states; DefinitionError saying where if not one."""
    allowed = {"$schema", "type", "version", "description", "direction", "compatibleWith"}
    document = _fields(where, data, {"type", "version", "members"}, allowed | {"members"})
    if document.get("$schema", SCHEMA_ID) != SCHEMA_ID:
        raise DefinitionError(f"{where}: $schema must be {SCHEMA_ID}")
    version = _text(f"{where}.version", document["version"])
    parts = version.split(".")
    if len(parts) != 3 or not all(p.isdigit() for p in parts):
        raise DefinitionError(f"{where}.version: {version!r} is not MAJOR.MINOR.PATCH")
    direction = document.get("direction", "either")
    if direction not in DIRECTIONS:
        raise DefinitionError(f"{where}.direction: {direction!r} is not one of {DIRECTIONS}")
    compatible = document.get("compatibleWith", [])
    if not isinstance(compatible, list):
        raise DefinitionError(f"{where}.compatibleWith: must be a list")
    members = document["members"]
    if not isinstance(members, list):
        raise DefinitionError(f"{where}.members: must be a list")
    parsed = tuple(_member(f"{where}.members[{i}]", m) for i, m in enumerate(members))
    names = [m.browse_name for m in parsed]
    if len(set(names)) != len(names):
        raise DefinitionError(f"{where}.members: a browse name appears twice")
    return CapabilityDefinition(
        type_uri=_text(f"{where}.type", document["type"]),
        members=parsed,
        compatible_with=frozenset(
            _text(f"{where}.compatibleWith[{i}]", uri) for i, uri in enumerate(compatible)
        ),
        description=_text(f"{where}.description", document.get("description", ""), empty=True),
        version=version,
        direction=direction,
    )


def load_definition(path: Path) -> CapabilityDefinition:
    """The definition in the JSON file at ``path``; DefinitionError naming the file if not one."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise DefinitionError(f"{path}: {exc}") from None
    return parse_definition(data, where=str(path))


@functools.cache
def published_definitions() -> tuple[CapabilityDefinition, ...]:
    """The capability types wired publishes (``wired/actor/types/*.capability.json``), read
    once per process (package data; the definitions are immutable)."""
    folder = resources.files(TYPES_PACKAGE).joinpath(TYPES_FOLDER)
    found = []
    for entry in sorted(folder.iterdir(), key=lambda e: e.name):
        if entry.name.endswith(DEFINITION_SUFFIX):
            data = json.loads(entry.read_text(encoding="utf-8"))
            found.append(parse_definition(data, where=f"{TYPES_FOLDER}/{entry.name}"))
    return tuple(found)


def published_definition(type_uri: str) -> CapabilityDefinition:
    """The published definition of ``type_uri``; DefinitionError when wired publishes none."""
    for definition in published_definitions():
        if definition.type_uri == type_uri:
            return definition
    raise DefinitionError(f"wired publishes no capability type {type_uri} ({TYPES_FOLDER}/)")
