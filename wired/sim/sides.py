"""One side of a turntable: its wire, its link, and the task that drives handovers there.

Each side runs its own task: it delivers the pallet on the platform when the pallet leaves
by this side, and otherwise, while the platform is free, watches its neighbour's State and
takes a pallet that is offered. Before taking a pallet it reserves the way out (a LOAD at
the exit side's neighbour), so a turntable never holds a pallet it cannot hand on, and a
missing or wrong wire stops only the paths that need it. A side synchronises only with
what its wire names; without a wire it waits and says so. A new wire takes effect between
handovers: a handover reserved on the old wire is finished on it.
"""

from __future__ import annotations

import asyncio
import contextlib
import enum
import logging
from typing import Protocol

from asyncua import Node, Server

from wired.actor import ActiveWire, WiringChange
from wired.actor.remote import ClientSetup
from wired.sim import nodes
from wired.sim.deck import Deck, Incoming, Reservation, Way
from wired.sim.incidents import IncidentKind, IncidentLog
from wired.sim.link import Link, LinkError
from wired.sim.protocol import Direction, HandoverState, Pallet, Reason, Reply, ReplyStatus, Side
from wired.sim.routing import position

log = logging.getLogger(__name__)


class SideCondition(enum.StrEnum):
    """What a side is doing, as shown in its Status variable."""

    UNWIRED = "UNWIRED"
    UNCHECKED = "UNCHECKED"
    """Restored wire whose remote end could not be checked yet."""
    IDLE = "IDLE"
    WAITING = "WAITING"
    FAULT = "FAULT"


class Owner(Protocol):
    """The turntable a side belongs to, beside its deck: incidents, security, its panel."""

    client_setup: ClientSetup | None
    """How the side's link to its neighbour is secured (read when the link is made)."""
    incidents: IncidentLog

    async def refresh(self) -> None:
        """Show the deck and every provided side's state."""
        ...


_FAULT_KINDS = {
    Reason.WRONG_POSITION: None,  # the provider reports these itself
    Reason.CONFLICT: None,
    Reason.NO_ROUTE: IncidentKind.NO_ROUTE,
}


