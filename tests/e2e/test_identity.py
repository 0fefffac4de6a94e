"""Machines by identity: a server pinned by its ApplicationUri is never wired as another."""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator
from pathlib import Path

import pytest

from tests.e2e.harness import WIRED, running_daemon, spec_text, wires_of
from wired.sim.cell import SimulatedCell, start_cell

pytestmark = pytest.mark.timeout(120)


@pytest.fixture
async def cell() -> AsyncIterator[SimulatedCell]:
    async with start_cell() as running:
        yield running


def pinned_and_swapped(cell: SimulatedCell) -> str:
    """The lab cell's spec, every server pinned to its ApplicationUri, and the endpoints of
    plotter1 and plotter2 swapped (a copy-paste slip, or two machines that traded IPs)."""
    text = spec_text(cell, wires_of(cell))
    one, two = cell.endpoint("plotter1"), cell.endpoint("plotter2")
    for machine in cell.machines:
        endpoint = {"plotter1": two, "plotter2": one}.get(machine, cell.endpoint(machine))
        old = f'  {machine}: {{endpoint: "{cell.endpoint(machine)}"}}'
        assert old in text
        new = f'  {machine}: {{endpoint: "{endpoint}", applicationUri: "urn:wired:{machine}"}}'
        text = text.replace(old, new)
    return text


async def test_swapped_endpoints_are_refused_by_plan(cell: SimulatedCell, tmp_path: Path) -> None:
    """``wired plan`` on the swapped spec exits 1 and names the mismatch of both plotters."""
    spec = tmp_path / "spec.yaml"
    spec.write_text(pinned_and_swapped(cell))
    process = await asyncio.create_subprocess_exec(
        WIRED, "plan", str(spec), stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.PIPE
    )
    out, err = await process.communicate()
    text = out.decode() + err.decode()
    assert process.returncode == 1, text
    assert text.count("IdentityMismatch") >= 2, text
    assert "says it is urn:wired:plotter2; the spec expects urn:wired:plotter1" in text, text


async def test_the_daemon_wires_nothing_to_a_machine_that_is_not_the_one_named(
    cell: SimulatedCell, tmp_path: Path
) -> None:
    """With plotter1's and plotter2's endpoints swapped, the daemon reports both down with
    IdentityMismatch and wires nothing to them (turntable1's NORTH and SOUTH stay unwired),
    while the rest of the cell is wired as the spec says; Ready is False for that reason,
    naming both servers, and the metric marks both."""
    spec = tmp_path / "spec.yaml"
    spec.write_text(pinned_and_swapped(cell))
    async with running_daemon(spec) as daemon:
        assert await cell.wait_until(
            lambda: (
                cell.side("turntable2", "NORTH").wire is not None
                and cell.side("turntable2", "SOUTH").wire is not None
            ),
            within=30,
        )
        for plotter in ("plotter1", "plotter2"):
            down = await daemon.wait_for_event(
                "server.down", within=10, where=lambda e, p=plotter: e.get("server") == p
            )
            assert "IdentityMismatch" in str(down.get("reason")), down
        assert cell.side("turntable1", "NORTH").wire is None
        assert cell.side("turntable1", "SOUTH").wire is None
        touched = [
            e
            for e in daemon.named("wire.applied")
            if e.get("capability") in ("NORTH_CLIENT", "SOUTH_CLIENT")
            and e.get("server") == "turntable1"
        ]
        assert touched == []
        status = await daemon.status()
        assert status["servers"]["plotter1"]["up"] is False
        assert status["servers"]["plotter2"]["up"] is False
        ready = next(c for c in status["conditions"] if c["type"] == "Ready")
        assert (ready["status"], ready["reason"]) == ("False", "IdentityMismatch"), ready
        assert (
            "says it is urn:wired:plotter2; the spec expects urn:wired:plotter1"
            in (ready["message"])
        )
        assert (
            "says it is urn:wired:plotter1; the spec expects urn:wired:plotter2"
            in (ready["message"])
        )
        code, metrics = await daemon.get("/metrics")
        assert code == 200
        for name, bad in (("plotter1", 1), ("plotter2", 1), ("turntable1", 0)):
            assert f'wired_server_identity_mismatch{{server="{name}"}} {bad}.0' in metrics
