"""The kit against a third OPC UA stack: a gripper provider on open62541, through its Python
binding o6, written from docs/information-model.md and the published types alone
(examples/open62541).

o6 comes with the dev extras (pyproject.toml); without it the test skips, saying so.
``WIRED_O6_PYTHON`` names another interpreter to run the gripper with (one that has o6).
This process never imports o6: importing it starts o6's ten-minute Script Mode timer (no
o6 Credential here), at the end of which it ends the process that imported it.
"""

from __future__ import annotations

import asyncio
import contextlib
import io
import json
import os
import random
import socket
import subprocess
import sys
from collections.abc import AsyncIterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from wired.commands.conformance import conformance_main
from wired.conformance import Cases

ROOT = Path(__file__).resolve().parents[2]
GRIPPER = ROOT / "examples/open62541/gripper.py"
TYPES = ROOT / "wired/actor/types"
PYTHON = os.environ.get("WIRED_O6_PYTHON", sys.executable)
START_WAIT = 30.0
"""Seconds the gripper may take to import o6 and start its server."""


def _has_o6() -> bool:
    """Whether ``PYTHON`` can import o6 (looked up without importing it)."""
    probe = "import importlib.util, sys; sys.exit(importlib.util.find_spec('o6') is None)"
    return subprocess.run([PYTHON, "-c", probe], timeout=30, check=False).returncode == 0


pytestmark = [
    pytest.mark.skipif(
        not _has_o6(),
        reason=f"o6 is not installed for {PYTHON}: the open62541 gripper cannot run"
        " (pip install -e '.[dev]' brings it)",
    ),
    pytest.mark.timeout(120),
]


def _free_port() -> int:
    """A port below 32768 (Linux's ephemeral range) nobody listens on, on any interface:
    o6 cannot tell back the port it bound for 0, and it listens on every interface."""
    for _ in range(100):
        port = random.randrange(20000, 32768)
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
            try:
                probe.bind(("", port))
            except OSError:
                continue
            return port
    raise RuntimeError("no free port below 32768")


@dataclass
class O6Gripper:
    """The running gripper: its endpoint, its process id and what it printed."""

    endpoint: str
    pid: int
    lines: asyncio.Queue[dict[str, object]]
    log: Path


async def _read(
    process: asyncio.subprocess.Process, lines: asyncio.Queue[dict[str, object]]
) -> None:
    """Drain the gripper's stdout (o6 prints a banner there), keeping the JSON lines."""
    assert process.stdout is not None
    async for raw in process.stdout:
        text = raw.decode(errors="replace").strip()
        if text.startswith("{"):
            await lines.put(json.loads(text))
    await lines.put({"exited": await process.wait()})


@contextlib.asynccontextmanager
async def o6_gripper(state: Path, log: Path) -> AsyncIterator[O6Gripper]:
    """The gripper on a free port; another port if that one was taken meanwhile."""
    for _attempt in range(3):
        port = _free_port()
        with open(log, "ab") as stderr:
            process = await asyncio.create_subprocess_exec(
                PYTHON,
                str(GRIPPER),
                "--port",
                str(port),
                "--state",
                str(state),
                "--types",
                str(TYPES),
                stdout=asyncio.subprocess.PIPE,
                stderr=stderr,
            )
        lines: asyncio.Queue[dict[str, object]] = asyncio.Queue()
        reader = asyncio.create_task(_read(process, lines))
        try:
            async with asyncio.timeout(START_WAIT):
                first = await lines.get()
            if "gripper" in first:
                yield O6Gripper(str(first["gripper"]), int(str(first["pid"])), lines, log)
                return
        finally:
            if process.returncode is None:
                process.terminate()
                try:
                    async with asyncio.timeout(10):
                        await process.wait()
                except TimeoutError:
                    process.kill()
                    await process.wait()
            reader.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await reader
    pytest.fail(f"the o6 gripper did not start: {log.read_text(errors='replace')[-2000:]}")


async def test_command_on_o6_gripper_passes_every_case_that_applies(tmp_path: Path) -> None:
    """``wired conformance GRIPPER --write --restart-cmd 'kill -USR2 PID'`` on the o6 gripper
    exits 0: every case passes (the provider's, MaxWirings, ImplementedBy, model-change
    events and the restart among them) or is not applicable with its reason; wires restored."""
    async with o6_gripper(tmp_path / "wires.json", tmp_path / "gripper.log") as gripper:
        out = io.StringIO()
        restart = f"kill -USR2 {gripper.pid}"
        argv = [gripper.endpoint, "--write", "--restart-cmd", restart, "--json"]
        code = await asyncio.to_thread(conformance_main, argv, stdout=out)
    [server] = json.loads(out.getvalue())["servers"]
    results = server["results"]
    log = gripper.log.read_text(errors="replace")[-2000:]
    failures = [
        (r["id"], r["expected"], r["got"])
        for r in results
        if r["verdict"] != "pass" and r["verdict"] != "not applicable"
    ]
    assert code == 0, (failures, log)
    verdicts = {r["id"]: r["verdict"] for r in results}
    assert set(verdicts.values()) == {"pass", "not applicable"}, failures
    assert all(r["note"] for r in results if r["verdict"] == "not applicable")
    passed = {case for case, verdict in verdicts.items() if verdict == "pass"}
    assert {
        Cases.IMPLEMENTED_BY.id,
        Cases.MAX_WIRINGS.id,
        Cases.WIRING_METHODS.id,
        Cases.PROVIDED_ADDS.id,
        Cases.PROVIDED_IDEMPOTENT.id,
        Cases.ENDPOINT_FORMS.id,
        Cases.REFUSE_WRONG_TYPE.id,
        Cases.REFUSE_UNREACHABLE.id,
        Cases.REFUSE_MALFORMED.id,
        Cases.CLEAR_ONE.id,
        Cases.CLEAR_ALL.id,
        Cases.CLEAR_MISSING.id,
        Cases.MAX_WIRINGS_ENFORCED.id,
        Cases.MODEL_CHANGE_EVENT.id,
        Cases.RESTART.id,
    } <= passed
    assert server["restored"] is True
