"""Capability definitions: what members a capability type has, and which types are compatible.

The paper's capabilities are published like XML schemas, identified by a type URI. The
internal wiring client must be capability-aware: before it accepts a wire of a required
capability, it resolves every member (method, variable, object) that the type defines on
the remote side. A vendor registers the definitions its subsystem logic relies on.
"""

from __future__ import annotations

import enum
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field


class MemberKind(enum.StrEnum):
    """The OPC UA node class a member must have."""

    METHOD = "Method"
    VARIABLE = "Variable"
    OBJECT = "Object"


@dataclass(frozen=True, slots=True)
class Member:
    """One member of a capability type: its browse name and node class."""

    browse_name: str
    kind: MemberKind


@dataclass(frozen=True, slots=True)
class CapabilityDefinition:
    """A capability type: its URI, its members, and the other URIs it may be wired to."""

    type_uri: str
    members: tuple[Member, ...] = ()
    compatible_with: frozenset[str] = field(default_factory=frozenset)
    description: str = ""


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
