"""The kit against a second OPC UA stack: a robot and a gripper on node-opcua, written from
docs/information-model.md and the published types alone (examples/node_opcua).

``.ci/run`` installs the package (``npm ci``); without ``node`` the tests skip, saying so.
"""

from __future__ import annotations

import asyncio
import contextlib
import io
import json
import shutil
from collections.abc import AsyncIterator
from pathlib import Path

import pytest

from tests.conformance.node_cell import PACKAGE, NodeCell, node_cell
from wired.commands.conformance import conformance_main
from wired.conformance import Cases, Report, RunOptions, Verdict, run_conformance

pytestmark = pytest.mark.skipif(
    shutil.which("node") is None,
    reason="Node.js is not installed: the node-opcua actors cannot run (.ci/run installs it)",
)


@contextlib.asynccontextmanager
async def started(state: Path) -> AsyncIterator[NodeCell]:
    """The node-opcua pair; a failure (not a skip) when node runs but ``npm ci`` was not run."""
    if not (PACKAGE / "node_modules/node-opcua").is_dir():
        pytest.fail(f"node-opcua is not installed: run `npm ci` in {PACKAGE} (.ci/run does)")
    async with node_cell(state) as cell:
        yield cell


def _outcome(report: Report) -> dict[str, set[str]]:
    found: dict[str, set[str]] = {}
    for result in report.results:
        found.setdefault(result.verdict.value, set()).add(result.case.id)
    return found


async def test_node_opcua_robot_passes_every_case_that_applies(tmp_path: Path) -> None:
    """The node-opcua robot (a required gripper client) fails no case, restart included."""
    async with started(tmp_path / "state") as cell:
        options = RunOptions(write=True, remotes=[cell.gripper], restart=cell.restart)
        report = await run_conformance(cell.robot, options)
    assert report.failures == (), [(r.case.id, r.expected, r.got) for r in report.failures]
    assert report.restored is True
    outcome = _outcome(report)
    assert {
        Cases.REQUIRED_REPLACES.id,
        Cases.REFUSE_MISSING_MEMBER.id,
        Cases.REFUSE_WRONG_SIGNATURE.id,
        Cases.REFUSE_OTHER_ACTOR.id,
        Cases.ARGUMENT_RESULTS.id,
        Cases.MODEL_CHANGE_EVENT.id,
        Cases.RESTART.id,
    } <= outcome["pass"]
    assert set(outcome) == {"pass", "not applicable"}
    assert all(r.note for r in report.results if r.verdict is Verdict.NOT_APPLICABLE)


async def test_node_opcua_gripper_passes_every_case_that_applies(tmp_path: Path) -> None:
    """The node-opcua gripper (provided, MaxWirings 2, ImplementedBy) fails no case."""
    async with started(tmp_path / "state") as cell:
        options = RunOptions(write=True, remotes=[cell.robot], restart=cell.restart)
        report = await run_conformance(cell.gripper, options)
    assert report.failures == (), [(r.case.id, r.expected, r.got) for r in report.failures]
    assert report.restored is True
    assert {
        Cases.PROVIDED_ADDS.id,
        Cases.PROVIDED_IDEMPOTENT.id,
        Cases.ENDPOINT_FORMS.id,
        Cases.MAX_WIRINGS_ENFORCED.id,
        Cases.IMPLEMENTED_BY.id,
        Cases.RESTART.id,
    } <= _outcome(report)["pass"]
    assert set(_outcome(report)) == {"pass", "not applicable"}
    assert all(r.note for r in report.results if r.verdict is Verdict.NOT_APPLICABLE)


async def test_command_on_node_opcua_robot_exits_0(tmp_path: Path) -> None:
    """``wired conformance ROBOT --write --remote GRIPPER --json`` exits 0: every case passes
    or is not applicable with its reason (the restart, tested above, is skipped), and the
    wires are restored."""
    async with started(tmp_path / "state") as cell:
        out = io.StringIO()
        argv = [cell.robot, "--write", "--remote", cell.gripper, "--json"]
        code = await asyncio.to_thread(conformance_main, argv, stdout=out)
    [server] = json.loads(out.getvalue())["servers"]
    results = server["results"]
    assert code == 0, [
        (r["id"], r["expected"], r["got"]) for r in results if r["verdict"] == "fail"
    ]
    verdicts = {r["id"]: r["verdict"] for r in results}
    assert verdicts.pop(Cases.RESTART.id) == "skipped"
    assert set(verdicts.values()) == {"pass", "not applicable"}
    assert all(r["note"] for r in results if r["verdict"] == "not applicable")
    assert server["restored"] is True
