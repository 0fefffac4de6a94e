"""Switching a turntable off ends even when a side's step lost its cancellation."""

from __future__ import annotations

import asyncio
import contextlib

import pytest

from wired.sim.cell import start_cell


@pytest.mark.timeout(60)  # without the guard, the stuck side holds the cell's task group too
async def test_switch_off_ends_a_side_whose_step_swallowed_the_cancellation() -> None:
    """A step that swallows CancelledError (asyncio.wait_for on Python 3.11 can, inside
    asyncua's client) and then has nothing to do must not leave the side waiting forever."""
    async with start_cell() as cell:
        worker = cell.side("turntable1", "NORTH")
        entered = asyncio.Event()

        async def swallowing_step() -> float | None:
            entered.set()
            with contextlib.suppress(asyncio.CancelledError):  # lost, as wait_for's race does
                await asyncio.sleep(30)
            return None  # no wire: the loop would wait for the next wire change

        worker._step = swallowing_step  # type: ignore[method-assign]
        worker.wake()
        async with asyncio.timeout(5):
            await entered.wait()
        async with asyncio.timeout(10):
            await cell.stop_machine("turntable1")
        assert not cell.runners["turntable1"].running
