"""``wired sim TOPOLOGY`` as a process applies each saved change of its file to the live cell.

Loopback, ephemeral ports (the OS picks), each test bounded in time; the process is always
stopped (SIGTERM, then killed).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import shutil
import signal
import sys
from collections.abc import AsyncIterator
from pathlib import Path

import pytest

from wired.sim import changes
from wired.sim.topology import Topology, default_topology_path, load_topology

COMMAND = (sys.executable, "-m", "wired.sim")

pytestmark = pytest.mark.timeout(90)


def save(path: Path, topology: Topology) -> None:
    """Save ``topology`` as the engineer would, in one step (JSON is YAML)."""
    data = topology.model_dump(mode="json", exclude_none=True)
    temporary = path.with_suffix(".tmp")
    temporary.write_text(json.dumps(data, indent=1), encoding="utf-8")
    temporary.replace(path)


@contextlib.asynccontextmanager
async def sim(topology: Path) -> AsyncIterator[asyncio.subprocess.Process]:
    """``wired sim TOPOLOGY --ports ephemeral`` until its first status block; always stopped."""
    process = await asyncio.create_subprocess_exec(
        *COMMAND,
        str(topology),
        "--ports",
        "ephemeral",
        "--interval",
        "0.5",
        stdout=asyncio.subprocess.PIPE,
        stderr=asyncio.subprocess.PIPE,
    )
    try:
        await lines_until(process, "started")
        yield process
    finally:
        if process.returncode is None:
            process.send_signal(signal.SIGTERM)
            try:
                await asyncio.wait_for(process.wait(), timeout=15)
            except TimeoutError:
                process.kill()
                await process.wait()


async def lines_until(process: asyncio.subprocess.Process, wanted: str) -> list[str]:
    """Stdout lines up to the first that contains ``wanted`` (at most 30 s)."""
    assert process.stdout is not None
    seen: list[str] = []
    try:
        async with asyncio.timeout(30):
            while True:
                raw = await process.stdout.readline()
                if not raw:
                    raise AssertionError(f"exited before {wanted!r}: {seen[-20:]}")
                line = raw.decode().rstrip()
                seen.append(line)
                if wanted in line:
                    return seen
    except TimeoutError:
        said = [line for line in seen if not line.startswith(("  ", "["))]
        raise AssertionError(f"no {wanted!r} within 30 s; said: {said[-10:]}") from None


async def test_a_saved_change_of_the_topology_file_reaches_the_running_cell(
    tmp_path: Path,
) -> None:
    """Saving the file with plotter4 removed takes plotter4 out of the running cell."""
    path = tmp_path / "topology.yaml"
    shutil.copy(default_topology_path(), path)
    async with sim(path) as process:
        save(path, changes.removed(load_topology(path), "plotter4"))
        await lines_until(process, "topology.yaml: removed plotter4")
        block = await lines_until(process, "started")  # the next status block
        block += await lines_until(process, "turntable2")
        assert not any(line.lstrip().startswith("plotter4 ") for line in block), block


async def test_a_file_that_does_not_load_is_one_line_and_the_next_save_applies(
    tmp_path: Path,
) -> None:
    """A broken save is said in one line and ignored; the next good save is applied."""
    path = tmp_path / "topology.yaml"
    shutil.copy(default_topology_path(), path)
    async with sim(path) as process:
        path.write_text("machines:\n  - {id: m1, kind: robot}\n", encoding="utf-8")
        said = await lines_until(process, "not applied")
        assert "Traceback" not in "\n".join(said)
        save(
            path,
            changes.with_variant(
                load_topology(default_topology_path()), "plotter3", "pallet-sync:2"
            ),
        )
        await lines_until(process, "topology.yaml: plotter3 is now pallet-sync:2")
