"""The kit against a second OPC UA stack: a robot and a gripper on node-opcua, written from
docs/information-model.md and the published types alone (examples/node_opcua).

``.ci/run`` installs the package (``npm ci``); without ``node`` the tests skip, saying so.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import shutil
import signal
from collections.abc import AsyncIterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from wired.conformance import Cases, Report, RunOptions, Verdict, run_conformance

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = ROOT / "examples/node_opcua"
TYPES = ROOT / "wired/actor/types"
START_WAIT = 120.0
"""Seconds node-opcua may take to start both servers (it makes its certificates first)."""

pytestmark = pytest.mark.skipif(
    shutil.which("node") is None,
    reason="Node.js is not installed: the node-opcua actors cannot run (.ci/run installs it)",
)


@dataclass
class NodeCell:
    """The running node-opcua pair and a way to restart it on its ports."""

    robot: str
    gripper: str
    process: asyncio.subprocess.Process
    lines: asyncio.Queue[dict[str, object]]
    """The JSON lines the process prints (its other output is read and dropped)."""

    async def next_line(self) -> dict[str, object]:
        """The next JSON line, waiting at most ``START_WAIT``."""
        async with asyncio.timeout(START_WAIT):
            return await self.lines.get()

    async def restart(self) -> None:
        """Restart both servers (SIGUSR2) and return once they answer again."""
        self.process.send_signal(signal.SIGUSR2)
        assert (await self.next_line()) == {"restarted": True}


async def _read(
    process: asyncio.subprocess.Process, lines: asyncio.Queue[dict[str, object]]
) -> None:
    """Drain the process's stdout (node-opcua prints warnings there), keeping the JSON lines."""
    assert process.stdout is not None
    async for raw in process.stdout:
        text = raw.decode().strip()
        if text.startswith("{"):
            await lines.put(json.loads(text))
    await lines.put({"exited": process.returncode})


@contextlib.asynccontextmanager
async def node_cell(state: Path) -> AsyncIterator[NodeCell]:
    """The node-opcua robot and gripper on loopback, port 0; stopped on exit."""
    if not (PACKAGE / "node_modules/node-opcua").is_dir():
        pytest.fail(f"node-opcua is not installed: run `npm ci` in {PACKAGE} (.ci/run does)")
    process = await asyncio.create_subprocess_exec(
        "node",
        str(PACKAGE / "actors.js"),
        "--state",
        str(state),
        "--types",
        str(TYPES),
        cwd=PACKAGE,
        stdout=asyncio.subprocess.PIPE,
        stderr=asyncio.subprocess.DEVNULL,
    )
    lines: asyncio.Queue[dict[str, object]] = asyncio.Queue()
    try:
        async with asyncio.TaskGroup() as group:
            group.create_task(_read(process, lines))
            cell = NodeCell("", "", process, lines)
            first = await cell.next_line()
            assert "robot" in first, f"the node-opcua actors did not start: {first}"
            cell.robot, cell.gripper = str(first["robot"]), str(first["gripper"])
            try:
                yield cell
            finally:
                process.terminate()
    finally:
        if process.returncode is None:
            process.kill()
        async with asyncio.timeout(20):
            await process.wait()


def _outcome(report: Report) -> dict[str, set[str]]:
    found: dict[str, set[str]] = {}
    for result in report.results:
        found.setdefault(result.verdict.value, set()).add(result.case.id)
    return found


async def test_node_opcua_robot_passes_every_case_that_applies(tmp_path: Path) -> None:
    """The node-opcua robot (a required gripper client) fails no case, restart included."""
    async with node_cell(tmp_path / "state") as cell:
        options = RunOptions(write=True, remotes=[cell.gripper], restart=cell.restart)
        report = await run_conformance(cell.robot, options)
    assert report.failures == (), [(r.case.id, r.expected, r.got) for r in report.failures]
    assert report.restored is True
    outcome = _outcome(report)
    assert {
        Cases.REQUIRED_REPLACES.id,
        Cases.REFUSE_MISSING_MEMBER.id,
        Cases.REFUSE_OTHER_ACTOR.id,
        Cases.ARGUMENT_RESULTS.id,
        Cases.MODEL_CHANGE_EVENT.id,
        Cases.RESTART.id,
    } <= outcome["pass"]
    assert all(r.note for r in report.results if r.verdict is Verdict.NOT_APPLICABLE)


async def test_node_opcua_gripper_passes_every_case_that_applies(tmp_path: Path) -> None:
    """The node-opcua gripper (provided, MaxWirings 2, ImplementedBy) fails no case."""
    async with node_cell(tmp_path / "state") as cell:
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
