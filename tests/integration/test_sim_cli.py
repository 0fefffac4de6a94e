"""``python -m wired.sim`` as a process: it runs the cell, prints status and stops cleanly."""

from __future__ import annotations

import asyncio
import signal
import sys
import time

import pytest

COMMAND = (sys.executable, "-m", "wired.sim")


async def test_wired_run_prints_production_and_exits_after_its_duration() -> None:
    """With --wire and --duration the command wires the cell, shows pallets finish, exits 0."""
    process = await asyncio.create_subprocess_exec(
        *COMMAND,
        "--wire",
        "--duration",
        "8",
        "--interval",
        "0.5",
        stdout=asyncio.subprocess.PIPE,
        stderr=asyncio.subprocess.PIPE,
    )
    async with asyncio.timeout(20):
        out, err = await process.communicate()
    text = out.decode()
    assert process.returncode == 0, err.decode()
    assert "8 machines up" in text
    assert "wired 8 of 8 wires" in text
    last = [line for line in text.splitlines() if "finished" in line][-1]
    assert "finished 0 " not in last
    assert "turntable1.EAST_SERVER" in text  # turntable2's WEST side shows its wire
    assert "stopped in" in text


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
async def test_a_signal_stops_the_cell_within_seconds(signum: int) -> None:
    """SIGINT or SIGTERM makes a running cell close all servers and exit 0 within seconds."""
    process = await asyncio.create_subprocess_exec(
        *COMMAND,
        "--interval",
        "0.5",
        stdout=asyncio.subprocess.PIPE,
        stderr=asyncio.subprocess.PIPE,
    )
    assert process.stdout is not None
    async with asyncio.timeout(20):
        while b"factory-in-a-box: started" not in await process.stdout.readline():
            pass
        process.send_signal(signum)
        began = time.monotonic()
        rest, err = await process.communicate()
        assert time.monotonic() - began < 5.0  # measured well under 1 s
    assert process.returncode == 0, err.decode()
    assert b"stopped in" in rest


async def test_a_bad_topology_is_an_error_naming_the_field(tmp_path: object) -> None:
    """A topology with an unknown machine kind exits 1 and names the field and line."""
    from pathlib import Path

    path = Path(str(tmp_path)) / "bad.yaml"
    path.write_text("machines:\n  - {id: m1, kind: robot}\n")
    process = await asyncio.create_subprocess_exec(
        *COMMAND, str(path), stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.PIPE
    )
    async with asyncio.timeout(20):
        _, err = await process.communicate()
    assert process.returncode == 1
    assert "machines[0].kind (line 2)" in err.decode()
