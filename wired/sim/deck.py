"""A turntable's deck: the platform, the pallet on it, and the ways it is reserved out.

The deck carries at most one pallet. Before a pallet comes on board the way out is
reserved (a ``Reservation``: a READY LOAD at the exit's neighbour), so a turntable never
holds a pallet it cannot hand on. The deck knows where its pallets are coming from
(``Incoming``) and going to (``Onward``), makes its record agree with its sensor after a
cut-off handover, sends a pallet another way when its exit cannot take it, and turns.
It reaches the sides only through ``Way``: reserve a way out there, and wake that side.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Protocol

from wired.sim.link import Link
from wired.sim.physics import Physics
from wired.sim.protocol import Pallet, Reply, Side
from wired.sim.topology import Timing
from wired.sim.transport import Transport

log = logging.getLogger(__name__)


@dataclass(eq=False, slots=True)
class Reservation:
    """A READY LOAD at an exit's neighbour, made before the pallet was taken in.

    It keeps its link open (``Link.users``) until it is started, aborted or dropped, even
    when the side is rewired meanwhile: a handover reserved on a wire is finished on it.
    """

    link: Link
    token: str
    consumer: str
    deadline: float
    done: bool = False

    def __post_init__(self) -> None:
        self.link.users += 1

    async def start(self) -> Reply:
        """Start the reserved handover (LinkError when the outcome is unknown)."""
        try:
            return await self.link.start(self.token, self.consumer)
        finally:
            self.drop()

    async def abort(self) -> None:
        """Give the reservation back (the provider lets it expire if this fails)."""
        if not self.done:
            self.drop()
            await self.link.abort(self.consumer, self.token)

    def drop(self) -> None:
        """Forget the reservation without telling the provider (it expires there)."""
        if not self.done:
            self.done = True
            self.link.users -= 1


@dataclass(frozen=True, slots=True)
class Incoming:
    """A pallet whose intake was started but whose outcome the deck has not seen yet."""

    pallet: Pallet
    """Its record as the neighbour offered it (not yet advanced past this turntable's leg)."""
    exit: Side
    source: str
    """The machine it comes from."""
    until: float
    """When to stop expecting it while it is still at ``source``."""


@dataclass(frozen=True, slots=True)
class Onward:
    """Where an admitted pallet goes next, and the reservation made there."""

    exit: Side
    reservation: Reservation
    pallet: Pallet
    """Its record routed from here (this turntable's leg first)."""


class Platform:
    """The rotating deck: at most one pallet, and who is using the deck right now."""

    def __init__(self) -> None:
        self.pallet: Pallet | None = None
        """The record of the pallet on board, already advanced past this turntable's leg."""
        self.exit: Side | None = None
        self.reservation: Reservation | None = None
        self.facing = Side.NORTH
        self.holder: str | None = None
        """What is using the deck: ``intake WEST``, ``serving WEST``, ``delivering EAST``."""
        self.incoming: Incoming | None = None
        """Kept across a switch-off, like a PLC's retained memory: see ``Deck.sense``."""

    @property
    def free(self) -> bool:
        """No pallet on board (or on its way in) and nobody using the deck."""
        return self.pallet is None and self.holder is None and self.incoming is None

    def claim(self, holder: str) -> bool:
        """Take the free deck for ``holder``; False if it is not free."""
        if not self.free:
            return False
        self.holder = holder
        return True

    def release(self, holder: str) -> None:
        """``holder`` is done with the deck."""
        if self.holder == holder:
            self.holder = None

    def load(self, pallet: Pallet, exit_side: Side, reservation: Reservation | None) -> None:
        """A pallet came on board; it leaves at ``exit_side``."""
        self.pallet, self.exit, self.reservation = pallet, exit_side, reservation

    def clear(self) -> None:
        """The pallet left."""
        self.pallet, self.exit, self.reservation = None, None, None


class Way(Protocol):
    """One side as the deck uses it: a way out to reserve, a task to wake."""

    async def reserve(self, pallet: Pallet) -> Reservation | None:
        """Initiate a LOAD of ``pallet`` at this side's neighbour; None if not possible now."""
        ...

    def wake(self) -> None:
        """Make the side's task look again now."""
        ...


class Deck:
    """The platform of one turntable, what it senses, and how it reroutes and turns."""

    def __init__(
        self, *, machine_id: str, timing: Timing, physics: Physics, transport: Transport
    ) -> None:
        self.id = machine_id
        self.timing = timing
        self.physics = physics
        self.transport = transport
        self.platform = Platform()
        self.ways: Mapping[Side, Way] = {}
        """The turntable's sides, by the side they are at (set once they are built)."""

    def sense(self) -> bool:
        """Make the deck's record agree with its sensor (where physics says each pallet is).

        A handover whose Start was cut off (the turntable was switched off or the call timed
        out) may still have completed at the neighbour: a delivered pallet whose record is
        still on board has left, and an incoming pallet that arrived is taken on board with
        the record kept in ``Platform.incoming``. Without this a restart mid-handover leaves
        a ghost record that blocks the deck, or an unknown pallet on it. True if the record
        changed (the deck's State should be shown again).
        """
        platform = self.platform
        if platform.holder is not None:
            return False  # a handover is under way: its own outcome decides
        changed = False
        pallet = platform.pallet
        if pallet is not None and self.physics.holder(pallet.id) != self.id:
            log.info("%s: %s left the deck while its handover was cut off", self.id, pallet.id)
            if platform.reservation is not None:
                platform.reservation.drop()
            platform.clear()
            changed = True
        incoming = platform.incoming
        if incoming is None:
            return changed
        holder = self.physics.holder(incoming.pallet.id)
        if holder == self.id and platform.pallet is None:
            log.info("%s: %s arrived while its handover was cut off", self.id, incoming.pallet.id)
            platform.load(incoming.pallet.advanced(), incoming.exit, None)
            platform.incoming = None
            return True
        if holder != incoming.source or asyncio.get_running_loop().time() > incoming.until:
            platform.incoming = None
            return True
        return changed

    async def reroute(self) -> bool:
        """Send the pallet on board another way when its exit cannot take it now.

        Called from delivery when no reservation is held there: a rewire, a
        plotter moved or removed. While the preferred way is still its exit, it waits there.
        Otherwise the deck takes the first other way whose neighbour accepts the pallet
        now, reserved before the exit changes: a turntable never holds a pallet it cannot
        hand on. Without that a pallet for a removed plotter, sent to a plotter that holds
        a drawn pallet waiting for this very deck, stalled both for good. True if the exit
        changed (the new exit side is woken).
        """
        platform = self.platform
        pallet = platform.pallet
        if pallet is None or platform.reservation is not None or pallet.leg <= 0:
            return False
        leg = pallet.route[pallet.leg - 1]
        if leg.turntable != self.id:
            return False
        for routed in self.transport.options(self.id, leg.entry, pallet):
            exit_side = routed.route[0].exit
            if exit_side is platform.exit:
                return False  # its way is still that exit: wait for it there
            reservation = await self.ways[exit_side].reserve(routed.advanced())
            if reservation is None:
                continue
            if platform.pallet is not pallet:  # it left meanwhile (sensed): give the way back
                await reservation.abort()
                return False
            log.info("%s: %s now leaves by %s", self.id, pallet.id, exit_side.value)
            platform.load(routed.advanced(), exit_side, reservation)
            self.ways[exit_side].wake()
            return True
        return False

    async def turn(self, side: Side) -> None:
        """Turn the deck to face ``side``."""
        if self.platform.facing is not side:
            await asyncio.sleep(self.timing.rotate)
            self.platform.facing = side
