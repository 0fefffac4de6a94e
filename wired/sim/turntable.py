"""The turntable: moves pallets between its four sides, one pallet at a time.

Per side it requires ``<SIDE>_CLIENT`` (it drives handovers there, see ``wired.sim.sides``)
and provides ``<SIDE>_SERVER`` (another turntable drives handovers there), both of the
pallet-sync type with the role ``<SIDE>``. Its capabilities live under
``Turntable/Controller``, with a Wiring endpoint; each side's members (State, Initiate,
Start) and status live under ``Turntable/Sides/<SIDE>`` and are named by ImplementedBy.
The pallet on board, its reservations, sensing, rerouting and turning are the deck's
(``wired.sim.deck``); the turntable builds the deck and the sides and shows them.
"""

from __future__ import annotations

import asyncio

from asyncua import Node, Server

from wired.actor import ActorHost, OnChange, WiringChange
from wired.sim import nodes
from wired.sim.deck import Deck, Onward, Platform
from wired.sim.handover import Denied, Handover, HandoverServer
from wired.sim.incidents import IncidentLog
from wired.sim.machine import Machine
from wired.sim.physics import Physics
from wired.sim.protocol import (
    SYNC_TYPE_URI,
    Direction,
    HandoverState,
    Pallet,
    Reason,
    Side,
    client_capability_id,
    machine_of,
    server_capability_id,
)
from wired.sim.routing import SIDES, position
from wired.sim.sides import SideWorker
from wired.sim.topology import Kind, Timing
from wired.sim.transport import Transport


class SideProvider:
    """What a turntable does for another turntable's handovers at one of its sides."""

    def __init__(self, turntable: Turntable, side: Side) -> None:
        self.turntable = turntable
        self.side = side
        self.holder = f"serving {side.value}"

    def idle_state(self) -> HandoverState:
        platform = self.turntable.platform
        if platform.free:
            return HandoverState.IDLE_EMPTY
        if platform.exit is self.side and platform.holder is None:
            return HandoverState.IDLE_LOADED
        return HandoverState.BUSY

    async def admit(self, pallet: Pallet, consumer: str) -> object:
        turntable = self.turntable
        platform = turntable.platform
        if not platform.free:
            raise Denied(Reason.BUSY, f"{turntable.id} is busy ({platform.holder or 'loaded'})")
        routed = turntable.transport.onward(turntable.id, self.side, pallet)
        if routed is None:  # the wiring changed since the consumer routed it here
            raise Denied(Reason.BUSY, f"{turntable.id} has no wired way on for {pallet.id}")
        exit_side = routed.route[0].exit
        platform.claim(self.holder)
        try:
            reservation = await turntable.sides[exit_side].reserve(routed.advanced())
        except BaseException:
            platform.release(self.holder)
            raise
        if reservation is None:
            platform.release(self.holder)
            raise Denied(Reason.BUSY, f"{turntable.id} cannot pass it on at {exit_side.value} now")
        await turntable.refresh()
        return Onward(exit_side, reservation, routed)

    async def offer(self, consumer: str) -> tuple[Pallet, object]:
        platform = self.turntable.platform
        if platform.pallet is None or platform.exit is not self.side or platform.holder:
            raise Denied(Reason.EMPTY, f"{self.turntable.id} has nothing for {self.side.value}")
        platform.holder = self.holder
        return platform.pallet, None

    async def execute(self, handover: Handover) -> Pallet:
        turntable = self.turntable
        platform = turntable.platform
        await turntable.deck.turn(self.side)
        await asyncio.sleep(turntable.timing.transfer)
        other = machine_of(handover.consumer)
        if handover.direction is Direction.LOAD:
            turntable.physics.move(handover.pallet.id, other, turntable.id)
            onward = handover.context
            assert isinstance(onward, Onward)  # what admit() returned
            platform.load(onward.pallet.advanced(), onward.exit, onward.reservation)
            handover.context = None
        else:
            turntable.physics.move(handover.pallet.id, turntable.id, other)
            platform.clear()
        return handover.pallet

    async def release(self, handover: Handover) -> None:
        platform = self.turntable.platform
        onward = handover.context
        if isinstance(onward, Onward):
            await onward.reservation.abort()
        platform.release(self.holder)
        await self.turntable.refresh()

    async def finished(self, handover: Handover) -> None:
        self.turntable.platform.release(self.holder)
        if self.turntable.platform.exit is not None:
            self.turntable.sides[self.turntable.platform.exit].wake()
        await self.turntable.refresh()

    def keeps_consumer(self, handover: Handover) -> bool:
        return False


