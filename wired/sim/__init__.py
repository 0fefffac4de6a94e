"""The simulated production cell: the paper's lab cell as real OPC UA servers on loopback.

Built on the vendor SDK (``wired.actor``) only, as a machine vendor would. Machines hand
pallets to each other through the pallet-sync capability, so a missing or wrong wire
visibly stops production and a correct one starts it::

    async with start_cell() as cell:               # default topology, ephemeral ports
        for planned in cell.plan():                # the correct wiring
            ...                                    # SetWiring(cell.wire_arguments(planned))
        await cell.wait_until(lambda: cell.counters().finished > 0, within=10)

See docs/simulator.md. ``python -m wired.sim`` runs a cell and prints its status.
"""

from wired.sim.cell import Counters, SimulatedCell, WiringAddress, start_cell
from wired.sim.faults import Malformation
from wired.sim.incidents import Incident, IncidentKind
from wired.sim.protocol import SYNC, SYNC_SERVER_ID, SYNC_TYPE_URI, HandoverState, Side
from wired.sim.right_wiring import PlannedWire, correct_wiring
from wired.sim.sides import SideCondition
from wired.sim.topology import Timing, Topology, TopologyError, default_topology_path, load_topology
from wired.sim.wiring import apply_plan

__all__ = [
    "SYNC",
    "SYNC_SERVER_ID",
    "SYNC_TYPE_URI",
    "Counters",
    "HandoverState",
    "Incident",
    "IncidentKind",
    "Malformation",
    "PlannedWire",
    "Side",
    "SideCondition",
    "SimulatedCell",
    "Timing",
    "Topology",
    "TopologyError",
    "WiringAddress",
    "apply_plan",
    "correct_wiring",
    "default_topology_path",
    "load_topology",
    "start_cell",
]
