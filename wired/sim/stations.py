"""The input station (hands out pallets with paper) and the output station (counts them).

The input station speaks the prototype dialect: its root object is the functional unit,
with ``CAPABILITIES/CAPABILITY`` and the sync members (State, Initiate, Start) beside it.
The output station is native, with its ``Capabilities`` folder at its root object and the
members found by browse name among the actor's children (no ImplementedBy).
"""

from __future__ import annotations

import asyncio
import dataclasses
import itertools

from asyncua import Node, Server

from wired.actor import ActorHost
from wired.sim import nodes
from wired.sim.handover import Denied, Handover
from wired.sim.incidents import IncidentKind, IncidentLog
from wired.sim.machine import Machine
from wired.sim.physics import Physics
from wired.sim.protocol import (
    SYNC_SERVER_ID,
    HandoverState,
    Leg,
    Pallet,
    Reason,
    machine_of,
)
from wired.sim.routing import next_plotter
from wired.sim.topology import Kind, Timing
from wired.sim.transport import Transport


class InputStation(Machine):
    """Puts paper on a pallet, plans its route (round robin) and hands it out."""

    kind = Kind.INPUT_STATION
    namespace_uri = "urn:factory-in-a-box:input-station"

    def __init__(
        self,
        *,
        machine_id: str,
        timing: Timing,
        physics: Physics,
        incidents: IncidentLog,
        transport: Transport,
        order: list[str],
    ) -> None:
        super().__init__(machine_id=machine_id, timing=timing, physics=physics, incidents=incidents)
        self.transport = transport
        self.order = order
        """The round-robin order of plotters (the cell updates it when plotters come and go)."""
        self.next: Pallet | None = None
        self.last_plotter: str | None = None
        self.started = 0
        self.started_for = dict.fromkeys(order, 0)
        self._serial = itertools.count(1)
        self._empty = asyncio.Event()
        self._planned_at = 0.0
        self._nodes: dict[str, Node] = {}
        self.handover = self.handover_server(self)

    async def expose(self, server: Server, host: ActorHost, ns: int) -> None:
        unit = await nodes.add_object(server.nodes.objects, ns, "InputStation")
        await self.handover.expose(server, unit, ns, "InputStation")
        self._nodes["Started"] = await nodes.add_count(unit, ns, "InputStation/Started")
        self._nodes["NextPlotter"] = await nodes.add_text(unit, ns, "InputStation/NextPlotter")
        self.capabilities[SYNC_SERVER_ID] = await host.prototype_unit(
            unit, capability_id=SYNC_SERVER_ID, type_uri=self.sync_type, provided=True, wiring=False
        )
        await self._publish()

    async def run(self) -> None:
        async with asyncio.TaskGroup() as group:
            group.create_task(self.handover.run())
            group.create_task(self._feed())

    async def _feed(self) -> None:
        # Written so that a machine switched off mid-feed feeds again when switched on.
        while True:
            if self.next is None and not self.order:  # no plotter in the cell (for now)
                await asyncio.sleep(self.timing.retry)
                continue
            if self.next is None:
                await asyncio.sleep(self.timing.feed)
                plotter, route = self._plan(next_plotter(self.order, self.last_plotter))
                serial = next(self._serial)
                pallet = Pallet(f"{self.id}-{serial:05d}", plotter, route)
                self.physics.create(pallet.id, self.id)
                self.next, self.last_plotter = pallet, plotter
                self._planned_at = asyncio.get_running_loop().time()
                await self.handover.refresh()
                await self._publish()
            self._empty.clear()
            if self.next is not None:
                await self._empty.wait()

    def _plan(self, first: str) -> tuple[str, tuple[Leg, ...]]:
        """The first plotter from ``first`` on (round robin) with a wired way there and back.

        A plotter nobody wired gets no work; with no way to any plotter yet the pallet is
        planned for ``first`` and waits (the turntable routes it again when it takes it).
        """
        candidate = first
        for _ in self.order:
            route = self.transport.plan(self.id, candidate)
            if route is not None:
                return candidate, route
            candidate = next_plotter(self.order, candidate)
        return first, ()

    async def _publish(self) -> None:
        await nodes.write(self.server, self._nodes.get("Started"), self.started)
        plotter = self.next.plotter if self.next else ""
        await nodes.write(self.server, self._nodes.get("NextPlotter"), plotter)

    def pallets_on_record(self) -> set[str]:
        return {self.next.id} if self.next is not None else set()

    def status(self) -> str:
        upcoming = f"next for {self.next.plotter}" if self.next else "feeding"
        return f"{self.handover.state.value} {upcoming}, started {self.started}"

    # ------------------------------------------------------------------ Provider

    def idle_state(self) -> HandoverState:
        return HandoverState.IDLE_LOADED if self.next is not None else HandoverState.BUSY

    async def admit(self, pallet: Pallet, consumer: str) -> object:
        raise Denied(Reason.FULL, f"{self.id} only hands pallets out")

    async def offer(self, consumer: str) -> tuple[Pallet, object]:
        if self.next is None:
            raise Denied(Reason.EMPTY, f"{self.id} is putting paper on the next pallet")
        return self.next, None

    async def execute(self, handover: Handover) -> Pallet:
        await asyncio.sleep(self.timing.transfer)
        self.physics.move(handover.pallet.id, self.id, machine_of(handover.consumer))
        # The pallet is gone the moment it moves: a switch-off before ``finished`` must not
        # leave its record here to be offered again.
        self.started += 1
        plotter = handover.pallet.plotter
        self.started_for[plotter] = self.started_for.get(plotter, 0) + 1
        self.next = None
        self._empty.set()
        return handover.pallet

    async def release(self, handover: Handover) -> None:
        """The consumer could not take the pallet on its way.

        A way that stays blocked (unwired, faulty, a plotter that does not come back) must
        not stop the others, so a pallet refused for longer than ``retry`` seconds is
        planned for the next plotter; a way that is only busy for a moment keeps its turn.
        """
        now = asyncio.get_running_loop().time()
        if self.next is None or self.next.id != handover.pallet.id:
            return
        if now - self._planned_at < self.timing.retry or not self.order:
            return
        plotter, route = self._plan(next_plotter(self.order, self.next.plotter))
        self.next = dataclasses.replace(self.next, plotter=plotter, route=route)
        self.last_plotter, self._planned_at = plotter, now
        await self._publish()

    async def finished(self, handover: Handover) -> None:
        await self._publish()

    def keeps_consumer(self, handover: Handover) -> bool:
        return False


