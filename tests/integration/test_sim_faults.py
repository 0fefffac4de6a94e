"""Fault injection in the simulated cell: restarts, replaced machines, latency, hidden rewiring.

Faults that need production run on a cell of their own; the ones that only change what a
server exposes share one module-wide cell (each uses machines the others leave alone).
"""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections.abc import AsyncIterator, Callable

import pytest
import pytest_asyncio
from asyncua import Client, Node, ua

from wired.contract import Native
from wired.sim import Malformation, PlannedWire, SideCondition, SimulatedCell, Timing, start_cell
from wired.sim.protocol import Side
from wired.sim.stations import InputStation
from wired.sim.turntable import Turntable
from wired.sim.wiring import call_wiring

FAST = Timing(transfer=0.02, rotate=0.02, plot=0.1, feed=0.02, count=0.01, poll=0.02, retry=0.3)

#: The event loop of the module-wide cell: every test that uses it must run on it.
on_module_loop = pytest.mark.asyncio(loop_scope="module")


@pytest_asyncio.fixture(scope="module", loop_scope="module")
async def shared() -> AsyncIterator[SimulatedCell]:
    """One started, unwired default cell for the tests that only look at servers."""
    async with contextlib.AsyncExitStack() as stack:
        async with asyncio.timeout(15):
            cell = await stack.enter_async_context(start_cell(timing=FAST))
        yield cell


@pytest.fixture
async def producing() -> AsyncIterator[SimulatedCell]:
    """A default cell of its own, wired correctly and already producing."""
    async with contextlib.AsyncExitStack() as stack:
        async with asyncio.timeout(20):
            cell = await stack.enter_async_context(start_cell(timing=FAST))
            await cell.wire_correctly()
            assert await cell.wait_until(lambda: cell.counters().finished >= 1, within=10)
        yield cell


async def children(node: Node) -> dict[str, Node]:
    """A node's children by browse name."""
    return {
        d.BrowseName.Name: Node(node.session, d.NodeId)
        for d in await node.get_children_descriptions()
    }


async def wirings_of(client: Client, capability_node_id: str) -> list[dict[str, str]]:
    """The wires listed under a capability's Wirings folder, read with a plain client."""
    folder = (await children(client.get_node(capability_node_id)))[Native.WIRINGS]
    wires = []
    for wire in (await children(folder)).values():
        wires.append(
            {name: await prop.read_value() for name, prop in (await children(wire)).items()}
        )
    return wires


async def refuses_connections(url: str) -> bool:
    """Whether nothing answers OPC UA at ``url`` any more."""
    try:
        async with asyncio.timeout(2):
            async with Client(url, timeout=1):
                return False
    except (OSError, TimeoutError, ua.UaError):
        return True


async def test_stopped_machine_comes_back_on_the_same_endpoint(producing: SimulatedCell) -> None:
    """A stopped plotter refuses connections, its side reports it; restarted, it produces again."""
    cell = producing
    async with asyncio.timeout(25):
        url = cell.endpoint("plotter1")
        await cell.stop_machine("plotter1")
        assert await refuses_connections(url)
        side = cell.side("turntable1", "NORTH")
        assert await cell.wait_until(lambda: "unreachable" in side.detail, within=5)
        before = cell.counters().finished_per_plotter["plotter1"]
        await cell.start_machine("plotter1")
        assert cell.endpoint("plotter1") == url
        async with Client(url) as client:
            capability = client.get_node(cell.capability_node_id("plotter1"))
            assert await (await children(capability))[Native.ID].read_value() == "SyncServer"
        assert await cell.wait_until(
            lambda: cell.counters().finished_per_plotter["plotter1"] > before, within=10
        )


async def test_restarted_turntable_restores_its_wirings(producing: SimulatedCell) -> None:
    """A turntable restarted with its persisted wirings is wired again and production goes on."""
    cell = producing
    async with asyncio.timeout(20):
        await cell.restart_machine("turntable1")
        for side in ("NORTH", "EAST", "SOUTH", "WEST"):
            assert cell.side("turntable1", side).wire is not None
        before = cell.counters().finished
        assert await cell.wait_until(lambda: cell.counters().finished >= before + 3, within=10)


