"""Actor servers that die, forget, crawl or flap under a running daemon: safe, calm, converged.

Every test runs ``wired run`` as a process against the simulated cell on loopback, with a
per-server timeout of 1 s and a resync of 5 s in the spec. Throughout, a watch samples the
actors every 20 ms: no exclusive provider (every plotter, input and output station has
MaxWirings=1) is ever the wire target of two turntable sides. After each fault the cell
converges within ``CONVERGE_WITHIN`` seconds of the fault's end, the listings over OPC UA
are exactly the correct wiring, and no server received more than ``CALL_BOUND`` wiring
calls in any 60 s window.
"""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections.abc import AsyncIterator
from pathlib import Path

import pytest

from tests.e2e.harness import Daemon, running_daemon, wires_of
from tests.faults.support import (
    CALL_BOUND,
    busiest_minute,
    calls,
    converged,
    exclusive_violations,
    expected_listing,
    opcua_listing,
    spec_for,
    watching,
    when,
    wired_part,
)
from tests.waits import eventually
from wired.sim.cell import SimulatedCell, start_cell

CONVERGE_WITHIN = 60.0
"""Seconds from the end of a fault to a converged cell: the pool's reconnect backoff (at most
30 s) plus one resync (5 s), and a margin as large again for a loaded machine."""


@pytest.fixture
async def cell() -> AsyncIterator[SimulatedCell]:
    async with start_cell() as running:
        yield running


def failed_calls(daemon: Daemon, ref: str) -> list[dict[str, object]]:
    """The daemon's failed wiring calls on ``ref`` (``server/capability``), in order."""
    server, capability = ref.split("/")
    return [
        e
        for e in daemon.named("wire.failed")
        if e["server"] == server and e["capability"] == capability
    ]


async def settled(cell: SimulatedCell, daemon: Daemon, *, ended: float) -> float:
    """Wait for convergence after a fault ended at ``ended``; check it and return the seconds."""
    assert await cell.wait_until(lambda: converged(cell), within=CONVERGE_WITHIN), (
        f"not converged within {CONVERGE_WITHIN} s: {[e['event'] for e in daemon.events][-20:]}"
    )
    took = time.monotonic() - ended
    # The daemon also finishes the provider-side listings (the turntables' neighbour link).
    want = wired_part(expected_listing(cell))

    async def listed_as_wanted() -> bool:
        return wired_part(await opcua_listing(cell)) == want

    with contextlib.suppress(AssertionError):  # the assertion below names what differs
        await eventually(listed_as_wanted, within=15, interval=0.5, what="the listings")
    got = wired_part(await opcua_listing(cell))
    extra = {k: v for k, v in got.items() if want.get(k) != v}
    missing = {k: v for k, v in want.items() if got.get(k) != v}
    recent = [(e["event"], e.get("server"), e.get("status")) for e in daemon.events][-25:]
    assert got == want, f"listed, unwanted: {extra}; wanted, unlisted: {missing}; {recent}"
    assert exclusive_violations(cell) == []
    busiest = busiest_minute(calls(daemon))
    assert max(busiest.values(), default=0) <= CALL_BOUND, busiest
    assert took <= CONVERGE_WITHIN
    return took


@pytest.mark.parametrize("forget", [False, True], ids=["persisted", "forgotten"])
async def test_turntable_dying_while_the_daemon_applies_is_rewired(
    cell: SimulatedCell, tmp_path: Path, forget: bool
) -> None:
    """A turntable stopped between two SetWiring calls of a pass, restarted with or without its
    stored wirings, ends correctly wired, never with two consumers on a plotter."""
    spec = tmp_path / "spec.yaml"
    spec.write_text(spec_for(cell, [], timeout="5s"))
    cell.set_latency("turntable1", 0.15)  # stretch the pass: six calls on turntable1
    async with watching(cell) as watch, running_daemon(spec) as daemon:
        spec.write_text(spec_for(cell, wires_of(cell), timeout="5s"))
        await daemon.wait_for_event(
            "wire.applied", within=20, where=lambda e: e["server"] == "turntable1"
        )
        stopped = time.time()
        await cell.stop_machine("turntable1", forget_wirings=forget)
        assert not converged(cell)
        # The fault lasts until the daemon has seen it: turntable1 down in its view.
        await daemon.wait_for_event(
            "server.down",
            within=20,
            where=lambda e: e["server"] == "turntable1" and when(e) >= stopped,
        )
        cell.set_latency("turntable1", 0)
        await cell.start_machine("turntable1")
        await settled(cell, daemon, ended=time.monotonic())
    assert watch.violations == []
    assert cell.conflicts == 0


