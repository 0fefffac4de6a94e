"""The pure judgement of IM-50: a member's stated signature against what a remote says."""

from __future__ import annotations

from wired.actor.definitions import Argument, Member, MemberKind, parse_definition
from wired.actor.remote import ActiveWire, RemoteCapability
from wired.actor.resolved import REMOTE_ENDPOINT, resolved_values
from wired.actor.signatures import FoundSignature, checks_signature, mismatch
from wired.actor.wire import Wire
from wired.contract import Dialect

CLOSE = Argument("Close", "Boolean")
GRIP = Member("Grip", MemberKind.METHOD, inputs=(CLOSE,))


def test_giving_arguments_states_the_signature() -> None:
    """A Member with any argument checks its signature; one with none checks only its class."""
    assert GRIP.signature is True
    assert checks_signature(GRIP)
    assert not checks_signature(Member("Grip", MemberKind.METHOD))
    assert checks_signature(Member("Reset", MemberKind.METHOD, signature=True))
    assert not checks_signature(Member("Opened", MemberKind.VARIABLE))
    assert checks_signature(Member("Opened", MemberKind.VARIABLE, data_type="Boolean"))


def test_a_published_method_always_states_its_signature() -> None:
    """A document's method without argument lists states that it has none."""
    definition = parse_definition(
        {
            "type": "urn:t:1",
            "version": "1.0.0",
            "members": [{"browseName": "Reset", "nodeClass": "Method"}],
        }
    )
    [reset] = definition.members
    assert (reset.signature, reset.inputs, reset.outputs) == (True, (), ())
    assert mismatch(reset, FoundSignature(inputs=(CLOSE,))) is not None
    assert mismatch(reset, FoundSignature()) is None


def test_arguments_are_compared_in_order_by_name_and_type() -> None:
    """Same arguments match; another order, name, type or count is named in the reason."""
    two = Member("Move", MemberKind.METHOD, inputs=(Argument("X", "Double"), CLOSE))
    assert mismatch(two, FoundSignature(inputs=two.inputs)) is None
    swapped = mismatch(two, FoundSignature(inputs=(CLOSE, Argument("X", "Double"))))
    assert swapped == "method Move: input argument 0 is Close (Boolean), not X (Double)"
    assert mismatch(GRIP, FoundSignature(inputs=(Argument("Close", "i=296"),))) == (
        "method Grip: input argument 0 is Close (i=296), not Close (Boolean)"
    )
    assert mismatch(GRIP, FoundSignature(inputs=(CLOSE,), outputs=(CLOSE,))) == (
        "method Grip: output arguments are (Close: Boolean), not none"
    )


def test_a_variable_is_compared_by_data_type_only_when_stated() -> None:
    """A variable's data type is judged only where the definition names one."""
    opened = Member("Opened", MemberKind.VARIABLE, data_type="Boolean")
    assert mismatch(opened, FoundSignature(data_type="Boolean")) is None
    assert mismatch(opened, FoundSignature(data_type="Int32")) == (
        "variable Opened is of data type Int32, not Boolean"
    )
    assert mismatch(Member("Opened", MemberKind.VARIABLE), FoundSignature("Int32")) is None


def test_resolved_values_are_empty_until_the_remote_is_checked() -> None:
    """Unwired or unchecked: every variable empty; checked: endpoint and member NodeIds."""
    wire = Wire("GripServer", "opc.tcp://10.0.0.5:4840", "ns=2;s=capability/GripServer")
    remote = RemoteCapability(
        wire.remote_node_id, "GripServer", "urn:g", True, Dialect.NATIVE, {"Grip": "ns=2;i=7"}
    )
    names = ["Grip", "Opened"]
    empty = {REMOTE_ENDPOINT: "", "Grip": "", "Opened": ""}
    assert resolved_values(names, []) == empty
    assert resolved_values(names, [ActiveWire(wire, None)]) == empty
    assert resolved_values(names, [ActiveWire(wire, remote)]) == {
        REMOTE_ENDPOINT: "opc.tcp://10.0.0.5:4840",
        "Grip": "ns=2;i=7",
        "Opened": "",
    }
