"""The node-opcua reference actors (examples/node_opcua) as a child process, for the tests.

``node_cell(state)`` starts ``node actors.js``, which puts a robot and a gripper on two
node-opcua servers on loopback, port 0, and prints their endpoints as one JSON line;
``NodeCell.restart`` restarts both on their ports (SIGUSR2). The kit's tests
(tests/conformance/test_node_opcua.py) and the daemon's (tests/e2e/test_cross_stack.py)
share it. ``missing()`` says why it cannot run here (no ``node``, no ``npm ci``), or None.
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

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = ROOT / "examples/node_opcua"
TYPES = ROOT / "wired/actor/types"
START_WAIT = 120.0
"""Seconds node-opcua may take to start both servers (it makes its certificates first)."""
ROBOT_NODES = "ns=1;s=Robot"
"""The robot actor's NodeId (node-opcua's own namespace is index 1); its parts below it."""
GRIPPER_NODES = "ns=1;s=Gripper"


def missing() -> str | None:
    """Why the node-opcua actors cannot run here, or None when they can."""
    if shutil.which("node") is None:
        return "Node.js is not installed: the node-opcua actors cannot run (.ci/run installs it)"
    if not (PACKAGE / "node_modules/node-opcua").is_dir():
        return f"node-opcua is not installed: run `npm ci --prefix {PACKAGE}` (.ci/run does)"
    return None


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
