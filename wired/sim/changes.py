"""Changes of a running cell's topology: what an engineer does on the shop floor. Pure.

An edit is a new topology (checked like a file: ``topology_from_data``); ``diff`` says what
it means for the machines: which are added, removed, moved to another side, or switched to
another variant. A turntable whose sides get new neighbours is not restarted: who stands
where is physics only. The helpers (``added``, ``removed``, ``replaced``, ``moved``,
``with_variant``) make the edits ``Cell.add`` and friends apply.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from wired.sim.protocol import Side
from wired.sim.topology import Kind, Topology, TopologyError, topology_from_data


@dataclass(frozen=True, slots=True)
class Diff:
    """What a new topology changes, machine by machine (ids, in file order)."""

    added: tuple[str, ...] = ()
    removed: tuple[str, ...] = ()
    moved: tuple[str, ...] = ()
    """Stations and plotters now standing at another side (switched off, carried, on again)."""
    variants: tuple[str, ...] = ()
    """Machines whose sync capability changed type (restarted with the new one)."""
    relinked: bool = False
    """The layout changed (a side got or lost a neighbour)."""

    @property
    def restarted(self) -> tuple[str, ...]:
        """Machines switched off and on again, each once."""
        return tuple(dict.fromkeys((*self.moved, *self.variants)))

    def __bool__(self) -> bool:
        return bool(self.added or self.removed or self.moved or self.variants or self.relinked)

    def lines(self, new: Topology) -> list[str]:
        """One line per change, for people."""
        text = [f"added {i} ({new.machine(i).kind.value}) at {place(new, i)}" for i in self.added]
        text += [f"removed {i}" for i in self.removed]
        text += [f"moved {i} to {place(new, i)}" for i in self.moved]
        text += [f"{i} is now {new.machine(i).sync}" for i in self.variants]
        if self.relinked and not text:
            text.append("the layout changed")
        return text


def place(topology: Topology, machine_id: str) -> str:
    """Where a machine stands: ``turntable1/SOUTH``, or a turntable's linked sides."""
    found = []
    for turntable, sides in topology.layout.items():
        for side, neighbour in sides.items():
            if neighbour == machine_id:
                return f"{turntable}/{side.value}"
            if turntable == machine_id and "/" in neighbour:
                found.append(f"{side.value} facing {neighbour}")
    return ", ".join(found) or "no side"


def diff(old: Topology, new: Topology) -> Diff:
    """What changes from ``old`` to ``new``; TopologyError if a machine changes its kind."""
    before = {m.id: m for m in old.machines}
    after = {m.id: m for m in new.machines}
    problems = [
        (f"machines.{i}", f"{i} was a {before[i].kind.value}: replace it under a new id")
        for i in after
        if i in before and after[i].kind is not before[i].kind
    ]
    if problems:
        raise TopologyError(problems)
    common = [i for i in after if i in before]
    moved = tuple(
        i for i in common if after[i].kind is not Kind.TURNTABLE and place(old, i) != place(new, i)
    )
    return Diff(
        added=tuple(i for i in after if i not in before),
        removed=tuple(i for i in before if i not in after),
        moved=moved,
        variants=tuple(i for i in common if after[i].sync != before[i].sync),
        relinked=old.layout != new.layout,
    )


def _data(topology: Topology) -> dict[str, Any]:
    data: dict[str, Any] = topology.model_dump(mode="json", exclude_none=True)
    return data


def _checked(data: dict[str, Any]) -> Topology:
    return topology_from_data(data, source="cell change")


def _routing_without(data: dict[str, Any], machine_id: str) -> None:
    plotters = data.get("routing", {}).get("plotters")
    if plotters is not None and machine_id in plotters:
        plotters.remove(machine_id)