async def test_replaced_turntable_forgets_its_wirings(producing: SimulatedCell) -> None:
    """A turntable restarted without its wirings (a replaced machine) is unwired: input stops."""
    cell = producing
    async with asyncio.timeout(20):
        await cell.restart_machine("turntable1", forget_wirings=True)
        for side in ("NORTH", "EAST", "SOUTH", "WEST"):
            assert cell.side("turntable1", side).condition is SideCondition.UNWIRED
        async with Client(cell.endpoint("turntable1")) as client:
            assert (
                await wirings_of(client, cell.capability_node_id("turntable1", "WEST_CLIENT")) == []
            )
        started = cell.counters().started
        await asyncio.sleep(1.5)
        assert cell.counters().started == started


async def test_cell_shuts_down_quickly_and_completely(producing: SimulatedCell) -> None:
    """Closing a producing cell stops every server within seconds; none answers afterwards.

    The bound is loose (measured: well under 1 s; docs/simulator.md): it catches servers
    stopped one after another (about a second each), not a slow machine.
    """
    cell = producing
    urls = [cell.endpoint(machine_id) for machine_id in cell.machines]
    async with asyncio.timeout(10):
        began = time.monotonic()
        await cell.close()
        assert time.monotonic() - began < 4.0
        assert all(await asyncio.gather(*(refuses_connections(url) for url in urls)))


async def test_default_cell_is_up_and_browsable_within_seconds() -> None:
    """From start to every server answering a browse of its Objects folder takes seconds.

    Measured 1.0-1.6 s (the goal is 3 s; docs/simulator.md, ``make bench-sdk`` for one
    server). The test's bound is loose: without the address-space cache the eight servers
    take about 10 s, which it catches; a loaded CI machine it does not.
    """
    async with asyncio.timeout(20):
        began = time.monotonic()
        async with start_cell() as cell:

            async def browse(url: str) -> int:
                async with Client(url) as client:
                    return len(await client.nodes.objects.get_children())

            counts = await asyncio.gather(*(browse(cell.endpoint(m)) for m in cell.machines))
            assert time.monotonic() - began < 6.0
            assert all(count >= 2 for count in counts)  # Server plus the machine's own object


@on_module_loop
async def test_latency_delays_responses_on_the_same_endpoint(shared: SimulatedCell) -> None:
    """Added latency makes every answer of the machine slower; its URL stays the same."""
    async with asyncio.timeout(20):
        url = shared.endpoint("plotter2")
        # No keep-alive reads of the client's own: one in flight would be delayed as well,
        # and one answered later than its 1 s interval makes the client drop the session.
        async with Client(url, watchdog_intervall=60) as client:
            state = await children(client.get_node(shared.capability_node_id("plotter2")))
            shared.set_latency("plotter2", 1.0)
            try:
                began = time.monotonic()
                assert await state[Native.ID].read_value() == "SyncServer"
                assert time.monotonic() - began >= 1.0
            finally:
                shared.set_latency("plotter2", 0.0)
            began = time.monotonic()
            await state[Native.ID].read_value()
            assert time.monotonic() - began < 0.5
        assert shared.endpoint("plotter2") == url


@on_module_loop
async def test_wire_removed_behind_the_daemons_back_disappears(shared: SimulatedCell) -> None:
    """A wire cleared in-process is gone from the capability's Wirings and the side is unwired."""
    async with asyncio.timeout(10):
        await shared.set_wire(PlannedWire("turntable2", "NORTH_CLIENT", "plotter3", "SyncServer"))
        node_id = shared.capability_node_id("turntable2", "NORTH_CLIENT")
        async with Client(shared.endpoint("turntable2")) as client:
            assert len(await wirings_of(client, node_id)) == 1
            await shared.clear_wire("turntable2", "NORTH_CLIENT")
            assert await wirings_of(client, node_id) == []
        assert shared.side("turntable2", "NORTH").condition is SideCondition.UNWIRED


@on_module_loop
async def test_wire_altered_behind_the_daemons_back_names_the_new_remote(
    shared: SimulatedCell,
) -> None:
    """A wire replaced in-process shows the new remote in Wirings (what the daemon will find)."""
    async with asyncio.timeout(10):
        await shared.set_wire(PlannedWire("turntable2", "SOUTH_CLIENT", "plotter4", "SyncServer"))
        await shared.set_wire(PlannedWire("turntable2", "SOUTH_CLIENT", "plotter3", "SyncServer"))
        try:
            async with Client(shared.endpoint("turntable2")) as client:
                [wire] = await wirings_of(
                    client, shared.capability_node_id("turntable2", "SOUTH_CLIENT")
                )
        finally:  # the shared cell stays unwired for the next test
            await shared.clear_wire("turntable2", "SOUTH_CLIENT")
        assert wire[Native.REMOTE_ENDPOINT] == shared.endpoint("plotter3")
        assert wire[Native.REMOTE_NODE_ID] == shared.capability_node_id("plotter3")


