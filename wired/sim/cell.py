"""A running simulated cell: start it, watch production, inject faults, stop it.

    async with start_cell() as cell:                    # the default topology, ports 0
        await cell.wire_correctly()                     # or SetWiring with any client
        await cell.wait_until(lambda: cell.counters().finished >= 3, within=10)

Every machine is its own asyncua server behind a small TCP proxy (its public endpoint, so
that latency can be added and restarts keep the URL). The cell starts without wires.
"""

from __future__ import annotations

import asyncio
import contextlib
import tempfile
import time
from collections.abc import AsyncIterator, Callable
from contextlib import asynccontextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from wired.actor import Wire
from wired.sim import faults
from wired.sim.incidents import Incident, IncidentKind, IncidentLog
from wired.sim.machine import Machine
from wired.sim.physics import Physics
from wired.sim.plan import PlannedWire, correct_wiring
from wired.sim.plotter import Plotter
from wired.sim.protocol import SYNC_SERVER_ID, Leg, Side
from wired.sim.routing import Layout
from wired.sim.runner import Runner, ServerFactory
from wired.sim.security import CellSecurity
from wired.sim.sides import SideWorker
from wired.sim.stations import InputStation, OutputStation
from wired.sim.status import CellView, MachineView, SideView
from wired.sim.topology import (
    Kind,
    Timing,
    Topology,
    default_topology_path,
    load_topology,
    pallet_routes_of,
)
from wired.sim.turntable import Turntable

PortMode = Literal["ephemeral", "fixed"]


@dataclass(frozen=True, slots=True)
class Counters:
    """Production so far."""

    started: int
    """Pallets the input stations handed out."""
    in_flight: int
    """Pallets in the cell, past the input stations and not yet counted out."""
    finished: int
    """Drawn pallets the output stations counted."""
    rejected: int
    """Blank pallets that reached an output station."""
    finished_per_plotter: dict[str, int]
    started_per_plotter: dict[str, int]


@dataclass(frozen=True, slots=True)
class WiringEndpoint:
    """What a plain OPC UA client needs to call a turntable's SetWiring and ClearWiring."""

    url: str
    object_id: str
    set_wiring_id: str
    clear_wiring_id: str


