"""``python -m wired.sim`` as a process: it runs the cell, prints status and stops cleanly.

The shipped topology's own ports (4840-4847) may be taken on a CI machine, so the tests of
the default (fixed) ports run a copy of it on ports below 32768 found free at test time
(out of the range the OS hands out for port 0); the others ask for ephemeral ports.
"""

from __future__ import annotations

import asyncio
import random
import re
import signal
import socket
import sys
import time
from pathlib import Path

import pytest

from wired.commands.plan import plan_once
from wired.sim.cell import start_cell
from wired.sim.cli import wire_as_specified
from wired.sim.topology import default_topology_path, load_topology
from wired.sim.wiring import apply_plan

COMMAND = (sys.executable, "-m", "wired.sim")
SHIPPED_SPEC = Path(__file__).resolve().parents[2] / "config" / "factory-in-a-box.yaml"


def free_low_ports(count: int) -> list[int]:
    """``count`` loopback ports in 20000-32767 that nobody listens on right now."""
    found: list[int] = []
    for port in random.sample(range(20000, 32768), 200):
        with socket.socket() as probe:
            try:
                probe.bind(("127.0.0.1", port))
            except OSError:
                continue
        found.append(port)
        if len(found) == count:
            return found
    raise AssertionError(f"fewer than {count} free ports below 32768")


def moved(text: str, ports: dict[int, int]) -> str:
    """``text`` with every ``127.0.0.1:OLD`` of ``ports`` made ``127.0.0.1:NEW``."""
    return re.sub(
        r"127\.0\.0\.1:(\d+)",
        lambda m: f"127.0.0.1:{ports.get(int(m[1]), int(m[1]))}",
        text,
    )


def shipped_cell_on(tmp_path: Path, ports: list[int]) -> tuple[Path, Path]:
    """Copies of the shipped topology and spec, both on ``ports`` instead of 4840-4847."""
    topology = load_topology(default_topology_path())
    old = [machine.port for machine in topology.machines]
    assert all(port is not None for port in old)
    mapping = {port: new for port, new in zip(old, ports, strict=True) if port is not None}
    text = default_topology_path().read_text()
    topology_copy, spec_copy = tmp_path / "topology.yaml", tmp_path / "spec.yaml"
    topology_copy.write_text(re.sub(r"port: (\d+)", lambda m: f"port: {mapping[int(m[1])]}", text))
    spec_copy.write_text(moved(SHIPPED_SPEC.read_text(), mapping))
    return topology_copy, spec_copy


async def test_wired_run_prints_production_and_exits_after_its_duration() -> None:
    """With --wire and --duration the command wires the cell, shows pallets finish, exits 0."""
    process = await asyncio.create_subprocess_exec(
        *COMMAND,
        "--ports",
        "ephemeral",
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
        "--ports",
        "ephemeral",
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


async def test_default_ports_are_the_topologys_and_wire_leaves_plan_nothing_to_do(
    tmp_path: Path,
) -> None:
    """Without --ports a topology giving every machine a port runs on them; after --wire,
    `wired plan --detailed-exitcode` on the matching spec finds no change (exit 0)."""
    ports = free_low_ports(8)
    topology, spec = shipped_cell_on(tmp_path, ports)
    process = await asyncio.create_subprocess_exec(
        *COMMAND,
        str(topology),
        "--wire",
        "--interval",
        "60",
        stdout=asyncio.subprocess.PIPE,
        stderr=asyncio.subprocess.PIPE,
    )
    assert process.stdout is not None
    seen: list[str] = []
    try:
        async with asyncio.timeout(30):
            while not any(line.startswith("wired ") for line in seen):
                line = (await process.stdout.readline()).decode()
                assert line, f"wired sim ended: {seen}"
                seen.append(line.strip())
        assert [f"127.0.0.1:{port}" in " ".join(seen) for port in ports] == [True] * 8, seen
        assert "wired 8 of 8 wires; 2 of 2 providers list their consumer" in seen
        assert await plan_once(spec, detailed_exitcode=True) == 0
    finally:
        process.send_signal(signal.SIGINT)
        async with asyncio.timeout(20):
            await process.communicate()
    assert process.returncode == 0


async def test_wiring_as_specified_lists_the_turntables_consumers(tmp_path: Path) -> None:
    """The consumers' wires alone leave two calls to plan (the listings on turntable
    *_SERVER sides); with the providers' listings the cell matches the shipped spec."""
    async with start_cell(ports="ephemeral") as cell:
        mapping = {
            machine.port: int(cell.endpoint(machine.id).rstrip("/").rsplit(":", 1)[1])
            for machine in cell.topology.machines
            if machine.port is not None
        }
        spec = tmp_path / "spec.yaml"
        spec.write_text(moved(SHIPPED_SPEC.read_text(), mapping))
        assert all(result.ok for result in await apply_plan(cell))  # the consumers' wires
        assert await plan_once(spec, detailed_exitcode=True) == 2
        wires, listings = await wire_as_specified(cell)
        assert [r.ok for r in wires] == [True] * 8
        assert sorted(str(r.planned) for r in listings) == [
            "turntable1.EAST_SERVER -> turntable2.WEST_CLIENT",
            "turntable2.WEST_SERVER -> turntable1.EAST_CLIENT",
        ]
        assert all(r.ok for r in listings)
        assert await plan_once(spec, detailed_exitcode=True) == 0


async def test_a_busy_fixed_port_is_one_line_naming_it(tmp_path: Path) -> None:
    """A topology port someone else listens on: exit 1, one line naming it, no traceback."""
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        taken = busy.getsockname()[1]
        ports = free_low_ports(8)
        ports[0] = taken
        topology, _ = shipped_cell_on(tmp_path, ports)
        process = await asyncio.create_subprocess_exec(
            *COMMAND,
            str(topology),
            "--duration",
            "1",
            stdout=asyncio.subprocess.PIPE,
            stderr=asyncio.subprocess.PIPE,
        )
        async with asyncio.timeout(30):
            out, err = await process.communicate()
    lines = (out + err).decode().splitlines()
    assert process.returncode == 1
    assert len(lines) == 1, lines
    assert f"127.0.0.1:{taken}" in lines[0]
    assert "Traceback" not in lines[0]
