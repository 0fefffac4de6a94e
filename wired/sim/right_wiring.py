"""The correct wiring of a topology: every turntable side wired to what physically faces it.

The cell starts without wires (wiring it is the daemon's job). Tests and the demo use this
plan to wire it right, and to know what "right" is. Pure.
"""

from __future__ import annotations

from dataclasses import dataclass

from wired.sim.protocol import SYNC_SERVER_ID, Side, client_capability_id, server_capability_id
from wired.sim.routing import SIDES
from wired.sim.topology import Topology


@dataclass(frozen=True, slots=True)
class PlannedWire:
    """One wire: a turntable's required capability to a neighbour's provided one."""

    turntable: str
    local_capability_id: str
    remote_machine: str
    remote_capability_id: str

    def __str__(self) -> str:
        return (
            f"{self.turntable}.{self.local_capability_id} -> "
            f"{self.remote_machine}.{self.remote_capability_id}"
        )


def correct_wiring(topology: Topology) -> list[PlannedWire]:
    """The wires a correctly wired cell has, turntable by turntable, side by side.

    A side facing a station or plotter is wired to its ``SyncServer``; a side facing another
    turntable's side is wired to that side's ``<SIDE>_SERVER`` (so both turntables of a link
    can drive handovers across it).
    """
    plan = []
    for turntable, sides in topology.layout.items():
        for side in SIDES:
            neighbour = sides.get(side)
            if neighbour is None:
                continue
            machine, _, other_side = neighbour.partition("/")
            remote = server_capability_id(Side(other_side)) if other_side else SYNC_SERVER_ID
            plan.append(PlannedWire(turntable, client_capability_id(side), machine, remote))
    return plan