class Cell:
    """The machines of one topology, their servers, and the world they share."""

    def __init__(
        self,
        topology: Topology,
        *,
        state_dir: Path,
        ports: PortMode,
        proxies: bool,
        factory: ServerFactory,
        security: CellSecurity | None = None,
    ) -> None:
        self.topology = topology
        self.security = security
        self.physics = Physics(Layout.of(topology.layout))
        self.incident_log = IncidentLog()
        self.machines: dict[str, Machine] = {}
        self.runners: dict[str, Runner] = {}
        self._group: asyncio.TaskGroup | None = None
        routes = pallet_routes_of(topology)
        for spec in topology.machines:
            machine = self._machine(spec.id, spec.kind, routes)
            if ports == "fixed" and spec.port is None:
                raise ValueError(f"{spec.id} has no port in the topology (needed for fixed ports)")
            self.machines[spec.id] = machine
            self.runners[spec.id] = Runner(
                machine,
                host=topology.host,
                port=spec.port if ports == "fixed" and spec.port is not None else 0,
                state_dir=state_dir / spec.id,
                proxy=proxies,
                factory=factory,
                check_timeout=topology.timing.call_timeout,
                security=security.machine(spec.id) if security else None,
            )

    def _machine(
        self, machine_id: str, kind: Kind, routes: dict[tuple[str, str], tuple[Leg, ...]]
    ) -> Machine:
        timing, physics, incidents = self.topology.timing, self.physics, self.incident_log
        if kind is Kind.INPUT_STATION:
            order = self.topology.plotter_order
            return InputStation(
                machine_id=machine_id,
                timing=timing,
                physics=physics,
                incidents=incidents,
                routes={plotter: routes[(machine_id, plotter)] for plotter in order},
                order=order,
            )
        made: type[Plotter | Turntable | OutputStation] = OutputStation
        if kind is Kind.PLOTTER:
            made = Plotter
        elif kind is Kind.TURNTABLE:
            made = Turntable
        return made(machine_id=machine_id, timing=timing, physics=physics, incidents=incidents)

    # ------------------------------------------------------------------ lifecycle

    async def _start(self, group: asyncio.TaskGroup) -> None:
        self._group = group
        # Turntables last: restoring their persisted wires checks the machines they name.
        for batch in (self._turntables(False), self._turntables(True)):
            async with asyncio.TaskGroup() as starting:
                for machine_id in batch:
                    starting.create_task(self.runners[machine_id].start(group))

    async def close(self) -> None:
        """Switch every machine off: the turntables, then all the others, each batch at once.

        Turntables first, so that their links close while the machines they talk to still
        answer (quicker, and no goodbye fails).
        """
        for batch in (self._turntables(True), self._turntables(False)):
            async with asyncio.TaskGroup() as stopping:
                for machine_id in batch:
                    stopping.create_task(self.runners[machine_id].stop())

    def _turntables(self, wanted: bool) -> list[str]:
        return [i for i, m in self.machines.items() if (m.kind is Kind.TURNTABLE) is wanted]

    async def stop_machine(self, machine_id: str, *, forget_wirings: bool = False) -> None:
        """Switch one machine off; ``forget_wirings`` deletes its stored wirings too."""
        await self.runners[machine_id].stop(forget_wirings=forget_wirings)

    async def start_machine(self, machine_id: str) -> None:
        """Switch a stopped machine on again, on the same endpoint, restoring stored wirings."""
        assert self._group is not None, "the cell is not running"
        await self.runners[machine_id].start(self._group)

    async def restart_machine(self, machine_id: str, *, forget_wirings: bool = False) -> None:
        """Stop and start one machine; with ``forget_wirings`` it comes back as a new one."""
        await self.stop_machine(machine_id, forget_wirings=forget_wirings)
        await self.start_machine(machine_id)

    # ------------------------------------------------------------------ addresses

    def endpoint(self, machine_id: str) -> str:
        """The machine's opc.tcp URL."""
        return self.runners[machine_id].endpoint

    def capability_node_id(self, machine_id: str, capability_id: str = SYNC_SERVER_ID) -> str:
        """The NodeId (as a string) of one of the machine's capabilities."""
        return self.machines[machine_id].capabilities[capability_id].node_id

    async def wiring(self, turntable_id: str) -> WiringEndpoint:
        """The turntable's Wiring endpoint: URL and NodeIds of SetWiring and ClearWiring."""
        runner = self.runners[turntable_id]
        assert runner.server is not None, f"{turntable_id} is not running"
        capability = self.machines[turntable_id].capabilities["Wiring"]
        node = runner.server.get_node(capability.node_id)
        methods = {
            d.BrowseName.Name: d.NodeId.to_string() for d in await node.get_children_descriptions()
        }
        return WiringEndpoint(
            runner.endpoint, capability.node_id, methods["SetWiring"], methods["ClearWiring"]
        )

    def plan(self) -> list[PlannedWire]:
        """The correct wiring of this cell."""
        return correct_wiring(self.topology)

    def wire_arguments(self, planned: PlannedWire) -> list[str]:
        """SetWiring's five arguments for one planned wire."""
        remote = self.machines[planned.remote_machine].capabilities[planned.remote_capability_id]
        return [
            planned.local_capability_id,
            planned.remote_capability_id,
            self.endpoint(planned.remote_machine),
            remote.node_id,
            remote.role or "",
        ]

    # ------------------------------------------------------------------ wires, behind the daemon

    async def set_wire(self, planned: PlannedWire) -> None:
        """Wire one turntable capability in-process (the same checks as SetWiring)."""
        sdk = self.runners[planned.turntable].sdk
        assert sdk is not None, f"{planned.turntable} is not running"
        _, remote_id, endpoint, node_id, role = self.wire_arguments(planned)
        await sdk.set_wiring(planned.local_capability_id, Wire(remote_id, endpoint, node_id, role))

    async def clear_wire(self, turntable_id: str, capability_id: str) -> None:
        """Remove every wire of one turntable capability in-process."""
        sdk = self.runners[turntable_id].sdk
        assert sdk is not None, f"{turntable_id} is not running"
        await sdk.clear_wiring(capability_id)

    async def wire_correctly(self) -> None:
        """Apply the whole correct plan in-process."""
        for planned in self.plan():
            await self.set_wire(planned)

    # ------------------------------------------------------------------ other faults

    def set_latency(self, machine_id: str, seconds: float) -> None:
        """Delay every response of one machine by ``seconds`` (0 to stop)."""
        self.runners[machine_id].set_latency(seconds)

    async def malform(
        self,
        machine_id: str,
        malformation: faults.Malformation,
        *,
        capability_id: str | None = None,
        in_place: bool = False,
    ) -> str:
        """Make the machine's server expose a malformed capability; return its NodeId.

        By default a second, broken capability appears beside ``capability_id`` (the
        machine's sync capability; a turntable's ``NORTH_SERVER``); ``in_place`` breaks
        that one instead. Restarting the machine repairs it.
        """
        runner = self.runners[machine_id]
        assert runner.server is not None, f"{machine_id} is not running"
        machine = self.machines[machine_id]
        if capability_id is None:
            capability_id = "NORTH_SERVER" if machine.kind is Kind.TURNTABLE else SYNC_SERVER_ID
        capability = machine.capabilities[capability_id]
        return await faults.malform(
            runner.server, capability.node_id, malformation, in_place=in_place
        )

    # ------------------------------------------------------------------ observing

    def counters(self) -> Counters:
        """Production counters, now."""
        inputs = [m for m in self.machines.values() if isinstance(m, InputStation)]
        outputs = [m for m in self.machines.values() if isinstance(m, OutputStation)]
        input_ids = {m.id for m in inputs}
        finished: dict[str, int] = dict.fromkeys(self.topology.plotter_order, 0)
        started: dict[str, int] = dict.fromkeys(self.topology.plotter_order, 0)
        for output in outputs:
            for plotter, count in output.finished_for.items():
                finished[plotter] = finished.get(plotter, 0) + count
        for station in inputs:
            for plotter, count in station.started_for.items():
                started[plotter] = started.get(plotter, 0) + count
        return Counters(
            started=sum(m.started for m in inputs),
            in_flight=sum(1 for at in self.physics.pallets().values() if at not in input_ids),
            finished=sum(m.finished_total for m in outputs),
            rejected=sum(m.rejected for m in outputs),
            finished_per_plotter=finished,
            started_per_plotter=started,
        )

    def unaccounted(self) -> dict[str, str]:
        """Pallets whose holder in the ledger has no record of them (pallet id: machine).

        Empty in a healthy cell, but for a moment during a handover (the pallet has moved,
        the consumer has not had the reply yet): a machine switched off mid-handover must
        not lose a pallet that reached it.
        """
        return {
            pallet: at
            for pallet, at in self.physics.pallets().items()
            if pallet not in self.machines[at].pallets_on_record()
        }

    def ghosts(self) -> dict[str, str]:
        """Pallet records held by a machine the ledger says does not hold them (id: machine).

        A ghost blocks its machine (it waits to hand on a pallet that is not there); a
        machine switched off mid-handover must drop the record of a pallet that left.
        """
        where = self.physics.pallets()
        return {
            pallet: machine_id
            for machine_id, machine in self.machines.items()
            for pallet in machine.pallets_on_record()
            if where.get(pallet) != machine_id
        }

    def incidents(self, kind: IncidentKind | None = None) -> list[Incident]:
        """The incidents so far (of one kind), oldest first; repeats are aggregated."""
        return self.incident_log.incidents(kind)

    @property
    def conflicts(self) -> int:
        """How many times two consumers met in one exclusive handover."""
        return self.incident_log.total[IncidentKind.CONFLICT]

    def side(self, turntable_id: str, side: Side | str) -> SideWorker:
        """One turntable side (its ``condition``, ``detail``, ``status``, ``wire``)."""
        machine = self.machines[turntable_id]
        assert isinstance(machine, Turntable), f"{turntable_id} is not a turntable"
        return machine.sides[Side(side)]

    def view(self, *, incidents: int = 3) -> CellView:
        """A snapshot for the status display, with the ``incidents`` latest incidents."""
        by_endpoint = {runner.endpoint: machine_id for machine_id, runner in self.runners.items()}
        machines = []
        for machine_id, machine in self.machines.items():
            sides: tuple[SideView, ...] = ()
            if isinstance(machine, Turntable):
                sides = tuple(
                    SideView(side.value, _wire_name(worker, by_endpoint), worker.status)
                    for side, worker in machine.sides.items()
                )
            running = self.runners[machine_id].running
            machines.append(
                MachineView(machine_id, machine.kind.value, running, machine.status(), sides)
            )
        counters = self.counters()
        latest = sorted(self.incidents(), key=lambda i: i.last_seen)[-incidents:]
        return CellView(
            name=self.topology.name,
            machines=tuple(machines),
            started=counters.started,
            in_flight=counters.in_flight,
            finished=counters.finished,
            finished_per_plotter=counters.finished_per_plotter,
            rejected=counters.rejected,
            conflicts=self.conflicts,
            incidents=tuple(str(i) for i in latest) if incidents else (),
        )

    async def wait_until(
        self, condition: Callable[[], bool], *, within: float, interval: float = 0.05
    ) -> bool:
        """Poll ``condition`` until it holds (True) or ``within`` seconds pass (False)."""
        deadline = time.monotonic() + within
        while not condition():
            if time.monotonic() > deadline:
                return False
            await asyncio.sleep(interval)
        return True