async def test_plotter_stopped_during_the_turntables_check_is_wired_once_back(
    cell: SimulatedCell, tmp_path: Path
) -> None:
    """A plotter that dies while the turntable checks it for SetWiring fails that call only;
    once it is back the side is wired to it, and nothing else was ever given to two sides."""
    spec = tmp_path / "spec.yaml"
    spec.write_text(spec_for(cell, wires_of(cell, omit=["turntable1/NORTH_CLIENT"]), timeout="5s"))
    async with watching(cell) as watch, running_daemon(spec) as daemon:
        assert await cell.wait_until(
            lambda: len(calls(daemon)) >= 9, within=20
        )  # the other wires, so the next call is the one to plotter1
        cell.set_latency("plotter1", 0.4)  # the turntable's check of plotter1 takes seconds
        arrived = cell.slow_wiring("turntable1", None)  # its next Wiring call is held
        arrived.entered.clear()
        spec.write_text(spec_for(cell, wires_of(cell), timeout="5s"))
        await daemon.wait_for_event(
            "drift.detected", within=10, where=lambda e: e["capability"] == "NORTH_CLIENT"
        )
        # The SetWiring has arrived at turntable1; let it go on to its check of plotter1
        # (seconds of round trips at 0.4 s each) and stop plotter1 while it connects.
        await asyncio.wait_for(arrived.entered.wait(), timeout=10)
        cell.slow_wiring("turntable1", 0)
        await cell.stop_machine("plotter1")
        # That call, and only it, fails: the other wires stay as they were.
        await eventually(
            lambda: failed_calls(daemon, "turntable1/NORTH_CLIENT"),
            within=15,
            what="the SetWiring of turntable1/NORTH_CLIENT failed",
            seen=lambda: daemon.named("wire.failed"),
        )
        assert {(e["server"], e["capability"]) for e in daemon.named("wire.failed")} == {
            ("turntable1", "NORTH_CLIENT")
        }
        cell.set_latency("plotter1", 0)
        await cell.start_machine("plotter1")
        await settled(cell, daemon, ended=time.monotonic())
    assert watch.violations == []
    assert cell.conflicts == 0


async def test_server_slower_than_the_call_timeout_is_not_hammered(
    cell: SimulatedCell, tmp_path: Path
) -> None:
    """A plotter answering 1.5 s late (timeout 1 s) costs its wire only: the rest of the cell is
    wired, the turntable gets no call for it while the plotter counts as down (over two
    resyncs), and the wire is made once the plotter is quick."""
    cell.set_latency("plotter2", 1.5)
    spec = tmp_path / "spec.yaml"
    spec.write_text(spec_for(cell, wires_of(cell)))
    async with watching(cell) as watch, running_daemon(spec) as daemon:
        others = [p for p in cell.plan() if p.remote_machine != "plotter2"]
        assert await cell.wait_until(
            lambda: all(
                cell.side(p.turntable, p.local_capability_id.split("_")[0]).wire is not None
                for p in others
            ),
            within=20,
        )
        # plotter2 is down in the daemon's view (it answers later than the timeout): its
        # wire is not called at all, over two resyncs that queue turntable1's keys again.
        await daemon.wait_for_event(
            "server.down", within=10, where=lambda e: e["server"] == "plotter2"
        )
        began, before = time.time(), await daemon.resyncs()

        async def two_resyncs() -> bool:
            return await daemon.resyncs() >= before + 2

        await eventually(two_resyncs, within=30, interval=0.2, what="two resyncs")
        # No call for plotter2's wire; turntable1's other capabilities may still be finished
        # meanwhile (a provider's listing of its consumer comes last).
        its = {
            (p.turntable, p.local_capability_id)
            for p in cell.plan()
            if p.remote_machine == "plotter2"
        }
        late = [c for c in calls(daemon, since=began) if (c["server"], c["capability"]) in its]
        assert late == []
        assert [e for e in daemon.named("server.up") if e["server"] == "plotter2"] == []
        cell.set_latency("plotter2", 0)
        await settled(cell, daemon, ended=time.monotonic())
    assert watch.violations == []
    assert cell.conflicts == 0


async def test_flapping_servers_for_30_seconds_do_not_make_the_daemon_thrash(
    cell: SimulatedCell, tmp_path: Path
) -> None:
    """A plotter and a turntable going down and up every second for 30 s: the call bound holds,
    no plotter ever has two consumers, and the cell converges after the flapping stops."""
    spec = tmp_path / "spec.yaml"
    spec.write_text(spec_for(cell, wires_of(cell)))
    async with watching(cell) as watch, running_daemon(spec) as daemon:
        assert await cell.wait_until(lambda: converged(cell), within=20)
        # Commissioning ends with the providers' listings (the turntables' neighbour link),
        # after the consumers' wires: the count of calls starts once the daemon says Ready.
        await daemon.ready(within=20)
        began = time.time()

        async def flap(machine: str, offset: float) -> None:
            # These sleeps are the fault under test (down 1 s, up 1 s, for 30 s), not a wait.
            await asyncio.sleep(offset)
            stop_at = time.monotonic() + 30
            while time.monotonic() < stop_at:
                await cell.stop_machine(machine)
                await asyncio.sleep(1)
                await cell.start_machine(machine)
                await asyncio.sleep(1)

        async with asyncio.timeout(45):
            await asyncio.gather(flap("plotter3", 0), flap("turntable2", 0.5))
        await settled(cell, daemon, ended=time.monotonic())
        during = calls(daemon, since=began)
        busiest = busiest_minute(during)
        assert max(busiest.values(), default=0) <= CALL_BOUND, busiest
        # turntable1 never went down and its wires stayed right: nothing of it is touched
        # (it once lost its listing of turntable2 on every one of turntable2's reboots).
        assert [c for c in during if c["server"] == "turntable1"] == []
    assert watch.violations == []
    assert cell.conflicts == 0