def _stand(data: dict[str, Any], machine_id: str, at: str) -> None:
    turntable, _, side = at.partition("/")
    sides = data["layout"].setdefault(turntable, {})
    if Side(side).value in sides:
        raise TopologyError([(f"layout.{turntable}.{side}", f"{sides[side]} stands there")])
    sides[Side(side).value] = machine_id


def _leave(data: dict[str, Any], machine_id: str) -> None:
    """Take a machine off every side (and a turntable's links off its neighbours)."""
    data["layout"].pop(machine_id, None)
    for sides in data["layout"].values():
        for side, neighbour in list(sides.items()):
            if neighbour == machine_id or neighbour.partition("/")[0] == machine_id:
                del sides[side]


def added(
    topology: Topology,
    machine_id: str,
    kind: Kind,
    *,
    at: str | None = None,
    sides: Mapping[str, str] | None = None,
    port: int | None = None,
    sync: str = "pallet-sync:1",
) -> Topology:
    """A new machine: a station or plotter ``at`` a free side (``turntable1/SOUTH``), or a
    turntable whose ``sides`` face other turntables' free sides (``{"WEST": "turntable1/SOUTH"}``).

    A new plotter joins the end of the round-robin order.
    """
    data = _data(topology)
    entry: dict[str, Any] = {"id": machine_id, "kind": kind.value, "sync": sync}
    if port is not None:
        entry["port"] = port
    data["machines"].append(entry)
    if at is not None:
        _stand(data, machine_id, at)
    for side, neighbour in (sides or {}).items():
        _stand(data, neighbour, f"{machine_id}/{Side(side).value}")
        if "/" in neighbour:
            _stand(data, f"{machine_id}/{Side(side).value}", neighbour)
    plotters = data.get("routing", {}).get("plotters")
    if kind is Kind.PLOTTER and plotters is not None:
        plotters.append(machine_id)
    return _checked(data)


def removed(topology: Topology, machine_id: str) -> Topology:
    """The topology without ``machine_id`` (and without whatever stood only on it)."""
    data = _data(topology)
    topology.machine(machine_id)  # KeyError for an unknown machine
    data["machines"] = [m for m in data["machines"] if m["id"] != machine_id]
    _leave(data, machine_id)
    _routing_without(data, machine_id)
    return _checked(data)


def replaced(
    topology: Topology,
    old_id: str,
    new_id: str,
    *,
    port: int | None = None,
    sync: str | None = None,
) -> Topology:
    """A new machine ``new_id`` of the same kind where ``old_id`` stood (same or newer type)."""
    old = topology.machine(old_id)
    data = _data(topology)
    for entry in data["machines"]:
        if entry["id"] == old_id:
            entry["id"], entry["sync"] = new_id, sync or old.sync
            entry.pop("port", None)
            if port is not None:
                entry["port"] = port
    if new_id in data["layout"] or old_id in data["layout"]:
        data["layout"][new_id] = data["layout"].pop(old_id, {})
    for sides in data["layout"].values():
        for side, neighbour in list(sides.items()):
            machine, slash, other = neighbour.partition("/")
            if machine == old_id:
                sides[side] = f"{new_id}{slash}{other}"
    plotters = data.get("routing", {}).get("plotters")
    if plotters is not None and old_id in plotters:
        plotters[plotters.index(old_id)] = new_id
    return _checked(data)


def moved(topology: Topology, machine_id: str, to: str) -> Topology:
    """A station or plotter carried to the free side ``to``."""
    if topology.machine(machine_id).kind is Kind.TURNTABLE:
        raise TopologyError([("", f"{machine_id} is a turntable: remove and add it instead")])
    data = _data(topology)
    _leave(data, machine_id)
    _stand(data, machine_id, to)
    return _checked(data)


def with_variant(topology: Topology, machine_id: str, sync: str) -> Topology:
    """The same machine with another variant (its sync capability's type)."""
    topology.machine(machine_id)
    data = _data(topology)
    for entry in data["machines"]:
        if entry["id"] == machine_id:
            entry["sync"] = sync
    return _checked(data)