@on_module_loop
async def test_capability_missing_its_id_is_exposed_and_refused(shared: SimulatedCell) -> None:
    """A broken capability without Id appears beside the plotter's; wiring to it is refused."""
    async with asyncio.timeout(10):
        broken = await shared.malform("plotter1", Malformation.MISSING_ID)
        async with Client(shared.endpoint("plotter1")) as client:
            folder = await client.get_node(shared.capability_node_id("plotter1")).get_parent()
            assert folder is not None
            found = (await children(folder)).values()
            assert broken in {node.nodeid.to_string() for node in found}
            assert Native.ID not in await children(client.get_node(broken))
        wiring = await shared.wiring("turntable1")
        async with Client(wiring.url) as client:
            status = await call_wiring(
                client,
                wiring.object_id,
                wiring.set_wiring_id,
                "NORTH_CLIENT",
                "BrokenSync",
                shared.endpoint("plotter1"),
                broken,
                "",
            )
        assert status == "BadTypeMismatch"


@on_module_loop
async def test_provided_of_the_wrong_data_type_is_exposed_and_refused(
    shared: SimulatedCell,
) -> None:
    """The output station's capability with a String Provided is read as such and refused."""
    async with asyncio.timeout(10):
        node_id = await shared.malform("output1", Malformation.PROVIDED_WRONG_TYPE, in_place=True)
        async with Client(shared.endpoint("output1")) as client:
            provided = (await children(client.get_node(node_id)))[Native.PROVIDED]
            assert await provided.read_value() == "true"
            assert await provided.read_data_type_as_variant_type() == ua.VariantType.String
        planned = PlannedWire("turntable2", "EAST_CLIENT", "output1", "SyncServer")
        wiring = await shared.wiring("turntable2")
        async with Client(wiring.url) as client:
            status = await call_wiring(
                client, wiring.object_id, wiring.set_wiring_id, *shared.wire_arguments(planned)
            )
        assert status == "BadTypeMismatch"


#: Slow transfers: a switch-off lands inside a handover's Start, not beside it.
SLOW_TRANSFER = FAST.model_copy(update={"transfer": 0.4})


async def switch_off_during(
    cell: SimulatedCell, executing: Callable[[], bool], machine: str
) -> None:
    """Wait until ``executing`` holds, then switch ``machine`` off at once and on again."""
    assert await cell.wait_until(executing, within=15, interval=0.005)
    await cell.stop_machine(machine)
    await asyncio.sleep(SLOW_TRANSFER.transfer * 2)  # the neighbour finishes its half
    await cell.start_machine(machine)


async def test_turntable_cut_off_mid_delivery_keeps_no_ghost_of_the_pallet() -> None:
    """A turntable cut off while its neighbour takes its pallet drops the record and goes on."""
    async with asyncio.timeout(40), start_cell(timing=SLOW_TRANSFER) as cell:
        await cell.wire_correctly()
        receiver = cell.machines["turntable2"]
        assert isinstance(receiver, Turntable)
        west = receiver.servers[Side.WEST]

        def delivering() -> bool:
            return west.active is not None and west.active.executing

        await switch_off_during(cell, delivering, "turntable1")
        assert await cell.wait_until(lambda: not cell.ghosts() and not cell.unaccounted(), within=5)
        before = cell.counters().finished
        assert await cell.wait_until(lambda: cell.counters().finished > before, within=15)


async def test_turntable_cut_off_mid_intake_takes_the_arrived_pallet_on_board() -> None:
    """A turntable switched off while the input station hands it a pallet records that pallet."""
    async with asyncio.timeout(40), start_cell(timing=SLOW_TRANSFER) as cell:
        await cell.wire_correctly()
        station = cell.machines["input1"]
        assert isinstance(station, InputStation)

        def handing_out() -> bool:
            active = station.handover.active
            return active is not None and active.executing

        await switch_off_during(cell, handing_out, "turntable1")
        assert await cell.wait_until(lambda: not cell.ghosts() and not cell.unaccounted(), within=5)
        before = cell.counters().finished
        assert await cell.wait_until(lambda: cell.counters().finished > before, within=15)