class SideWorker:
    """The requiring side of one turntable side."""

    def __init__(self, deck: Deck, side: Side, owner: Owner) -> None:
        self.deck = deck
        self.owner = owner
        self.side = side
        self.position = position(deck.id, side)
        self.wire: ActiveWire | None = None
        self.condition = SideCondition.UNWIRED
        self.detail = "waiting for a wire"
        self.remote_state = ""
        self._generation = 0
        self._link: Link | None = None
        self._link_generation = -1
        self._retired: list[Link] = []
        self._cool_until = 0.0
        self._wake = asyncio.Event()
        self._server: Server | None = None
        self._status_node: Node | None = None
        self._wire_node: Node | None = None

    @property
    def status(self) -> str:
        """``CONDITION: detail``."""
        return f"{self.condition.value}: {self.detail}"

    @property
    def wire_label(self) -> str:
        """The wire as ``RemoteCapabilityId@endpoint`` (empty when unwired)."""
        if self.wire is None:
            return ""
        return f"{self.wire.wire.remote_capability_id}@{self.wire.wire.remote_endpoint}"

    async def expose(self, server: Server, parent: Node, ns: int, path: str) -> None:
        """Add the Status and Wire variables of this side."""
        self._server = server
        self._status_node = await nodes.add_text(parent, ns, f"{path}/Status", self.status)
        self._wire_node = await nodes.add_text(parent, ns, f"{path}/Wire", self.wire_label)

    def wake(self) -> None:
        """Make the side's task look again now."""
        self._wake.set()

    async def on_wire(self, change: WiringChange) -> None:
        """The SDK's callback: this side's required capability got a new wire (or none)."""
        self.wire = change.wires[0] if change.wires else None
        self._generation += 1
        self._cool_until = 0.0
        if self.wire is None:
            await self._say(SideCondition.UNWIRED, "waiting for a wire")
        elif self.wire.remote is None:
            await self._say(SideCondition.UNCHECKED, "restored wire, remote not checked yet")
        else:
            await self._say(SideCondition.IDLE, f"wired to {self.wire_label}")
        await nodes.write(self._server, self._wire_node, self.wire_label)
        self.wake()

    # ------------------------------------------------------------------ task

    async def run(self) -> None:
        """Drive this side until cancelled (the turntable is switched off)."""
        task = asyncio.current_task()
        try:
            while True:
                self._wake.clear()
                pause = await self._step()
                if task is not None and task.cancelling():
                    # Cancelled during the step, and the cancellation lost on the way
                    # (asyncua's client awaits with asyncio.wait_for, which on Python 3.11
                    # drops one that arrives as its call completes): end now, not at a
                    # wake-up that may never come.
                    raise asyncio.CancelledError
                with contextlib.suppress(TimeoutError):
                    async with asyncio.timeout(pause):
                        await self._wake.wait()
        finally:
            await self.close()

    async def _step(self) -> float | None:
        platform = self.deck.platform
        timing = self.deck.timing
        if self.deck.sense():
            await self.owner.refresh()
        if platform.pallet is not None and platform.exit is self.side and platform.holder is None:
            return await self._deliver()
        link = await self._current_link()
        if link is None:
            if self.wire is None:
                # A handover reserved on the old wire was finished on it after the wire
                # was cleared, and said so: say again that the side waits for a wire.
                await self._say(SideCondition.UNWIRED, "waiting for a wire")
            return None  # woken by the next wire change
        cooling = self._cool_until - asyncio.get_running_loop().time()
        if cooling > 0:
            return cooling
        if not platform.free:
            return timing.poll
        try:
            self.remote_state = await link.state()
        except LinkError as exc:
            await self.fault(IncidentKind.UNREACHABLE, str(exc))
            return timing.retry
        if self.condition is SideCondition.FAULT and self.detail.startswith("unreachable"):
            await self._say(SideCondition.IDLE, f"wired to {self.wire_label}")
        if self.remote_state == HandoverState.IDLE_LOADED.value:
            try:
                await self._intake(link)
            except LinkError as exc:  # the neighbour went away mid-intake (e.g. a restart)
                await self.fault(IncidentKind.UNREACHABLE, str(exc))
                return timing.retry
        return timing.poll

    async def _current_link(self) -> Link | None:
        """The link of the current wire (made on first use); retired links are closed."""
        if self._link_generation != self._generation:
            if self._link is not None:
                self._retired.append(self._link)
            self._link = None
            self._link_generation = self._generation
            wire = self.wire
            if wire is not None and wire.remote is not None:
                self._link = Link(
                    endpoint=wire.wire.remote_endpoint,
                    members=wire.members,
                    timeout=self.deck.timing.call_timeout,
                    client_setup=self.owner.client_setup,
                )
        for old in [link for link in self._retired if link.users == 0]:
            self._retired.remove(old)
            await old.close()
        return self._link

    # ------------------------------------------------------------------ handovers

    async def reserve(self, pallet: Pallet) -> Reservation | None:
        """Initiate a LOAD of ``pallet`` at this side's neighbour; None if not possible now."""
        loop = asyncio.get_running_loop()
        if self._cool_until > loop.time():
            return None
        link = await self._current_link()
        if link is None:
            return None
        try:
            reply = await link.load(self.position, pallet)
        except LinkError as exc:
            await self.fault(IncidentKind.UNREACHABLE, str(exc))
            return None
        if reply.status is ReplyStatus.READY:
            # Start well before the provider's own deadline, or reserve again.
            deadline = loop.time() + self.deck.timing.reservation / 2
            return Reservation(link, reply.token, self.position, deadline)
        if reply.waiting:
            await self._say(SideCondition.WAITING, f"{reply.reason}: {reply.message}")
            return None
        await self.refused(reply)
        return None

    async def _deliver(self) -> float | None:
        """Hand the platform's pallet to this side's neighbour."""
        deck = self.deck
        platform = deck.platform
        pallet = platform.pallet
        assert pallet is not None
        platform.holder = f"delivering {self.side.value}"
        try:
            reservation = platform.reservation
            loop = asyncio.get_running_loop()
            if reservation is None or reservation.deadline < loop.time() or reservation.link.closed:
                if reservation is not None:
                    reservation.drop()
                platform.reservation = None
                reservation = await self.reserve(pallet)
                if reservation is None:
                    await deck.reroute()
                    return deck.timing.poll
                platform.reservation = reservation
            await deck.turn(self.side)
            try:
                reply: Reply | None = await reservation.start()
            except LinkError as exc:
                reply = None
                if deck.physics.holder(pallet.id) == deck.id:  # the platform's sensor
                    platform.reservation = None
                    await self.fault(IncidentKind.UNREACHABLE, str(exc))
                    return deck.timing.retry
            if reply is not None and reply.status is not ReplyStatus.COMPLETE:
                platform.reservation = None
                if reply.reason is Reason.UNKNOWN_TOKEN:
                    return 0.0  # the reservation expired: reserve again
                await self.refused(reply)
                return deck.timing.retry
            platform.clear()
            await self._say(SideCondition.IDLE, f"handed {pallet.id} on")
            return 0.0
        finally:
            if platform.holder == f"delivering {self.side.value}":
                platform.holder = None
            await self.owner.refresh()

    async def _intake(self, link: Link) -> None:
        """Take the pallet the neighbour offers, once the way out is reserved."""
        deck = self.deck
        platform = deck.platform
        holder = f"intake {self.side.value}"
        if not platform.claim(holder):
            return
        reservation: Reservation | None = None
        exit_worker: Way = self
        try:
            reply = await link.initiate(Direction.UNLOAD, self.position)
            if reply.status is not ReplyStatus.READY or reply.pallet is None:
                if not reply.waiting:
                    await self.refused(reply)
                return
            offered = deck.transport.onward(deck.id, self.side, reply.pallet)
            if offered is None:  # no wired way on (yet): not a fault, wait for the wiring
                await link.abort(self.position, reply.token)
                await self.pause(f"no wired way on for {reply.pallet.id} ({reply.pallet.plotter})")
                return
            exit_side = offered.route[0].exit
            exit_worker = deck.ways[exit_side]
            reservation = await exit_worker.reserve(offered.advanced())
            if reservation is None:
                await link.abort(self.position, reply.token)
                return
            await deck.turn(self.side)
            loop = asyncio.get_running_loop()
            # The neighbour finishes its half even when our call times out: expect the
            # pallet as long as that can take, twice over.
            timing = deck.timing
            until = loop.time() + 2 * (timing.call_timeout + timing.rotate + timing.transfer)
            source = deck.physics.holder(offered.id) or ""
            platform.incoming = Incoming(offered, exit_side, source, until)
            try:
                done = await link.start(reply.token, self.position)
            except LinkError as exc:
                if deck.physics.holder(offered.id) != deck.id:  # the platform's sensor
                    await self.fault(IncidentKind.UNREACHABLE, str(exc))
                    return
                done = Reply(ReplyStatus.COMPLETE, pallet=offered)
            if done.status is not ReplyStatus.COMPLETE:
                platform.incoming = None
                await self.refused(done)
                return
            platform.incoming = None
            platform.load(offered.advanced(), exit_side, reservation)
            reservation = None
            await self._say(SideCondition.IDLE, f"took {offered.id}, on to {exit_side.value}")
            exit_worker.wake()
        finally:
            if reservation is not None:  # taken in nothing: free the way out again
                with contextlib.suppress(LinkError):  # it expires by itself if unreachable
                    await reservation.abort()
            platform.release(holder)
            await self.owner.refresh()

    # ------------------------------------------------------------------ status

    async def refused(self, reply: Reply) -> None:
        """A provider refused for a reason that is a fault: show it and pause this side."""
        reason = reply.reason or Reason.INTERNAL
        kind = _FAULT_KINDS.get(reason, IncidentKind.PROTOCOL)
        await self.fault(kind, f"{reason.value}: {reply.message}")

    async def pause(self, message: str) -> None:
        """Wait ``retry`` seconds before the next try, without a fault: nothing is wrong."""
        self._cool_until = asyncio.get_running_loop().time() + self.deck.timing.retry
        await self._say(SideCondition.WAITING, message)

    async def fault(self, kind: IncidentKind | None, message: str) -> None:
        """Show a fault, report it (unless the provider did), and pause for ``retry``."""
        self._cool_until = asyncio.get_running_loop().time() + self.deck.timing.retry
        if kind is not None:
            self.owner.incidents.report(kind, self.deck.id, self.side.value, message)
        if kind is IncidentKind.UNREACHABLE:
            message = f"unreachable: {message}"
        await self._say(SideCondition.FAULT, message)

    async def _say(self, condition: SideCondition, detail: str) -> None:
        if (condition, detail) == (self.condition, self.detail):
            return
        if condition is not SideCondition.FAULT and self.condition is SideCondition.FAULT:
            log.info("%s recovered: %s", self.position, detail)
        self.condition, self.detail = condition, detail
        await nodes.write(self._server, self._status_node, self.status)

    async def close(self) -> None:
        """Close every link (the turntable is switched off)."""
        links = [*self._retired, *([self._link] if self._link else [])]
        self._retired.clear()
        self._link, self._link_generation = None, -1
        for link in links:
            await link.close()
