"""A live cell: machines added, removed, replaced, moved and re-varianted while it produces.

Wires are set in-process (``SimulatedCell.set_wire``), as a daemon would over OPC UA; routing
follows them (``wired.sim.transport``).
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import AsyncIterator

import pytest

from tests.waits import eventually
from wired.sim import IncidentKind, PlannedWire, SimulatedCell, Timing, start_cell

FAST = Timing(transfer=0.02, rotate=0.02, plot=0.1, feed=0.02, count=0.01, poll=0.02, retry=0.3)


@pytest.fixture
async def cell() -> AsyncIterator[SimulatedCell]:
    """The default cell, wired correctly, producing."""
    async with contextlib.AsyncExitStack() as stack:
        async with asyncio.timeout(15):
            started = await stack.enter_async_context(start_cell(timing=FAST))
        await started.wire_correctly()
        assert await started.wait_until(lambda: started.counters().finished >= 4, within=15)
        yield started


async def healthy(cell: SimulatedCell) -> None:
    """No pallet lost, no ghost, no conflict. A pallet in a handover's last moment (moved,
    its consumer not yet answered) is unaccounted for an instant: waited for, 2 s at most;
    one truly lost stays so."""
    settled = await cell.wait_until(
        lambda: cell.unaccounted() == {} and cell.ghosts() == {}, within=2.0, interval=0.01
    )
    assert settled, (cell.unaccounted(), cell.ghosts())
    assert cell.conflicts == 0


def finished(cell: SimulatedCell, plotter: str) -> int:
    """Pallets finished through ``plotter``."""
    return cell.counters().finished_per_plotter.get(plotter, 0)


async def test_an_unwired_side_gets_no_work_and_a_rewire_brings_it_back(
    cell: SimulatedCell,
) -> None:
    """Routing follows the wiring: plotter2 unwired gets nothing, the others go on."""
    await cell.clear_wire("turntable1", "SOUTH_CLIENT")
    unwired = finished(cell, "plotter2")
    # A pallet on plotter2 or already reserved for it still finishes there; after it, the
    # cell finishes four pallets in a row and plotter2 none of them.
    last = {"plotter2": unwired, "total": cell.counters().finished}

    def four_finished_without_plotter2() -> bool:
        now, total = finished(cell, "plotter2"), cell.counters().finished
        if now != last["plotter2"]:
            last.update(plotter2=now, total=total)
        return total > last["total"] + 3

    await eventually(
        four_finished_without_plotter2,
        within=15,
        interval=0.01,
        what="four pallets finished in a row, none by the unwired plotter2",
        seen=cell.counters,
    )
    before = finished(cell, "plotter2")
    assert before - unwired <= 2  # only what it held or had reserved when it was unwired
    assert cell.incidents(IncidentKind.NO_ROUTE) == []
    await cell.set_wire(PlannedWire("turntable1", "SOUTH_CLIENT", "plotter2", "SyncServer"))
    assert await cell.wait_until(lambda: finished(cell, "plotter2") > before, within=10)
    await healthy(cell)


async def test_a_replaced_plotter_works_once_wired_and_its_pallet_is_accounted(
    cell: SimulatedCell,
) -> None:
    """plotter2 replaced by plotter5 (new endpoint): scrapped pallets are named, none lost."""
    old_endpoint = cell.endpoint("plotter2")
    found = await cell.replace("plotter2", "plotter5")
    assert found.added == ("plotter5",)
    assert found.removed == ("plotter2",)
    assert cell.endpoint("plotter5") != old_endpoint
    assert all(s.machine == "plotter2" for s in cell.scrapped)
    await cell.set_wire(PlannedWire("turntable1", "SOUTH_CLIENT", "plotter5", "SyncServer"))
    assert await cell.wait_until(lambda: finished(cell, "plotter5") >= 2, within=15)
    await healthy(cell)


async def test_a_new_turntable_with_two_plotters_where_a_plotter_stood(cell: SimulatedCell) -> None:
    """plotter2 out, turntable3 at turntable1/SOUTH with plotter5 and plotter6: both produce."""
    await cell.clear_wire("turntable1", "SOUTH_CLIENT")
    await cell.remove("plotter2")
    await cell.add("turntable3", "turntable", sides={"NORTH": "turntable1/SOUTH"})
    await cell.add("plotter5", "plotter", at="turntable3/WEST")
    await cell.add("plotter6", "plotter", at="turntable3/EAST")
    for planned in cell.plan():
        if planned.turntable in ("turntable1", "turntable3"):
            await cell.set_wire(planned)
    assert await cell.wait_until(
        lambda: finished(cell, "plotter5") >= 2 and finished(cell, "plotter6") >= 2, within=20
    )
    await healthy(cell)


async def test_a_moved_plotter_keeps_its_pallet_and_works_where_it_now_stands() -> None:
    """plotter2 carried to turntable2/SOUTH (freed): wired there, it produces again."""
    async with start_cell(timing=FAST) as cell:
        await cell.remove("plotter4")
        await cell.wire_correctly()
        assert await cell.wait_until(lambda: finished(cell, "plotter2") >= 2, within=15)
        await cell.move("plotter2", "turntable2/SOUTH")
        assert cell.physics.facing("turntable1/SOUTH") is None
        await cell.clear_wire("turntable1", "SOUTH_CLIENT")
        await cell.set_wire(PlannedWire("turntable2", "SOUTH_CLIENT", "plotter2", "SyncServer"))
        before = finished(cell, "plotter2")
        assert await cell.wait_until(lambda: finished(cell, "plotter2") >= before + 2, within=15)
        assert cell.scrapped == []
        await healthy(cell)


async def test_a_plotter_of_a_newer_variant_is_used_by_declaration(cell: SimulatedCell) -> None:
    """plotter3 becomes pallet-sync:2, which declares itself compatible: rewired, it produces."""
    await cell.change_variant("plotter3", "pallet-sync:2")
    assert cell.machines["plotter3"].sync_type.endswith("pallet-sync:2")
    before = finished(cell, "plotter3")
    await cell.set_wire(PlannedWire("turntable2", "NORTH_CLIENT", "plotter3", "SyncServer"))
    assert await cell.wait_until(lambda: finished(cell, "plotter3") > before, within=15)
    await healthy(cell)
