"""The transport system's routing: pallets go where the turntables' wires lead.

The paper (section VI): "adding another turntable requires the transport system to know
exactly which turntable is wired to what other turntable via which synchronization
capability instance." So routes are computed from the wires the turntables hold now (and
the sides where something stands), not from the topology file: a rewire changes the flow
of pallets at once, a plotter that is wired gets work, one that is not gets none.

Each turntable asks again when it takes a pallet in (``onward``), so a pallet already on
its way follows a change made meanwhile; an undrawn pallet whose plotter is out of reach
is sent to the next plotter that can be reached (it is finished elsewhere). The input
station asks ``plan`` when it puts paper on a pallet. Computed on every question: a cell
has a few dozen sides, and a cached answer would be one more thing to keep right.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass

from wired.sim.protocol import Leg, Pallet, Side
from wired.sim.routing import Layout, WiredSide, onward_route, wired_layout


@dataclass(frozen=True, slots=True)
class Network:
    """What the transport system sees right now."""

    wired: Sequence[WiredSide]
    turntables: frozenset[str]
    occupied: frozenset[str]
    """Turntable sides where something physically stands (their presence sensors)."""
    plotters: Sequence[str]
    """The round-robin order."""
    outputs: Sequence[str]


class Transport:
    """Routes over the current wiring of one cell."""

    def __init__(self, network: Callable[[], Network]) -> None:
        self._network = network

    def layout(self) -> tuple[Layout, Network]:
        """The wired layout now, and what it was made of."""
        network = self._network()
        layout = wired_layout(
            network.wired, turntables=network.turntables, occupied=network.occupied
        )
        return layout, network

    def plan(self, source: str, plotter: str) -> tuple[Leg, ...] | None:
        """The route of a new pallet from station ``source`` to ``plotter`` (None: no way)."""
        layout, network = self.layout()
        if source not in layout.places:
            return None
        try:
            return onward_route(layout, layout.places[source], plotter, network.outputs)
        except ValueError:
            return None

    def reachable(self, source: str) -> list[str]:
        """The plotters a pallet from ``source`` can reach and leave, in round-robin order."""
        return [p for p in self._network().plotters if self.plan(source, p) is not None]

    def onward(self, turntable: str, entry: Side, pallet: Pallet) -> Pallet | None:
        """The pallet's record routed from ``turntable``'s ``entry`` side (None: no way on).

        The record's route starts with this turntable's leg (``leg`` 0). An undrawn pallet
        whose plotter cannot be reached goes to the next plotter that can.
        """
        return next(self.options(turntable, entry, pallet), None)

    def options(self, turntable: str, entry: Side, pallet: Pallet) -> Iterator[Pallet]:
        """Every way on for the pallet from ``turntable``'s ``entry``, the preferred first.

        A drawn pallet has one (to the nearest output); an undrawn one has one per plotter
        it can reach, its own plotter first, then the others in round-robin order.
        """
        layout, network = self.layout()
        start = (turntable, entry)
        if pallet.drawn:
            candidates: list[str | None] = [None]
        else:
            order = list(network.plotters)
            if pallet.plotter in order:
                at = order.index(pallet.plotter)
                order = order[at:] + order[:at]
            else:
                order = [pallet.plotter, *order]
            candidates = list(order)
        for plotter in candidates:
            try:
                legs = onward_route(layout, start, plotter, network.outputs)
            except ValueError:
                continue
            yield dataclasses.replace(pallet, plotter=plotter or pallet.plotter, route=legs, leg=0)
