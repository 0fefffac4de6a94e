"""The simulation's physics: which positions face each other, and where each pallet is.

Machines never share objects to talk to each other (they talk OPC UA); this is the world
they stand in. A provider asks it whether it really faces the consumer of a handover (a
wrong wire is refused there), and the pallet ledger is the ground truth of where each
pallet is: the sensor a turntable reads when a call's outcome is unknown, and the source of
the in-flight count.
"""

from __future__ import annotations

from wired.sim.routing import Layout


class PhysicsError(Exception):
    """A pallet is not where a handover says it is."""


class Physics:
    """The layout and the pallet ledger of one cell."""

    def __init__(self, layout: Layout) -> None:
        self.layout = layout
        self._holder: dict[str, str] = {}

    def facing(self, position: str) -> str | None:
        """The position facing ``position`` (None: nothing stands there)."""
        return self.layout.facing(position)

    def create(self, pallet_id: str, at: str) -> None:
        """A new pallet appears at machine ``at`` (the input station's magazine)."""
        if pallet_id in self._holder:
            raise PhysicsError(f"pallet {pallet_id} already exists at {self._holder[pallet_id]}")
        self._holder[pallet_id] = at

    def move(self, pallet_id: str, source: str, target: str) -> None:
        """The pallet crosses from machine ``source`` to machine ``target``."""
        holder = self._holder.get(pallet_id)
        if holder != source:
            raise PhysicsError(f"pallet {pallet_id} is at {holder}, not at {source}")
        self._holder[pallet_id] = target

    def retire(self, pallet_id: str, at: str) -> None:
        """The finished pallet leaves the cell at machine ``at`` (the output station)."""
        holder = self._holder.get(pallet_id)
        if holder != at:
            raise PhysicsError(f"pallet {pallet_id} is at {holder}, not at {at}")
        del self._holder[pallet_id]

    def scrap(self, pallet_id: str, at: str) -> None:
        """The pallet leaves the cell with machine ``at`` (taken out; counted as scrapped)."""
        self.retire(pallet_id, at)

    def holder(self, pallet_id: str) -> str | None:
        """Which machine holds the pallet (None: it is not in the cell)."""
        return self._holder.get(pallet_id)

    def pallets(self) -> dict[str, str]:
        """Every pallet in the cell and the machine holding it."""
        return dict(self._holder)
