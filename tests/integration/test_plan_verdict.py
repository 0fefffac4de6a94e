"""A spec asking more of an exclusive provider than it serves: plan, apply and the daemon say so.

Two SDK robots and two grippers on loopback; gripper A serves one consumer (MaxWirings 1)
and the spec gives it both robots, while robot 1 is wired to gripper B.
"""

from __future__ import annotations

import asyncio
import io
import json
from collections.abc import AsyncIterator
from contextlib import AsyncExitStack
from dataclasses import dataclass
from pathlib import Path

import pytest
from asyncua import Client

from tests.e2e.harness import running_daemon
from tests.integration.sdk_cell import Gripper, Robot, gripper_server, robot_server, wire_gripper
from wired.commands.apply import Approval, apply_once
from wired.commands.plan import plan_once

pytestmark = pytest.mark.timeout(120)


@dataclass
class TwoRobots:
    robot1: Robot
    robot2: Robot
    gripper_a: Gripper
    gripper_b: Gripper
    spec: Path


@pytest.fixture
async def contradictory(tmp_path: Path) -> AsyncIterator[TwoRobots]:
    async with AsyncExitStack() as stack:
        robot1 = await stack.enter_async_context(robot_server())
        robot2 = await stack.enter_async_context(robot_server())
        gripper_a = await stack.enter_async_context(gripper_server(max_wirings=1))
        gripper_b = await stack.enter_async_context(gripper_server(max_wirings=1))
        client = Client(robot1.url)
        async with client:
            result = await wire_gripper(client, robot1, gripper_b)
            assert result.StatusCode.is_good()
        spec = tmp_path / "cell.yaml"
        spec.write_text(
            "apiVersion: wired/v1\nkind: WiringSpec\nmetadata: {name: native-interop}\n"
            "servers:\n"
            f'  robot1: {{endpoint: "{robot1.url}"}}\n'
            f'  robot2: {{endpoint: "{robot2.url}"}}\n'
            f'  gripperA: {{endpoint: "{gripper_a.url}"}}\n'
            f'  gripperB: {{endpoint: "{gripper_b.url}"}}\n'
            "wires:\n"
            "  - {required: robot1/GripperClient, provided: gripperA/GripServer}\n"
            "  - {required: robot2/GripperClient, provided: gripperA/GripServer}\n"
        )
        yield TwoRobots(robot1, robot2, gripper_a, gripper_b, spec)


async def plan_of(spec: Path, **options: bool) -> tuple[int, str]:
    out = io.StringIO()
    code = await plan_once(spec, out=out, **options)
    return code, out.getvalue()


async def test_plan_reports_the_overcommitted_provider_once(contradictory: TwoRobots) -> None:
    """Text: the provider, its capacity and both consumers with their lines, the calls it can
    make, never 'matches' nor 'not ours'; exit 1 with and without --detailed-exitcode."""
    spec = contradictory.spec
    code, text = await plan_of(spec, detailed_exitcode=True)
    assert code == 1, text
    assert (
        "gripperA/GripServer serves at most 1 consumer(s) (MaxWirings), but the spec gives it 2:"
        f" robot1/GripperClient ({spec}:10), robot2/GripperClient ({spec}:11)" in text
    )
    assert text.count("serves at most 1 consumer(s) (MaxWirings), but the spec gives it") == 1
    assert "~ robot1/GripperClient -> gripperA/GripServer (was gripperB/GripServer)" in text
    assert "matches" not in text
    assert "not ours" not in text
    assert "? robot2/GripperClient could use gripperB/GripServer (1 free)" in text
    code, _ = await plan_of(spec)
    assert code == 1


async def test_plan_json_classifies_the_drift(contradictory: TwoRobots) -> None:
    """JSON: the reason SpecExceedsCapacity with exit code 1, the provider's drift not
    repairable with a fix, robot1's wrong wire repaired by a call."""
    code, text = await plan_of(contradictory.spec, as_json=True, detailed_exitcode=True)
    document = json.loads(text)
    assert code == 1
    assert document["result"]["reason"] == "SpecExceedsCapacity"
    assert document["result"]["exitCode"] == 1
    drift = {(d["capability"], d["kind"]): d for d in document["drift"]}
    over = drift[("gripperA/GripServer", "SpecExceedsCapacity")]
    assert (over["repair"], over["repairable"]) == ("none", False)
    assert over["fix"]
    assert drift[("robot1/GripperClient", "WrongWire")]["repair"] == "call"
    assert drift[("robot2/GripperClient", "SpecExceedsCapacity")]["repair"] == "none"


async def test_apply_does_what_it_safely_can_and_exits_1(contradictory: TwoRobots) -> None:
    """apply moves robot1 to gripper A (the spec's first consumer), leaves robot2 unwired,
    and exits 1 saying the cell does not match."""
    out = io.StringIO()
    code = await apply_once(contradictory.spec, approval=Approval(yes=True), out=out)
    assert code == 1, out.getvalue()
    assert "Apply incomplete." in out.getvalue()
    assert "Apply complete" not in out.getvalue()
    [(endpoint, _)] = contradictory.robot1.gripper_client.wires
    assert endpoint.rstrip("/") == contradictory.gripper_a.url.rstrip("/")
    assert contradictory.robot2.gripper_client.wires == {}
    code, text = await plan_of(contradictory.spec, detailed_exitcode=True)
    assert code == 1, text
    assert "No changes." in text


async def test_daemon_is_not_ready_with_the_same_reason(contradictory: TwoRobots) -> None:
    """The daemon's Ready condition is False with reason SpecExceedsCapacity."""
    async with running_daemon(contradictory.spec) as daemon:
        deadline = asyncio.get_running_loop().time() + 20
        while True:
            ready = next(c for c in (await daemon.status())["conditions"] if c["type"] == "Ready")
            if ready["reason"] == "SpecExceedsCapacity":
                break
            assert asyncio.get_running_loop().time() < deadline, ready
            await asyncio.sleep(0.1)
        assert ready["status"] == "False"
