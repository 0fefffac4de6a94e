"""IM-50: the internal wiring client checks each member's signature against the published type.

Every call goes through a plain OPC UA client to the robot's Wiring endpoint; the remotes
are real asyncua servers on 127.0.0.1 port 0 (tests/integration/sdk_typed_cell.py).
"""

from __future__ import annotations

import logging
from pathlib import Path

import pytest
from asyncua import Client, ua

from tests.integration.sdk_cell import status_name, wire_gripper
from tests.integration.sdk_typed_cell import (
    GRIPPER_URI,
    Members,
    argument,
    typed_gripper,
    typed_robot,
    wires_of,
)
from wired.actor import CapabilityDefinition, Member, MemberKind
from wired.actor.definitions import Argument

BOOLEAN, INT32, DOUBLE = ua.ObjectIds.Boolean, ua.ObjectIds.Int32, ua.ObjectIds.Double


async def test_a_remote_with_the_published_signatures_is_accepted() -> None:
    """A gripper whose Grip and Opened are as published is wired, with both members resolved."""
    async with typed_gripper() as gripper, typed_robot() as robot, Client(robot.url) as client:
        result = await wire_gripper(client, robot, gripper)
        assert status_name(result) == "Good"
        assert [w["RemoteEndpoint"] for w in await wires_of(client, robot)] == [gripper.url]
        assert dict(robot.changes[-1].wires[0].members) == {
            "Grip": gripper.grip,
            "Opened": gripper.opened,
        }


@pytest.mark.parametrize(
    ("members", "reason"),
    [
        (
            Members(grip_inputs=(argument("Close", INT32),)),
            "method Grip: input argument 0 is Close (Int32), not Close (Boolean)",
        ),
        (
            Members(grip_inputs=()),
            "method Grip: input arguments are none, not (Close: Boolean)",
        ),
        (
            Members(grip_inputs=(argument("Shut", BOOLEAN),)),
            "method Grip: input argument 0 is Shut (Boolean), not Close (Boolean)",
        ),
        (
            Members(grip_inputs=(argument("Close", BOOLEAN), argument("Force", DOUBLE))),
            "input arguments are (Close: Boolean, Force: Double), not (Close: Boolean)",
        ),
        (
            Members(grip_outputs=(argument("Done", BOOLEAN),)),
            "method Grip: output arguments are (Done: Boolean), not none",
        ),
        (
            Members(opened=ua.Variant(0, ua.VariantType.Int32)),
            "variable Opened is of data type Int32, not Boolean",
        ),
        (
            Members(opened_data_type=99_999),
            "variable Opened is of data type i=99999, not Boolean",
        ),
    ],
    ids=[
        "wrong-input-type",
        "missing-input",
        "wrong-input-name",
        "extra-input",
        "unexpected-output",
        "wrong-variable-type",
        "unknown-variable-type",
    ],
)
async def test_a_wrong_signature_is_refused_and_changes_nothing(
    members: Members, reason: str, caplog: pytest.LogCaptureFixture
) -> None:
    """BadTypeMismatch marking RemoteNodeId, for the signature's reason; the old wire stays."""
    async with (
        typed_gripper() as good,
        typed_gripper(members) as bad,
        typed_robot() as robot,
        Client(robot.url) as client,
    ):
        assert status_name(await wire_gripper(client, robot, good)) == "Good"
        before = await wires_of(client, robot)
        told = len(robot.changes)
        with caplog.at_level(logging.WARNING, logger="wired.actor.methods"):
            result = await wire_gripper(client, robot, bad)
        assert status_name(result) == "BadTypeMismatch"
        marked = [i for i, code in enumerate(result.InputArgumentResults) if not code.is_good()]
        assert marked == [3]
        assert reason in caplog.text
        assert await wires_of(client, robot) == before
        assert len(robot.changes) == told
        assert [r.outcome for r in robot.host.calls][-1] == "BadTypeMismatch"


