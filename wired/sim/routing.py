"""Routing of a cell: the physical layout as positions, and each pallet's route as legs.

A position is where a machine meets a pallet: ``plotter1`` for a station or plotter, and
``turntable1/NORTH`` for a turntable side. The layout says which positions face each other
(the simulation's physics). A route is the list of turntable crossings (entry side to exit
side) from an input station to a plotter and on to the nearest output station. Pure.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from wired.sim.protocol import Leg, Side

SIDES: tuple[Side, ...] = (Side.NORTH, Side.EAST, Side.SOUTH, Side.WEST)


def position(turntable: str, side: Side) -> str:
    """The position of a turntable side, e.g. ``turntable1/NORTH``."""
    return f"{turntable}/{side.value}"


@dataclass(frozen=True, slots=True)
class Layout:
    """Which positions face each other, and where each station or plotter stands."""

    facing_map: Mapping[str, str]
    places: Mapping[str, tuple[str, Side]]
    """Station or plotter id -> the turntable side it stands at."""
    links: Mapping[tuple[str, Side], tuple[str, Side]]
    """Turntable side -> the other turntable's side it faces."""

    @classmethod
    def of(cls, sides_by_turntable: Mapping[str, Mapping[Side, str]]) -> Layout:
        """The layout of a consistent topology's ``layout`` section."""
        facing: dict[str, str] = {}
        places: dict[str, tuple[str, Side]] = {}
        links: dict[tuple[str, Side], tuple[str, Side]] = {}
        for turntable, sides in sides_by_turntable.items():
            for side, neighbour in sides.items():
                here = position(turntable, side)
                facing[here] = neighbour
                if "/" in neighbour:
                    other, _, other_side = neighbour.partition("/")
                    links[(turntable, side)] = (other, Side(other_side))
                else:
                    facing[neighbour] = here
                    places[neighbour] = (turntable, side)
        return cls(facing_map=facing, places=places, links=links)

    def facing(self, where: str) -> str | None:
        """The position facing ``where`` (None: nothing stands there)."""
        return self.facing_map.get(where)


def route(layout: Layout, start: tuple[str, Side], goal: tuple[str, Side]) -> tuple[Leg, ...]:
    """The legs from the side ``start`` to the side ``goal``; ValueError if unreachable.

    Breadth-first over turntable links, so the route crosses as few turntables as possible;
    sides are tried in the order NORTH, EAST, SOUTH, WEST, so the result is deterministic.
    """
    first, entry = start
    target, exit_side = goal
    previous: dict[str, tuple[str, Side, Side] | None] = {first: None}
    queue = deque([first])
    while queue and target not in previous:
        current = queue.popleft()
        for side in SIDES:
            link = layout.links.get((current, side))
            if link is not None and link[0] not in previous:
                previous[link[0]] = (current, side, link[1])
                queue.append(link[0])
    if target not in previous:
        raise ValueError(f"no turntable path from {first} to {target}")
    hops: list[tuple[str, Side, Side]] = []
    node = target
    while (step := previous[node]) is not None:
        hops.append(step)
        node = step[0]
    hops.reverse()
    legs = []
    current_entry = entry
    for turntable, out_side, next_entry in hops:
        legs.append(Leg(turntable, current_entry, out_side))
        current_entry = next_entry
    legs.append(Leg(target, current_entry, exit_side))
    return tuple(legs)


def pallet_route(
    layout: Layout, source: str, plotter: str, outputs: Sequence[str]
) -> tuple[Leg, ...]:
    """A pallet's whole route: ``source`` to ``plotter``, then on to the nearest of ``outputs``.

    ValueError when the plotter cannot be reached or no output can be reached from it.
    """
    there = route(layout, layout.places[source], layout.places[plotter])
    best: tuple[Leg, ...] | None = None
    for output in outputs:
        try:
            back = route(layout, layout.places[plotter], layout.places[output])
        except ValueError:
            continue
        if best is None or len(back) < len(best):
            best = back
    if best is None:
        raise ValueError(f"no turntable path from {plotter} to an output station")
    return there + best


def pallet_routes(
    layout: Layout, sources: Sequence[str], plotters: Sequence[str], outputs: Sequence[str]
) -> dict[tuple[str, str], tuple[Leg, ...]]:
    """The route of every (input station, plotter) pair; ValueError naming the first failure."""
    found = {}
    for source in sources:
        for plotter in plotters:
            try:
                found[(source, plotter)] = pallet_route(layout, source, plotter, outputs)
            except ValueError as exc:
                raise ValueError(f"{plotter} from {source}: {exc}") from None
    return found


def next_plotter(order: list[str], after: str | None) -> str:
    """Round robin: the plotter after ``after`` in ``order`` (the first when None or unknown)."""
    if after not in order:
        return order[0]
    return order[(order.index(after) + 1) % len(order)]


@dataclass(frozen=True, slots=True)
class WiredSide:
    """A turntable side's current, checked wire: where it leads (a machine's capability)."""

    turntable: str
    side: Side
    remote_machine: str
    remote_capability_id: str


def wired_layout(
    wired: Sequence[WiredSide], *, turntables: frozenset[str], occupied: frozenset[str]
) -> Layout:
    """The layout as the transport system knows it: from the wires, not from the layout file.

    A side counts when it is wired and something physically stands there (``occupied``: the
    positions a side's presence sensor sees taken); it leads to what its wire names. Who
    really stands there is the physics' business: a wrong wire routes pallets to a side
    whose provider then refuses them (``WRONG_POSITION``), visibly. A link between two
    turntables needs the wire of one of them (either one can move a pallet across).
    """
    places: dict[str, tuple[str, Side]] = {}
    links: dict[tuple[str, Side], tuple[str, Side]] = {}
    for wire in wired:
        if position(wire.turntable, wire.side) not in occupied:
            continue
        remote = wire.remote_machine
        if remote in turntables:
            other, _, suffix = wire.remote_capability_id.partition("_")
            if suffix != "SERVER" or other not in Side.__members__:
                continue
            here, there = (wire.turntable, wire.side), (remote, Side(other))
            links.setdefault(here, there)
            links.setdefault(there, here)
        else:
            places.setdefault(remote, (wire.turntable, wire.side))
    return Layout(facing_map={}, places=places, links=links)


def onward_route(
    layout: Layout, start: tuple[str, Side], plotter: str | None, outputs: Sequence[str]
) -> tuple[Leg, ...]:
    """From a turntable side: to ``plotter`` (None: already drawn), then to the nearest output.

    ValueError when the plotter or every output is out of reach.
    """
    legs: tuple[Leg, ...] = ()
    here = start
    if plotter is not None:
        if plotter not in layout.places:
            raise ValueError(f"no wired way to {plotter}")
        legs = route(layout, start, layout.places[plotter])
        here = layout.places[plotter]
    best: tuple[Leg, ...] | None = None
    for output in outputs:
        if output not in layout.places:
            continue
        try:
            back = route(layout, here, layout.places[output])
        except ValueError:
            continue
        if best is None or len(back) < len(best):
            best = back
    if best is None:
        raise ValueError("no wired way to an output station")
    return legs + best
