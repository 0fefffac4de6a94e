"""The kit's counterparts of the wrong signature (IM-50), planned from a type's members."""

from __future__ import annotations

from wired.conformance.subjects import Member, mis_signed, plan_reference
from wired.conformance.subjects import Target as KitTarget
from wired.contract import Dialect
from wired.model.cell import Actor, Capability

GRIP = Member("Grip", "Method", "", (("Close", "Boolean"),), (), signed=True)
OPENED = Member("Opened", "Variable", "Boolean", signed=True)


def test_a_method_member_gets_its_first_input_of_another_data_type() -> None:
    """The first signed member is altered: Grip(Close: Boolean) becomes Grip(Close: Int32)."""
    altered = mis_signed([GRIP, OPENED])
    assert altered == (Member("Grip", "Method", "", (("Close", "Int32"),), ()), OPENED)


def test_a_variable_member_gets_another_data_type() -> None:
    """A variable of Boolean becomes one of Int32, one of Int32 one of Boolean."""
    assert mis_signed([OPENED]) == (Member("Opened", "Variable", "Int32"),)
    counter = Member("Count", "Variable", "Int32", signed=True)
    assert mis_signed([counter]) == (Member("Count", "Variable", "Boolean"),)


def test_a_method_without_inputs_gets_one_it_does_not_take() -> None:
    """A signed method the type states no inputs for is offered with one Boolean input."""
    start = Member("Start", "Method", "", (), (("Ok", "Boolean"),), signed=True)
    assert mis_signed([start]) == (
        Member("Start", "Method", "", (("Unexpected", "Boolean"),), (("Ok", "Boolean"),)),
    )


def test_members_without_a_stated_signature_give_no_counterpart() -> None:
    """Members learnt from ImplementedBy (browse name and node class only) are not altered."""
    assert mis_signed([Member("Grip", "Method"), Member("Opened", "Variable")]) is None
    assert mis_signed([]) is None


def _target(provided: bool, kind: str) -> KitTarget:
    capability = Capability(
        id="GripperClient",
        type=kind,
        provided=provided,
        dialect=Dialect.NATIVE,
        node_id="ns=2;s=robot/GripperClient",
        browse_path="/Robot/Capabilities/GripperClient",
    )
    actor = Actor(
        node_id="ns=2;s=robot",
        browse_path="/Robot",
        display_name="Robot",
        capabilities=(capability,),
    )
    return KitTarget(capability, actor, "ns=2;s=robot/Capabilities/RobotWiring")


def test_a_required_target_of_a_signed_type_gets_a_mis_signed_provider() -> None:
    """plan_reference offers a required target a provider with the type's members, one of
    them of another signature; a provided target, whose actor checks no member, gets none."""
    kind = "urn:example:capability:gripper:1"
    required, provided = _target(False, kind), _target(True, kind)
    plan = plan_reference([required], {kind: (GRIP, OPENED)})
    wrong = plan.counterparts[required.capability.node_id].mis_signed
    assert wrong is not None
    made = {c.id: c for c in plan.capabilities}[wrong]
    assert (made.type, made.provided) == (kind, True)
    assert made.members == mis_signed([GRIP, OPENED])
    plan = plan_reference([provided], {kind: (GRIP, OPENED)})
    assert plan.counterparts[provided.capability.node_id].mis_signed is None
