"""The daemon itself killed mid-plan, and many servers lost at once: no half-made wires, no herd."""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections.abc import AsyncIterator
from pathlib import Path

import pytest

from tests.e2e.harness import Daemon, running_daemon, wires_of
from tests.faults.support import (
    Listing,
    converged,
    exclusive_violations,
    expected_listing,
    opcua_listing,
    sdk_listing,
    spec_for,
    watching,
    when,
    wired_part,
)
from tests.waits import eventually
from wired.sim.cell import SimulatedCell, start_cell


@pytest.fixture
async def cell() -> AsyncIterator[SimulatedCell]:
    async with start_cell() as running:
        yield running


async def test_sigkill_in_the_middle_of_a_plan_leaves_no_duplicate_or_half_made_wire(
    cell: SimulatedCell, tmp_path: Path
) -> None:
    """SIGKILL after the first calls of the commissioning plan; a new daemon converges, and every
    capability lists exactly its correct wires, none twice, none half-made."""
    spec = tmp_path / "spec.yaml"
    spec.write_text(spec_for(cell, [], timeout="5s"))
    for turntable in ("turntable1", "turntable2"):
        cell.set_latency(turntable, 0.15)  # ten calls now take seconds
    async with watching(cell) as watch:
        async with running_daemon(spec) as first:
            spec.write_text(spec_for(cell, wires_of(cell), timeout="5s"))
            # Killed on what the cell shows, not on the daemon's log (which lags a call).
            assert await cell.wait_until(
                lambda: len(wired_part(sdk_listing(cell))) >= 1, within=20, interval=0.005
            )
            first.process.kill()
            await first.process.wait()
        # Calls sent before the kill may still take effect (several keys were at work):
        # count what is in place once the cell has stopped changing.
        settled = await _settled_listing(cell, quiet=2.0, within=20)
        in_place = len(settled)
        logged = len(first.named("wire.applied"))
        assert 1 <= in_place < 10, f"the kill did not land mid-plan ({in_place} wires made)"
        assert logged <= in_place  # a call is logged only once it took effect
        assert not converged(cell)
        for turntable in ("turntable1", "turntable2"):
            cell.set_latency(turntable, 0)
        async with running_daemon(spec) as second:
            assert await cell.wait_until(lambda: converged(cell), within=30)
            want = wired_part(expected_listing(cell))
            assert await _listing_becomes(cell, want, within=15)
            assert len(want) == 10
            made = [(e["server"], e["capability"]) for e in second.named("wire.applied")]
            # A call the first daemon sent may still land after the cell was still for a
            # while (a loaded machine): such a wire is in place, and is not made again.
            assert len(made) == len(set(made)), made  # none made twice
            assert not set(made) & set(settled), made  # nothing in place made again
            assert set(made) | set(settled) <= set(want)
    assert watch.violations == []
    assert exclusive_violations(cell) == []
    assert cell.conflicts == 0


async def _settled_listing(cell: SimulatedCell, *, quiet: float, within: float) -> Listing:
    """The cell's wired listing once it has not changed for ``quiet`` seconds (bounded)."""
    listing, since = wired_part(sdk_listing(cell)), time.monotonic()

    def unchanged_for_quiet() -> bool:
        nonlocal listing, since
        now = wired_part(sdk_listing(cell))
        if now != listing:
            listing, since = now, time.monotonic()
            return False
        return time.monotonic() - since >= quiet

    await eventually(unchanged_for_quiet, within=within, what="the cell still after the kill")
    return listing


async def _listing_becomes(cell: SimulatedCell, want: object, *, within: float) -> bool:
    async def listed() -> bool:
        return wired_part(await opcua_listing(cell)) == want

    with contextlib.suppress(AssertionError):
        return await eventually(listed, within=within, interval=0.5, what="the listing")
    return False


OUTAGE = 6.0
"""Seconds the six machines stay off."""
OTHERS = ("input1", "output1", "plotter1", "plotter2", "plotter3", "plotter4")


async def _outage(cell: SimulatedCell, daemon: Daemon) -> tuple[list[float], float]:
    """Stop the six non-turntable machines at once for ``OUTAGE`` seconds (and until the
    daemon saw each down), start them at once; return the times (seconds after the restart)
    of each one's server.up, and the seconds to converge."""
    assert await cell.wait_until(lambda: converged(cell), within=20)
    stopped = time.time()
    await asyncio.gather(*(cell.stop_machine(m) for m in OTHERS))

    def down() -> set[str]:
        return {
            str(e["server"])
            for e in daemon.named("server.down")
            if e["server"] in OTHERS and when(e) >= stopped
        }

    await eventually(
        lambda: down() == set(OTHERS),
        within=30,
        what="all six down in the daemon's view",
        seen=down,
    )
    # The outage's length is the fault under test, not a wait: over it the daemon's
    # reconnect attempts back off, and how they spread when all come back depends on it.
    await asyncio.sleep(max(0.0, OUTAGE - (time.time() - stopped)))
    restarted = time.time()
    await asyncio.gather(*(cell.start_machine(m) for m in OTHERS))
    began = time.monotonic()

    def back() -> list[dict[str, object]]:
        return [
            e for e in daemon.named("server.up") if e["server"] in OTHERS and when(e) >= restarted
        ]

    assert await cell.wait_until(lambda: len({e["server"] for e in back()}) == 6, within=40)
    assert await cell.wait_until(lambda: converged(cell), within=10)
    took = time.monotonic() - began
    assert took <= 50
    first: dict[str, float] = {}
    for event in back():
        first.setdefault(str(event["server"]), when(event) - restarted)
    return sorted(first.values()), took


async def test_many_servers_back_at_once_are_all_recovered(
    cell: SimulatedCell, tmp_path: Path
) -> None:
    """Six servers unreachable together and back together: each is up again in the daemon's
    view, and the cell is converged, within 40 s."""
    spec = tmp_path / "spec.yaml"
    spec.write_text(spec_for(cell, wires_of(cell)))
    async with watching(cell) as watch, running_daemon(spec) as daemon:
        ups, _ = await _outage(cell, daemon)
    assert len(ups) == 6
    assert all(0 <= up <= 40 for up in ups), ups
    assert watch.violations == []
    assert cell.conflicts == 0


async def test_many_servers_back_at_once_are_reconnected_spread_out(
    cell: SimulatedCell, tmp_path: Path
) -> None:
    """Six servers back at the same instant are reconnected at jittered times spread over at
    least 0.25 s, not in one burst."""
    spec = tmp_path / "spec.yaml"
    spec.write_text(spec_for(cell, wires_of(cell)))
    async with running_daemon(spec) as daemon:
        ups, _ = await _outage(cell, daemon)
    assert ups[-1] - ups[0] >= 0.25, f"server.up at {ups} s after the restart"
