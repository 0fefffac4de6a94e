"""Machines found by identity through a real OPC UA discovery server (node-opcua's LDS).

The lab cell registers with the LDS (``start_cell(discovery=...)``, what ``wired sim
--lds`` does); the spec names every machine by its applicationUri only, plus the LDS.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import AsyncIterator, Iterator
from pathlib import Path

import pytest
from asyncua import Server

from tests.discovery_server.process import needs_node, running_lds
from tests.e2e.harness import WIRED, running_daemon, spec_text, wires_of
from tests.waits import eventually
from wired.actor import endpoint_url
from wired.sim.cell import SimulatedCell, start_cell
from wired.sim.registration import Registration, register

pytestmark = [pytest.mark.timeout(180), needs_node]


@pytest.fixture(scope="module")
def lds(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """One LDS for the module (it takes seconds to start); each test's cell unregisters."""
    with running_lds(tmp_path_factory.mktemp("lds")) as url:
        yield url


@pytest.fixture
async def cell(lds: str) -> AsyncIterator[SimulatedCell]:
    async with start_cell(discovery=[lds]) as running:
        yield running


def by_identity(cell: SimulatedCell, lds: str, *, extra: str = "") -> str:
    """The lab cell's spec with every server named by its applicationUri only."""
    text = spec_text(cell, wires_of(cell))
    for machine in cell.machines:
        old = f'  {machine}: {{endpoint: "{cell.endpoint(machine)}"}}'
        assert old in text
        text = text.replace(old, f'  {machine}: {{applicationUri: "urn:wired:{machine}"}}')
    text = text.replace("servers:\n", f"servers:\n{extra}")
    return text + f'discovery: {{servers: ["{lds}"], interval: 2s, timeout: 2s}}\n'


async def test_plan_finds_every_machine_through_the_lds(
    cell: SimulatedCell, lds: str, tmp_path: Path
) -> None:
    """``wired plan`` on a spec without endpoints places every machine through the LDS: a
    wired cell plans no change (exit 0)."""
    await cell.wire_correctly()
    spec = tmp_path / "spec.yaml"
    spec.write_text(by_identity(cell, lds))
    process = await asyncio.create_subprocess_exec(
        WIRED, "plan", str(spec), stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.PIPE
    )
    out, err = await process.communicate()
    text = out.decode() + err.decode()
    assert process.returncode == 0, text
    assert "0 unreachable" in text, text


async def test_the_daemon_follows_a_machine_to_its_new_port(
    cell: SimulatedCell, lds: str, tmp_path: Path
) -> None:
    """The daemon wires the cell found through the LDS; plotter1 comes back on another port,
    re-registered: the daemon says where it is now and rewires turntable1's NORTH side
    to the new endpoint, without an edit of the spec."""
    spec = tmp_path / "spec.yaml"
    spec.write_text(by_identity(cell, lds))
    async with running_daemon(spec) as daemon:
        await daemon.ready(within=60)
        north = cell.side("turntable1", "NORTH")
        assert north.wire is not None
        old = cell.endpoint("plotter1")
        assert north.wire.wire.remote_endpoint.rstrip("/") == old
        new = await cell.move_machine("plotter1")
        assert new != old
        moved = await daemon.wait_for_event(
            "server.located",
            within=30,
            where=lambda e: e.get("server") == "plotter1" and e.get("endpoint") == new,
        )
        assert moved["application_uri"] == "urn:wired:plotter1"
        assert await cell.wait_until(
            lambda: north.wire is not None and north.wire.wire.remote_endpoint.rstrip("/") == new,
            within=30,
        ), north.wire
        await daemon.ready(within=30)
        status = await daemon.status()
        assert status["servers"]["plotter1"]["endpoint"] == new


async def test_a_machine_the_lds_does_not_know_is_down_with_that_cause(
    cell: SimulatedCell, lds: str, tmp_path: Path
) -> None:
    """A server of the spec that no discovery server lists is down with NotRegistered
    naming the LDS; nothing connects to it, and the rest of the cell is wired."""
    spec = tmp_path / "spec.yaml"
    ghost = '  ghost: {applicationUri: "urn:wired:ghost"}\n'
    spec.write_text(by_identity(cell, lds, extra=ghost))
    async with running_daemon(spec) as daemon:
        await daemon.wait_for_event("server.unlocated", within=30)
        assert await cell.wait_until(
            lambda: cell.side("turntable2", "SOUTH").wire is not None, within=60
        )

        async def ghost_down() -> bool:
            server = (await daemon.status())["servers"].get("ghost", {})
            return server.get("up") is False and "NotRegistered" in str(server.get("error"))

        await eventually(ghost_down, within=30, what="ghost down with its cause")
        [unlocated] = [e for e in daemon.named("server.unlocated") if e["server"] == "ghost"]
        assert lds in unlocated["cause"], unlocated


async def test_the_lds_naming_a_stranger_wires_nothing_to_it(
    cell: SimulatedCell, lds: str, tmp_path: Path
) -> None:
    """The LDS lists plotter1's applicationUri at a server that says it is another: that
    server is not used (IdentityMismatch) and turntable1's NORTH side is not wired to it."""
    stranger = Server()
    await stranger.init()
    stranger.set_endpoint("opc.tcp://127.0.0.1:0/")
    await stranger.set_application_uri("urn:example:stranger")
    await stranger.start()
    try:
        at = endpoint_url(stranger, "127.0.0.1")
        impostor = Registration("urn:wired:plotter1", "plotter1", at)
        # the real plotter1 stops (and unregisters); its URI is then listed at the stranger
        await cell.stop_machine("plotter1")
        await register(lds, impostor)
        spec = tmp_path / "spec.yaml"
        spec.write_text(by_identity(cell, lds))
        async with running_daemon(spec) as daemon:
            down = await daemon.wait_for_event(
                "server.down", within=30, where=lambda e: e.get("server") == "plotter1"
            )
            assert "IdentityMismatch" in str(down.get("reason")), down
            assert "urn:example:stranger" in str(down.get("reason")), down
            assert await cell.wait_until(
                lambda: cell.side("turntable2", "NORTH").wire is not None, within=60
            )
            assert cell.side("turntable1", "NORTH").wire is None
    finally:
        await register(lds, impostor, online=False)
        await stranger.stop()


async def test_a_discovery_server_that_goes_down_unwires_nothing(tmp_path: Path) -> None:
    """The LDS stops after the daemon placed every machine: the machines stay where they
    were found, a wire cleared behind the daemon's back is still repaired, and the daemon
    says the LDS is unavailable (an event and wired_discovery_server_up 0)."""
    with contextlib.ExitStack() as stack:
        own = stack.enter_context(running_lds(tmp_path / "lds"))
        async with start_cell(discovery=[own]) as cell:
            spec = tmp_path / "spec.yaml"
            spec.write_text(by_identity(cell, own))
            async with running_daemon(spec) as daemon:
                await daemon.ready(within=60)
                stack.close()
                await daemon.wait_for_event(
                    "discovery.unavailable", within=30, where=lambda e: e.get("url") == own
                )
                code, metrics = await daemon.get("/metrics")
                assert code == 200
                assert f'wired_discovery_server_up{{url="{own}"}} 0.0' in metrics
                await cell.clear_wire("turntable1", "NORTH_CLIENT")
                assert await cell.wait_until(
                    lambda: cell.side("turntable1", "NORTH").wire is not None, within=30
                )
                await daemon.ready(within=30)
                assert daemon.named("server.unlocated") == []
