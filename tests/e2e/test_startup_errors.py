"""A start-up mistake (a port in use, a file that cannot be read) is one line and exit 1.

Each test runs the command as a process, as a person would, and checks: exit code 1, one
line in all of stdout and stderr, naming the port or file, and no traceback. Ports made
busy are ours: a socket bound on 127.0.0.1 (port 0 where the command takes a port).
"""

from __future__ import annotations

import asyncio
import contextlib
import signal
import socket
from collections.abc import Iterator
from pathlib import Path

from tests.e2e.harness import WIRED, free_port, running_daemon

SPEC = Path(__file__).resolve().parents[2] / "config" / "factory-in-a-box.yaml"
DEMO_PORTS = range(4840, 4848)


async def one_line_failure(*argv: str, within: float = 60) -> str:
    """Run ``wired ARGV``; assert exit 1 with a single line and no traceback; that line."""
    process = await asyncio.create_subprocess_exec(
        WIRED,
        *argv,
        stdin=asyncio.subprocess.DEVNULL,
        stdout=asyncio.subprocess.PIPE,
        stderr=asyncio.subprocess.PIPE,
    )
    async with asyncio.timeout(within):
        out, err = await process.communicate()
    text = (out + err).decode()
    assert process.returncode == 1, text
    assert "Traceback" not in text
    lines = [line for line in text.splitlines() if line.strip()]
    assert len(lines) == 1, lines
    return lines[0]


@contextlib.contextmanager
def listening(port: int = 0) -> Iterator[socket.socket]:
    """A socket of ours listening on 127.0.0.1:``port`` (0: one the OS picks)."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", port))
        sock.listen()
        yield sock


async def test_run_on_a_busy_port_names_the_port() -> None:
    """A second `wired run` on a port already taken says which port, and exits 1."""
    with listening() as busy:
        port = busy.getsockname()[1]
        line = await one_line_failure("run", str(SPEC), "--port", str(port))
    assert f"127.0.0.1:{port}" in line
    assert "in use" in line


async def test_run_on_a_missing_spec_names_the_file(tmp_path: Path) -> None:
    """`wired run` on a spec path that does not exist names it, and exits 1."""
    missing = tmp_path / "nowhere.yaml"
    line = await one_line_failure("run", str(missing), "--port", "0")
    assert str(missing) in line
    assert "No such file" in line


async def test_run_on_a_folder_as_spec_names_it(tmp_path: Path) -> None:
    """`wired run` on a path it cannot read as a file (a folder) names it, and exits 1."""
    line = await one_line_failure("run", str(tmp_path), "--port", "0")
    assert str(tmp_path) in line


async def test_sim_on_a_missing_topology_names_the_file(tmp_path: Path) -> None:
    """`wired sim` on a topology file that does not exist names it, and exits 1."""
    missing = tmp_path / "nowhere.yaml"
    line = await one_line_failure("sim", str(missing))
    assert str(missing) in line
    assert "cannot read" in line


async def test_demo_with_its_ports_busy_names_them() -> None:
    """`wired demo` while 4840-4847 are taken names a taken port in one line, and exits 1."""
    with contextlib.ExitStack() as held:
        for port in DEMO_PORTS:
            # A port we cannot bind is taken already (by someone else): busy all the same.
            with contextlib.suppress(OSError):
                held.enter_context(listening(port))
        line = await one_line_failure("demo")
    assert any(f"127.0.0.1:{port}" in line for port in DEMO_PORTS), line
    assert "in use" in line


async def test_a_stopped_daemon_says_so_last(tmp_path: Path) -> None:
    """After SIGTERM the daemon's last event is daemon.stopped (after daemon.stopping)."""
    spec = tmp_path / "spec.yaml"
    spec.write_text(  # a server nobody runs: refused at once, so the first pass is quick
        "apiVersion: wired/v1\nkind: WiringSpec\nmetadata: {name: stopping}\n"
        f'servers:\n  m1: {{endpoint: "opc.tcp://127.0.0.1:{free_port()}"}}\n'
        "wires: []\n"
    )
    async with running_daemon(spec) as daemon:
        daemon.process.send_signal(signal.SIGTERM)
        async with asyncio.timeout(20):
            assert await daemon.process.wait() == 0
        await daemon.wait_for_event("daemon.stopped", within=5)
    names = [event.get("event") for event in daemon.events]
    assert names[-1] == "daemon.stopped", names
    assert "daemon.stopping" in names
