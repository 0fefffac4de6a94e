"""The plotter: takes a pallet, draws on its paper, and gives it back.

Its sync capability sits deep in its node set, under ``Plotter/Transport/Handover`` (the
actor), and lists its members through ImplementedBy. It is exclusive (MaxWirings = 1) and
has no Wiring endpoint: it is wired only from the turntables' side. The turntable side that
loaded a pallet stays engaged until it has unloaded it again; any other consumer meanwhile
is a conflict.
"""

from __future__ import annotations

import asyncio
import dataclasses

from asyncua import Node, Server

from wired.actor import ActorHost
from wired.sim import nodes
from wired.sim.handover import Denied, Handover
from wired.sim.incidents import IncidentLog
from wired.sim.machine import Machine
from wired.sim.physics import Physics
from wired.sim.protocol import (
    SYNC_SERVER_ID,
    Direction,
    HandoverState,
    Pallet,
    Reason,
    machine_of,
)
from wired.sim.topology import Kind, Timing


class Plotter(Machine):
    """Draws on one pallet at a time."""

    kind = Kind.PLOTTER
    namespace_uri = "urn:factory-in-a-box:plotter"

    def __init__(
        self, *, machine_id: str, timing: Timing, physics: Physics, incidents: IncidentLog
    ) -> None:
        super().__init__(machine_id=machine_id, timing=timing, physics=physics, incidents=incidents)
        self.pallet: Pallet | None = None
        self.drawing = False
        self.drawn = 0
        self._loaded = asyncio.Event()
        self._nodes: dict[str, Node] = {}
        self.handover = self.handover_server(self)

    async def expose(self, server: Server, host: ActorHost, ns: int) -> None:
        device = await nodes.add_object(server.nodes.objects, ns, "Plotter")
        drawing = await nodes.add_object(device, ns, "Plotter/Drawing")
        self._nodes["Job"] = await nodes.add_text(drawing, ns, "Plotter/Drawing/Job")
        self._nodes["Drawn"] = await nodes.add_count(drawing, ns, "Plotter/Drawing/Drawn")
        transport = await nodes.add_object(device, ns, "Plotter/Transport")
        handover = await nodes.add_object(transport, ns, "Plotter/Transport/Handover")
        members = await self.handover.expose(server, handover, ns, "Plotter/Transport/Handover")
        actor = await host.actor(handover)
        self.capabilities[SYNC_SERVER_ID] = await actor.provide(
            SYNC_SERVER_ID, self.sync_type, role="Default", implemented_by=members, max_wirings=1
        )
        await self._publish()

    async def run(self) -> None:
        async with asyncio.TaskGroup() as group:
            group.create_task(self.handover.run())
            group.create_task(self._draw())

    async def _draw(self) -> None:
        # Written so that a plotter switched off mid-drawing draws again when switched on.
        while True:
            pallet = self.pallet
            if pallet is None or pallet.drawn:
                self._loaded.clear()
                await self._loaded.wait()
                continue
            self.drawing = True
            await self._publish()
            try:
                await asyncio.sleep(self.timing.plot)
            finally:
                self.drawing = False
            self.pallet = dataclasses.replace(pallet, drawn=True)
            self.drawn += 1
            await self.handover.refresh()
            await self._publish()

    async def _publish(self) -> None:
        job = self.pallet.id if self.pallet else ""
        await nodes.write(self.server, self._nodes.get("Job"), job)
        await nodes.write(self.server, self._nodes.get("Drawn"), self.drawn)

    async def switched_off(self) -> None:
        # A READY handover does not outlive the power (the turntables' sides do the same):
        # kept, it blocked the consumer facing the plotter after a move until it expired.
        await self.handover.reset()
        await super().switched_off()

    def pallets_on_record(self) -> set[str]:
        return {self.pallet.id} if self.pallet is not None else set()

    def status(self) -> str:
        if self.pallet is None:
            doing = "empty"
        elif self.drawing:
            doing = f"drawing {self.pallet.id}"
        elif self.pallet.drawn:
            doing = f"done {self.pallet.id}"
        else:
            doing = f"holding {self.pallet.id}"
        return f"{self.handover.state.value} {doing}, drawn {self.drawn}"

    # ------------------------------------------------------------------ Provider

    def idle_state(self) -> HandoverState:
        if self.pallet is None:
            return HandoverState.IDLE_EMPTY
        return HandoverState.IDLE_LOADED if self.pallet.drawn else HandoverState.BUSY

    async def admit(self, pallet: Pallet, consumer: str) -> object:
        if self.pallet is not None:
            raise Denied(Reason.FULL, f"{self.id} holds {self.pallet.id}")
        return None

    async def offer(self, consumer: str) -> tuple[Pallet, object]:
        if self.pallet is None:
            raise Denied(Reason.EMPTY, f"{self.id} holds no pallet")
        if not self.pallet.drawn:
            raise Denied(Reason.BUSY, f"{self.id} is drawing on {self.pallet.id}")
        return self.pallet, None

    async def execute(self, handover: Handover) -> Pallet:
        await asyncio.sleep(self.timing.transfer)
        other = machine_of(handover.consumer)
        if handover.direction is Direction.LOAD:
            self.physics.move(handover.pallet.id, other, self.id)
            self.pallet = handover.pallet
            return handover.pallet
        pallet = self.pallet
        assert pallet is not None  # offer() only lets an UNLOAD through with a pallet
        self.physics.move(pallet.id, self.id, other)
        self.pallet = None
        return pallet

    async def release(self, handover: Handover) -> None:
        return None

    async def finished(self, handover: Handover) -> None:
        self._loaded.set()
        await self._publish()

    def keeps_consumer(self, handover: Handover) -> bool:
        return handover.direction is Direction.LOAD
