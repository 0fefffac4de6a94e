"""The simulated cell produces only when wired right, wired with a plain OPC UA client.

Every test starts the default cell (eight asyncua servers on 127.0.0.1, ports 0) with
short timings and wires it through the turntables' SetWiring methods, as any client
would, never through wired's daemon.
"""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections.abc import AsyncIterator

import pytest
from asyncua import Client

from wired.sim import IncidentKind, PlannedWire, SideCondition, SimulatedCell, Timing, start_cell
from wired.sim.status import render
from wired.sim.wiring import call_wiring

FAST = Timing(transfer=0.02, rotate=0.02, plot=0.1, feed=0.02, count=0.01, poll=0.02, retry=0.3)


@pytest.fixture
async def cell() -> AsyncIterator[SimulatedCell]:
    """The default cell, started without wires."""
    async with contextlib.AsyncExitStack() as stack:
        async with asyncio.timeout(15):
            started = await stack.enter_async_context(start_cell(timing=FAST))
        yield started


async def set_wiring(cell: SimulatedCell, planned: PlannedWire) -> str:
    """SetWiring on the planned wire's turntable with a plain asyncua client; the status name."""
    wiring = await cell.wiring(planned.turntable)
    async with Client(wiring.url) as client:
        return await call_wiring(
            client, wiring.object_id, wiring.set_wiring_id, *cell.wire_arguments(planned)
        )


async def clear_wiring(cell: SimulatedCell, turntable: str, capability_id: str) -> str:
    """ClearWiring (all wires of one capability) with a plain asyncua client."""
    wiring = await cell.wiring(turntable)
    async with Client(wiring.url) as client:
        return await call_wiring(
            client, wiring.object_id, wiring.clear_wiring_id, capability_id, "", ""
        )


async def wire_all(cell: SimulatedCell) -> None:
    """Apply the correct plan wire by wire over OPC UA; every call must answer Good."""
    statuses = [await set_wiring(cell, planned) for planned in cell.plan()]
    assert statuses == ["Good"] * len(statuses)


async def settled_count(cell: SimulatedCell, plotter: str, *, quiet: float = 2.0) -> int:
    """``plotter``'s finished count once it has not changed for ``quiet`` seconds.

    Pallets already past the plotter when its path was cut may still reach the output.
    """
    count, since = finished(cell, plotter), time.monotonic()
    while time.monotonic() - since < quiet:
        await asyncio.sleep(0.1)
        if finished(cell, plotter) != count:
            count, since = finished(cell, plotter), time.monotonic()
    return count


def finished(cell: SimulatedCell, plotter: str) -> int:
    return cell.counters().finished_per_plotter[plotter]


async def test_unwired_cell_produces_nothing(cell: SimulatedCell) -> None:
    """Without wires no pallet leaves the input station and every side says it is unwired."""
    async with asyncio.timeout(10):
        await asyncio.sleep(2.0)
        counters = cell.counters()
        assert (counters.started, counters.in_flight, counters.finished) == (0, 0, 0)
        for turntable in ("turntable1", "turntable2"):
            for side in ("NORTH", "EAST", "SOUTH", "WEST"):
                assert cell.side(turntable, side).condition is SideCondition.UNWIRED


async def test_correct_wiring_over_opcua_makes_pallets_flow(cell: SimulatedCell) -> None:
    """SetWiring of the correct plan makes pallets go input -> plotters -> output, drawn."""
    async with asyncio.timeout(20):
        await wire_all(cell)
        assert await cell.wait_until(lambda: cell.counters().finished >= 4, within=10)
        first = cell.counters()
        assert first.rejected == 0
        assert await cell.wait_until(lambda: cell.counters().finished > first.finished, within=5)
        # No fault of the wiring (an UNREACHABLE from a call slowed by a loaded machine is not).
        for kind in (IncidentKind.CONFLICT, IncidentKind.WRONG_WIRE, IncidentKind.NO_ROUTE):
            assert cell.incidents(kind) == [], kind
        # Pallets really went through more than one plotter, on both turntables.
        assert await cell.wait_until(
            lambda: all(n > 0 for n in cell.counters().finished_per_plotter.values()), within=10
        )


async def test_clearing_one_plotters_wire_stops_only_its_path(cell: SimulatedCell) -> None:
    """ClearWiring on turntable1's NORTH side: plotter1 stops finishing, the others go on."""
    async with asyncio.timeout(40):
        await wire_all(cell)
        assert await cell.wait_until(lambda: finished(cell, "plotter1") >= 1, within=10)
        assert await clear_wiring(cell, "turntable1", "NORTH_CLIENT") == "Good"
        # The side sees its wire gone at its next step (at once, or after a handover).
        assert await cell.wait_until(
            lambda: cell.side("turntable1", "NORTH").condition is SideCondition.UNWIRED,
            within=5,
        )
        await settled_count(cell, "plotter1")
        before = cell.counters().finished_per_plotter
        others = sum(n for p, n in before.items() if p != "plotter1")
        assert await cell.wait_until(
            lambda: (
                sum(n for p, n in cell.counters().finished_per_plotter.items() if p != "plotter1")
                >= others + 4
            ),
            within=10,
        )
        assert finished(cell, "plotter1") == before["plotter1"]


async def test_two_sides_wired_to_one_plotter_is_a_reported_conflict(cell: SimulatedCell) -> None:
    """Wiring turntable2 NORTH to plotter1 too makes two consumers meet: a conflict is reported."""
    async with asyncio.timeout(20):
        await wire_all(cell)
        assert await cell.wait_until(lambda: cell.counters().finished >= 1, within=10)
        intruder = PlannedWire("turntable2", "NORTH_CLIENT", "plotter1", "SyncServer")
        assert await set_wiring(cell, intruder) == "Good"
        assert await cell.wait_until(lambda: cell.conflicts >= 1, within=10)
        [conflict] = cell.incidents(IncidentKind.CONFLICT)
        assert conflict.machine == "plotter1"
        # Idle, plotter1 refuses turntable2 (not its position); busy, it sees an intruder.
        assert conflict.subject == "turntable2/NORTH"
        assert "turntable1/NORTH is engaged" in conflict.message
        assert f"conflicts {cell.conflicts}" in render(cell.view())


async def test_wrong_wire_stops_that_path_until_rewired_correctly(cell: SimulatedCell) -> None:
    """turntable1 NORTH wired to the output station is refused there; rewiring it resumes."""
    async with asyncio.timeout(40):
        await wire_all(cell)
        assert await cell.wait_until(lambda: finished(cell, "plotter1") >= 1, within=10)
        wrong = PlannedWire("turntable1", "NORTH_CLIENT", "output1", "SyncServer")
        assert await set_wiring(cell, wrong) == "Good"  # type-compatible: the SDK accepts it
        assert await cell.wait_until(
            lambda: any(
                i.machine == "output1" and i.subject == "turntable1/NORTH"
                for i in cell.incidents(IncidentKind.WRONG_WIRE)
            ),
            within=10,
        )
        side = cell.side("turntable1", "NORTH")
        assert side.condition is SideCondition.FAULT
        assert "WRONG_POSITION" in side.detail
        stuck = await settled_count(cell, "plotter1")
        await asyncio.sleep(1.5)
        assert finished(cell, "plotter1") == stuck
        right = PlannedWire("turntable1", "NORTH_CLIENT", "plotter1", "SyncServer")
        assert await set_wiring(cell, right) == "Good"
        assert await cell.wait_until(lambda: finished(cell, "plotter1") > stuck, within=10)