class Turntable(Machine):
    """Four sides, one deck."""

    kind = Kind.TURNTABLE
    namespace_uri = "urn:factory-in-a-box:turntable"

    def __init__(
        self,
        *,
        machine_id: str,
        timing: Timing,
        physics: Physics,
        incidents: IncidentLog,
        transport: Transport,
    ) -> None:
        super().__init__(machine_id=machine_id, timing=timing, physics=physics, incidents=incidents)
        self.transport = transport
        self.deck = Deck(machine_id=machine_id, timing=timing, physics=physics, transport=transport)
        self.sides = {side: SideWorker(self.deck, side, self) for side in SIDES}
        self.deck.ways = self.sides
        self.servers = {
            side: HandoverServer(
                machine=machine_id,
                position=position(machine_id, side),
                provider=SideProvider(self, side),
                physics=physics,
                incidents=incidents,
                reservation=timing.reservation,
            )
            for side in SIDES
        }
        self.server_wires: dict[Side, int] = dict.fromkeys(SIDES, 0)
        self._nodes: dict[str, Node] = {}

    async def expose(self, server: Server, host: ActorHost, ns: int) -> None:
        root = await nodes.add_object(server.nodes.objects, ns, "Turntable")
        deck = await nodes.add_object(root, ns, "Turntable/Platform")
        self._nodes["Pallet"] = await nodes.add_text(deck, ns, "Turntable/Platform/Pallet")
        self._nodes["Facing"] = await nodes.add_text(deck, ns, "Turntable/Platform/Facing")
        controller = await nodes.add_object(root, ns, "Turntable/Controller")
        actor = await host.actor(controller)
        sides = await nodes.add_object(root, ns, "Turntable/Sides")
        for side in SIDES:
            path = f"Turntable/Sides/{side.value}"
            folder = await nodes.add_object(sides, ns, path)
            worker = self.sides[side]
            await worker.expose(server, folder, ns, path)
            members = await self.servers[side].expose(server, folder, ns, path)
            self.capabilities[client_capability_id(side)] = await actor.require(
                client_capability_id(side), SYNC_TYPE_URI, role=side.value, on_change=worker.on_wire
            )
            self.capabilities[server_capability_id(side)] = await actor.provide(
                server_capability_id(side),
                SYNC_TYPE_URI,
                role=side.value,
                implemented_by=members,
                max_wirings=1,
                on_change=self._server_wires_of(side),
            )
        self.capabilities["Wiring"] = await actor.enable_wiring()
        await self.refresh()

    def _server_wires_of(self, side: Side) -> OnChange:
        async def changed(change: WiringChange) -> None:
            self.server_wires[side] = len(change.wires)

        return changed

    async def run(self) -> None:
        async with asyncio.TaskGroup() as group:
            for side in SIDES:
                group.create_task(self.sides[side].run(), name=self.sides[side].position)
                group.create_task(self.servers[side].run())

    async def switched_off(self) -> None:
        if self.platform.reservation is not None:
            self.platform.reservation.drop()  # its link is closed; the provider expires it
        self.platform.reservation = None
        self.platform.holder = None
        # The wires live in the SDK host, which is built afresh on the next start and
        # tells the sides again what it restored (nothing, for a replaced turntable).
        for worker in self.sides.values():
            await worker.on_wire(WiringChange(client_capability_id(worker.side), False, ()))
        self.server_wires = dict.fromkeys(SIDES, 0)
        for server in self.servers.values():
            await server.reset()
        await super().switched_off()

    @property
    def platform(self) -> Platform:
        """The deck's platform: the pallet on board and who is using it."""
        return self.deck.platform

    async def reroute_deck(self) -> bool:
        """Send the pallet on board another way when its exit cannot take it now."""
        return await self.deck.reroute()

    async def refresh(self) -> None:
        """Show the deck and every provided side's state."""
        for server in self.servers.values():
            await server.refresh()
        pallet = self.platform.pallet
        shown = f"{pallet.id} -> {self.platform.exit}" if pallet is not None else ""
        await nodes.write(self.server, self._nodes.get("Pallet"), shown)
        await nodes.write(self.server, self._nodes.get("Facing"), self.platform.facing.value)

    def pallets_on_record(self) -> set[str]:
        return {self.platform.pallet.id} if self.platform.pallet is not None else set()

    def status(self) -> str:
        pallet = self.platform.pallet
        if pallet is None:
            return f"free{' (' + self.platform.holder + ')' if self.platform.holder else ''}"
        return f"{pallet.id} -> {self.platform.exit.value if self.platform.exit else '?'}"