class OutputStation(Machine):
    """Takes finished pallets, removes the paper and counts it per plotter."""

    kind = Kind.OUTPUT_STATION
    namespace_uri = "urn:factory-in-a-box:output-station"

    def __init__(
        self, *, machine_id: str, timing: Timing, physics: Physics, incidents: IncidentLog
    ) -> None:
        super().__init__(machine_id=machine_id, timing=timing, physics=physics, incidents=incidents)
        self.finished_total = 0
        self.rejected = 0
        self.finished_for: dict[str, int] = {}
        self.pending: Pallet | None = None
        self._arrived = asyncio.Event()
        self._nodes: dict[str, Node] = {}
        self.handover = self.handover_server(self)

    async def expose(self, server: Server, host: ActorHost, ns: int) -> None:
        station = await nodes.add_object(server.nodes.objects, ns, "OutputStation")
        await self.handover.expose(server, station, ns, "OutputStation")
        self._nodes["Finished"] = await nodes.add_count(station, ns, "OutputStation/Finished")
        self._nodes["Rejected"] = await nodes.add_count(station, ns, "OutputStation/Rejected")
        actor = await host.actor(station)
        self.capabilities[SYNC_SERVER_ID] = await actor.provide(
            SYNC_SERVER_ID, self.sync_type, role="Default", max_wirings=1
        )
        await self._publish()

    async def run(self) -> None:
        async with asyncio.TaskGroup() as group:
            group.create_task(self.handover.run())
            group.create_task(self._count())

    async def _count(self) -> None:
        # Written so that a machine switched off mid-count counts again when switched on.
        while True:
            pallet = self.pending
            if pallet is None:
                self._arrived.clear()
                await self._arrived.wait()
                continue
            await asyncio.sleep(self.timing.count)
            self.physics.retire(pallet.id, self.id)
            if pallet.drawn:
                self.finished_total += 1
                self.finished_for[pallet.plotter] = self.finished_for.get(pallet.plotter, 0) + 1
            else:
                self.rejected += 1
                self.incidents.report(
                    IncidentKind.UNDRAWN, self.id, pallet.plotter, f"{pallet.id} came back blank"
                )
            self.pending = None
            await self.handover.refresh()
            await self._publish()

    async def _publish(self) -> None:
        await nodes.write(self.server, self._nodes.get("Finished"), self.finished_total)
        await nodes.write(self.server, self._nodes.get("Rejected"), self.rejected)

    def pallets_on_record(self) -> set[str]:
        return {self.pending.id} if self.pending is not None else set()

    def status(self) -> str:
        rejected = f", rejected {self.rejected}" if self.rejected else ""
        return f"{self.handover.state.value} finished {self.finished_total}{rejected}"

    # ------------------------------------------------------------------ Provider

    def idle_state(self) -> HandoverState:
        return HandoverState.BUSY if self.pending is not None else HandoverState.IDLE_EMPTY

    async def admit(self, pallet: Pallet, consumer: str) -> object:
        if self.pending is not None:
            raise Denied(Reason.BUSY, f"{self.id} is still emptying {self.pending.id}")
        return None

    async def offer(self, consumer: str) -> tuple[Pallet, object]:
        raise Denied(Reason.EMPTY, f"{self.id} only takes pallets")

    async def execute(self, handover: Handover) -> Pallet:
        await asyncio.sleep(self.timing.transfer)
        self.physics.move(handover.pallet.id, machine_of(handover.consumer), self.id)
        self.pending = handover.pallet
        return handover.pallet

    async def release(self, handover: Handover) -> None:
        return None

    async def finished(self, handover: Handover) -> None:
        self._arrived.set()

    def keeps_consumer(self, handover: Handover) -> bool:
        return False
