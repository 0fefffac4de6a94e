"""A slow, hung or silent machine holds back nothing but itself (``wired run`` as a process)."""

from __future__ import annotations

from collections.abc import AsyncIterator
from pathlib import Path

import pytest

from tests.e2e.harness import running_daemon, spec_text, wires_of
from wired.sim.blackhole import black_hole
from wired.sim.cell import SimulatedCell, start_cell

pytestmark = pytest.mark.timeout(180)


@pytest.fixture
async def cell() -> AsyncIterator[SimulatedCell]:
    async with start_cell() as running:
        yield running


def side_wired(cell: SimulatedCell, turntable: str, side: str) -> bool:
    return cell.side(turntable, side).wire is not None


def with_timeout(text: str, machine: str, endpoint: str, timeout: str) -> str:
    """The spec with ``machine``'s server given its own call and connect timeout."""
    old = f'  {machine}: {{endpoint: "{endpoint}"}}'
    assert old in text
    return text.replace(old, f'  {machine}: {{endpoint: "{endpoint}", timeout: {timeout}}}')


async def test_a_repair_is_made_while_a_neighbours_call_hangs(
    cell: SimulatedCell, tmp_path: Path
) -> None:
    """turntable1's SetWiring hangs (its timeout is a minute); a wire cleared on turntable2
    meanwhile is repaired while that call is still in flight, and turntable1's own wire is
    made once its machine answers again."""
    spec = tmp_path / "spec.yaml"
    text = spec_text(cell, wires_of(cell))
    text = with_timeout(text, "turntable1", cell.endpoint("turntable1"), "60s")
    spec.write_text(text)
    async with running_daemon(spec) as daemon:
        assert await cell.wait_until(
            lambda: (
                side_wired(cell, "turntable1", "NORTH") and side_wired(cell, "turntable2", "NORTH")
            ),
            within=30,
        )
        delay = cell.slow_wiring("turntable1", None)
        await cell.clear_wire("turntable1", "NORTH_CLIENT")
        await daemon.wait_for_event(
            "drift.detected", within=20, where=lambda e: e.get("server") == "turntable1"
        )
        await cell.wait_until(delay.entered.is_set, within=20)
        assert delay.entered.is_set(), "the daemon never called the hung machine"
        await cell.clear_wire("turntable2", "NORTH_CLIENT")
        assert await cell.wait_until(lambda: side_wired(cell, "turntable2", "NORTH"), within=20)
        # The hung call is still in flight: turntable1 has neither its wire nor a failure.
        assert not side_wired(cell, "turntable1", "NORTH")
        assert not [e for e in daemon.named("wire.failed") if e.get("server") == "turntable1"]
        cell.slow_wiring("turntable1", 0)
        assert await cell.wait_until(lambda: side_wired(cell, "turntable1", "NORTH"), within=30)


async def test_a_black_hole_in_the_spec_does_not_hold_back_the_cell(
    cell: SimulatedCell, tmp_path: Path
) -> None:
    """A ninth server that accepts TCP and never answers (its timeout is a minute) is
    listed in the spec: the cell is commissioned and a cleared wire repaired while the
    daemon's connection to the black hole still waits for an answer."""
    async with black_hole() as hole:
        spec = tmp_path / "spec.yaml"
        text = spec_text(cell, wires_of(cell))
        text = text.replace(
            "wires:", f'  stalled: {{endpoint: "{hole.url}", timeout: 60s}}\nwires:', 1
        )
        spec.write_text(text)
        async with running_daemon(spec) as daemon:
            assert await cell.wait_until(
                lambda: all(side_wired(cell, t, "NORTH") for t in ("turntable1", "turntable2")),
                within=30,
            )
            await cell.clear_wire("turntable2", "NORTH_CLIENT")
            assert await cell.wait_until(lambda: side_wired(cell, "turntable2", "NORTH"), within=20)
            assert hole.accepted >= 1
            assert hole.open >= 1
            status = await daemon.status()
            assert status["servers"]["stalled"]["up"] is False