def _wire_name(worker: SideWorker, by_endpoint: dict[str, str]) -> str:
    if worker.wire is None:
        return ""
    wire = worker.wire.wire
    machine = by_endpoint.get(wire.remote_endpoint.rstrip("/"), wire.remote_endpoint)
    return f"{machine}.{wire.remote_capability_id}"


@asynccontextmanager
async def start_cell(
    topology: Topology | Path | str | None = None,
    *,
    ports: PortMode = "ephemeral",
    state_dir: Path | None = None,
    timing: Timing | None = None,
    proxies: bool = True,
    factory: ServerFactory | None = None,
    security: CellSecurity | None = None,
) -> AsyncIterator[Cell]:
    """Start every machine of ``topology`` (default: the paper's cell), yield, stop them all.

    ``ports``: "ephemeral" (the OS picks; tests) or "fixed" (the topology's ports).
    ``state_dir``: where machines persist their wirings (a temporary folder when None).
    ``timing``: replaces the topology's timing. ``proxies``: False saves a socket per
    machine but disables latency injection. ``factory``: share one between cells of a process.
    ``security``: the secured variant (wired/sim/security.py); None: unsecured, anonymous.
    """
    if topology is None:
        topology = default_topology_path()
    if not isinstance(topology, Topology):
        topology = load_topology(topology)
    if timing is not None:
        topology = topology.model_copy(update={"timing": timing})
    with contextlib.ExitStack() as stack:
        if state_dir is None:
            state_dir = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="wired-sim-")))
        cell = Cell(
            topology,
            state_dir=state_dir,
            ports=ports,
            proxies=proxies,
            factory=factory or ServerFactory(),
            security=security,
        )
        async with asyncio.TaskGroup() as group:
            try:
                await cell._start(group)
                yield cell
            finally:
                await cell.close()
