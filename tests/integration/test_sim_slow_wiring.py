"""Slow machines: a turntable whose Wiring calls answer late or hang, and a black-hole server."""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator

import pytest
from asyncua import Client

from wired.sim import SimulatedCell, Timing, start_cell
from wired.sim.blackhole import black_hole
from wired.sim.wiring import call_wiring

FAST = Timing(transfer=0.02, rotate=0.02, plot=0.1, feed=0.02, count=0.01, poll=0.02, retry=0.3)

#: Long enough that a Read taking as long would be a failure, short enough for a test.
DELAY = 1.0


@pytest.fixture
async def cell() -> AsyncIterator[SimulatedCell]:
    """A started, unwired default cell."""
    async with asyncio.timeout(15):
        async with start_cell(timing=FAST) as started:
            yield started


def set_first_wire(cell: SimulatedCell, client: Client, turntable: str) -> asyncio.Task[str]:
    """SetWiring of the turntable's first planned wire, in flight; its status when done."""
    planned = next(p for p in cell.plan() if p.turntable == turntable)

    async def wiring() -> str:
        endpoint = await cell.wiring(turntable)
        args = cell.wire_arguments(planned)
        return await call_wiring(client, endpoint.object_id, endpoint.set_wiring_id, *args)

    return asyncio.create_task(wiring())


async def read_wiring_name(cell: SimulatedCell, client: Client, turntable: str) -> float:
    """Read the browse name of the turntable's Wiring capability; seconds it took."""
    loop = asyncio.get_running_loop()
    started = loop.time()
    node = client.get_node(cell.capability_node_id(turntable, "Wiring"))
    assert (await node.read_browse_name()).Name == "Wiring"
    return loop.time() - started


async def test_a_slowed_turntable_answers_set_wiring_late_and_reads_at_once(
    cell: SimulatedCell,
) -> None:
    """slow_wiring delays the turntable's SetWiring by DELAY; a Read of it does not wait."""
    url = cell.endpoint("turntable1")
    async with Client(url) as caller, Client(url) as reader:
        delay = cell.slow_wiring("turntable1", DELAY)
        loop = asyncio.get_running_loop()
        started = loop.time()
        wiring = set_first_wire(cell, caller, "turntable1")
        await delay.entered.wait()
        assert await read_wiring_name(cell, reader, "turntable1") < DELAY / 4
        assert not wiring.done()
        assert await wiring == "Good"
        assert loop.time() - started >= DELAY


async def test_a_hung_turntable_answers_once_the_hang_is_lifted(cell: SimulatedCell) -> None:
    """slow_wiring(None) holds SetWiring, other turntables answer at once; 0 releases it."""
    async with (
        Client(cell.endpoint("turntable1")) as hung,
        Client(cell.endpoint("turntable2")) as other,
    ):
        delay = cell.slow_wiring("turntable1", None)
        wiring = set_first_wire(cell, hung, "turntable1")
        await delay.entered.wait()
        async with asyncio.timeout(DELAY):
            assert await set_first_wire(cell, other, "turntable2") == "Good"
        assert not wiring.done()
        assert cell.side("turntable1", "NORTH").wire is None
        cell.slow_wiring("turntable1", 0)
        async with asyncio.timeout(2):
            assert await wiring == "Good"


async def test_a_turntable_switched_off_with_a_hung_call_stops_and_stays_slow(
    cell: SimulatedCell,
) -> None:
    """Switching off a hung turntable ends the call; back on, its SetWiring still hangs."""
    client = Client(cell.endpoint("turntable1"), timeout=5)
    await client.connect()
    delay = cell.slow_wiring("turntable1", None)
    wiring = set_first_wire(cell, client, "turntable1")
    await delay.entered.wait()
    async with asyncio.timeout(DELAY):  # well before the client's own timeout
        await cell.stop_machine("turntable1")
        with pytest.raises(ConnectionError):  # the proxy closes first: the answer is lost
            await wiring
    assert delay.held == 0
    client.disconnect_socket()
    await cell.start_machine("turntable1")
    runner = cell.runners["turntable1"]
    assert runner.sdk is not None
    assert runner.sdk.wiring_delay is delay
    assert delay.seconds is None


async def test_a_client_of_the_black_hole_times_out() -> None:
    """The black hole accepts a client's connection and never answers: its Hello times out."""
    async with black_hole() as hole:
        client = Client(hole.url, timeout=0.3)
        async with asyncio.timeout(5):
            with pytest.raises(TimeoutError):
                await client.connect()
        await hole.connected.wait()
        assert hole.accepted == 1
        assert hole.received > 0  # the client's Hello, swallowed


async def test_the_black_hole_closes_every_connection_on_exit() -> None:
    """A connection still open when the black hole ends is closed: the peer reads EOF."""
    async with black_hole() as hole:
        reader, writer = await asyncio.open_connection(hole.host, hole.port)
        await hole.connected.wait()
        assert hole.open == 1
    assert hole.open == 0
    async with asyncio.timeout(2):
        assert await reader.read() == b""
    writer.close()
    await writer.wait_closed()