async def test_members_found_beside_the_capability_are_checked_too() -> None:
    """Without ImplementedBy, a member found by browse name with a wrong data type is refused."""
    wrong = Members(opened=ua.Variant("open", ua.VariantType.String))
    async with (
        typed_gripper(wrong, implemented_by=False) as gripper,
        typed_robot() as robot,
        Client(robot.url) as client,
    ):
        assert status_name(await wire_gripper(client, robot, gripper)) == "BadTypeMismatch"
        assert await wires_of(client, robot) == []
        assert robot.changes == []


async def test_a_subtype_counts_as_its_built_in_type() -> None:
    """A variable of DataType Duration (a subtype of Double) matches a Double member."""
    definition = CapabilityDefinition(
        GRIPPER_URI,
        members=(
            Member("Grip", MemberKind.METHOD, inputs=(Argument("Close", "Boolean"),)),
            Member("Opened", MemberKind.VARIABLE, data_type="Double"),
        ),
    )
    duration = Members(
        opened=ua.Variant(0.5, ua.VariantType.Double), opened_data_type=ua.ObjectIds.Duration
    )
    structure = Members(
        opened=ua.Variant(0.5, ua.VariantType.Double), opened_data_type=ua.ObjectIds.Argument
    )
    async with (
        typed_gripper(duration) as subtype,
        typed_gripper(structure) as other,
        typed_robot(definitions=[definition]) as robot,
        Client(robot.url) as client,
    ):
        assert status_name(await wire_gripper(client, robot, other)) == "BadTypeMismatch"
        assert status_name(await wire_gripper(client, robot, subtype)) == "Good"
        assert [w["RemoteEndpoint"] for w in await wires_of(client, robot)] == [subtype.url]


async def test_a_definition_stating_no_signature_checks_none() -> None:
    """Members defined in Python without arguments or data type are matched by name only."""
    loose = CapabilityDefinition(
        GRIPPER_URI,
        members=(Member("Grip", MemberKind.METHOD), Member("Opened", MemberKind.VARIABLE)),
    )
    odd = Members(
        grip_inputs=(argument("Anything", INT32),), opened=ua.Variant(7, ua.VariantType.Int32)
    )
    async with (
        typed_gripper(odd) as gripper,
        typed_robot(definitions=[loose]) as robot,
        Client(robot.url) as client,
    ):
        assert status_name(await wire_gripper(client, robot, gripper)) == "Good"


async def test_a_method_of_no_arguments_is_checked_when_the_definition_says_so() -> None:
    """``signature=True`` on a Member without arguments refuses a remote that takes some."""
    strict = CapabilityDefinition(
        GRIPPER_URI,
        members=(Member("Grip", MemberKind.METHOD, signature=True),),
    )
    async with (
        typed_gripper() as gripper,
        typed_robot(definitions=[strict]) as robot,
        Client(robot.url) as client,
    ):
        assert status_name(await wire_gripper(client, robot, gripper)) == "BadTypeMismatch"


async def test_a_stored_wire_whose_remote_changed_its_signature_is_dropped_at_restart(
    tmp_path: Path,
) -> None:
    """At restart a stored wire to a remote that now has another signature is dropped, reported."""
    async with typed_gripper() as gripper:
        port = int(gripper.url.rsplit(":", 1)[1])
        async with typed_robot(state_dir=tmp_path) as robot, Client(robot.url) as client:
            assert status_name(await wire_gripper(client, robot, gripper)) == "Good"
    changed = Members(grip_inputs=(argument("Close", INT32),))
    async with (
        typed_gripper(changed, port=port),
        typed_robot(state_dir=tmp_path) as again,
        Client(again.url) as client,
    ):
        assert await wires_of(client, again) == []
        assert again.changes == []
        [issue] = again.host.issues
        assert "GripperClient: dropped BadTypeMismatch" in issue.message
        assert "input argument 0 is Close (Int32)" in issue.message
