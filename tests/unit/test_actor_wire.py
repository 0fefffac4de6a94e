"""Offline checks of SetWiring's arguments, endpoint comparison, and type compatibility."""

from __future__ import annotations

import contextlib

import pytest
from hypothesis import given
from hypothesis import strategies as st

from wired.actor.definitions import CapabilityDefinition, DefinitionRegistry, Member, MemberKind
from wired.actor.wire import Refused, Wire, check_wire_arguments, normalise_endpoint


def test_valid_arguments_make_a_wire() -> None:
    """Well-formed remote arguments become a Wire with the same fields."""
    wire = check_wire_arguments(
        "SyncServer", "opc.tcp://127.0.0.1:4843", "ns=2;s=cap/Sync", "Default"
    )
    assert wire == Wire("SyncServer", "opc.tcp://127.0.0.1:4843", "ns=2;s=cap/Sync", "Default")


@pytest.mark.parametrize(
    ("args", "argument"),
    [
        (("", "opc.tcp://h:1", "ns=1;i=1", ""), 1),
        (("X", "tcp://h:1", "ns=1;i=1", ""), 2),
        (("X", "opc.tcp://:1", "ns=1;i=1", ""), 2),
        (("X", "opc.tcp://h:notaport", "ns=1;i=1", ""), 2),
        (("X", "opc.tcp://h", "ns=1;i=1", ""), 2),
        (("X", "opc.tcp://h:1", "garbage", ""), 3),
    ],
)
def test_malformed_arguments_are_refused_naming_the_argument(
    args: tuple[str, str, str, str], argument: int
) -> None:
    """Each malformed argument is BadInvalidArgument pointing at its position."""
    with pytest.raises(Refused) as refused:
        check_wire_arguments(*args)
    assert refused.value.refusal == "BadInvalidArgument"
    assert refused.value.argument == argument


def test_endpoints_compare_by_normal_form() -> None:
    """Case of scheme and host and a trailing slash do not make two endpoints differ."""
    assert normalise_endpoint("OPC.TCP://LocalHost:4840/") == normalise_endpoint(
        "opc.tcp://localhost:4840"
    )
    assert normalise_endpoint("opc.tcp://a:1") != normalise_endpoint("opc.tcp://a:2")


@given(st.text(max_size=60))
def test_any_text_either_parses_or_is_refused(text: str) -> None:
    """No endpoint or node id text makes the argument check raise anything but Refused."""
    with contextlib.suppress(Refused):
        check_wire_arguments("X", text, text, "")


def test_compatibility_is_equality_or_declared_either_way() -> None:
    """Types are compatible when equal or when either definition names the other."""
    registry = DefinitionRegistry(
        [
            CapabilityDefinition("urn:a", (Member("M", MemberKind.METHOD),), frozenset({"urn:b"})),
            CapabilityDefinition("urn:c"),
        ]
    )
    assert registry.compatible("urn:a", "urn:a")
    assert registry.compatible("urn:a", "urn:b")
    assert registry.compatible("urn:b", "urn:a")
    assert not registry.compatible("urn:a", "urn:c")
    assert not registry.compatible("urn:x", "urn:y")
    assert registry.members("urn:a") == (Member("M", MemberKind.METHOD),)
    assert registry.members("urn:unknown") == ()


def test_a_type_cannot_be_defined_twice() -> None:
    """Registering two definitions for one URI is an error at declaration time."""
    with pytest.raises(ValueError, match="defined twice"):
        DefinitionRegistry([CapabilityDefinition("urn:a"), CapabilityDefinition("urn:a")])
