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
import logging
import tempfile
import time
from collections.abc import AsyncIterator, Callable, Sequence
from contextlib import asynccontextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from wired.actor import Wire, WiringDelay
from wired.actor.calls import CallRecord
from wired.sim import changes, faults
from wired.sim.incidents import Incident, IncidentKind, IncidentLog
from wired.sim.machine import Machine
from wired.sim.physics import Physics
from wired.sim.plotter import Plotter
from wired.sim.protocol import SYNC_SERVER_ID, Side, sync_type_uri
from wired.sim.registration import Registrar
from wired.sim.right_wiring import PlannedWire, correct_wiring
from wired.sim.routing import Layout, WiredSide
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
)
from wired.sim.topology import Machine as TopologyMachine
from wired.sim.transport import Network, Transport
from wired.sim.turntable import Turntable

log = logging.getLogger(__name__)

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
    scrapped: int = 0
    """Pallets taken out of the cell with a machine that held them (each with a reason)."""


@dataclass(frozen=True, slots=True)
class Scrapped:
    """A pallet taken out of the cell: never silently lost."""

    pallet: str
    machine: str
    reason: str


@dataclass(frozen=True, slots=True)
class WiringAddress:
    """What a plain OPC UA client needs to call a turntable's SetWiring and ClearWiring."""

    url: str
    object_id: str
    set_wiring_id: str
    clear_wiring_id: str


class SimulatedCell:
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
        discovery: Sequence[str] = (),
    ) -> None:
        self.topology = topology
        self.security = security
        self.discovery = tuple(discovery)
        """The discovery servers (LDS) every machine registers with while it runs."""
        self.physics = Physics(Layout.of(topology.layout))
        self.incident_log = IncidentLog()
        self.machines: dict[str, Machine] = {}
        self.runners: dict[str, Runner] = {}
        self.scrapped: list[Scrapped] = []
        self._group: asyncio.TaskGroup | None = None
        self._state_dir, self._ports, self._proxies = state_dir, ports, proxies
        self._factory = factory
        self._changing = asyncio.Lock()
        self.transport = Transport(self._network)
        for spec in topology.machines:
            self._install(spec)

    def _install(self, spec: TopologyMachine) -> None:
        """Build a machine of the topology and its runner (not started)."""
        if self._ports == "fixed" and spec.port is None:
            raise ValueError(f"{spec.id} has no port in the topology (needed for fixed ports)")
        machine = self._machine(spec.id, spec.kind)
        security = self.security.machine(spec.id) if self.security else None
        machine.sync_type = sync_type_uri(spec.sync)
        self.machines[spec.id] = machine
        self.runners[spec.id] = Runner(
            machine,
            host=self.topology.host,
            port=spec.port if self._ports == "fixed" and spec.port is not None else 0,
            state_dir=self._state_dir / spec.id,
            proxy=self._proxies,
            factory=self._factory,
            check_timeout=self.topology.timing.call_timeout,
            security=security,
            registrar=Registrar(self.discovery, security=security) if self.discovery else None,
        )

    def _machine(self, machine_id: str, kind: Kind) -> Machine:
        timing, physics, incidents = self.topology.timing, self.physics, self.incident_log
        if kind is Kind.INPUT_STATION:
            return InputStation(
                machine_id=machine_id,
                timing=timing,
                physics=physics,
                incidents=incidents,
                transport=self.transport,
                order=self.topology.plotter_order,
            )
        if kind is Kind.TURNTABLE:
            return Turntable(
                machine_id=machine_id,
                timing=timing,
                physics=physics,
                incidents=incidents,
                transport=self.transport,
            )
        made: type[Plotter | OutputStation] = Plotter if kind is Kind.PLOTTER else OutputStation
        return made(machine_id=machine_id, timing=timing, physics=physics, incidents=incidents)

    def _network(self) -> Network:
        """What the transport system sees now: the turntables' checked wires, occupied sides."""
        by_endpoint = {runner.endpoint: machine_id for machine_id, runner in self.runners.items()}
        wired: list[WiredSide] = []
        turntables: list[str] = []
        outputs: list[str] = []
        for machine_id, machine in self.machines.items():
            if isinstance(machine, OutputStation):
                outputs.append(machine_id)
            if not isinstance(machine, Turntable):
                continue
            turntables.append(machine_id)
            for side, worker in machine.sides.items():
                active = worker.wire
                if active is None or active.remote is None:
                    continue
                remote = by_endpoint.get(active.wire.remote_endpoint.rstrip("/"))
                if remote is not None:
                    wired.append(
                        WiredSide(machine_id, side, remote, active.wire.remote_capability_id)
                    )
        occupied = frozenset(at for at in self.physics.layout.facing_map if "/" in at)
        return Network(
            wired=wired,
            turntables=frozenset(turntables),
            occupied=occupied,
            plotters=self.topology.plotter_order,
            outputs=outputs,
        )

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

    async def move_machine(self, machine_id: str) -> str:
        """Switch one machine off and on again at a new port; its new endpoint (the old
        one answers no more: only discovery servers know where it went)."""
        await self.runners[machine_id].move()
        return self.runners[machine_id].endpoint

    async def restart_machine(self, machine_id: str, *, forget_wirings: bool = False) -> None:
        """Stop and start one machine; with ``forget_wirings`` it comes back as a new one."""
        await self.stop_machine(machine_id, forget_wirings=forget_wirings)
        await self.start_machine(machine_id)

    # ------------------------------------------------------------------ a live topology

    async def change(self, topology: Topology) -> changes.Diff:
        """Make the running cell what ``topology`` says, as people on the shop floor would.

        Removed machines are switched off and taken away: a pallet one of them held is
        counted as scrapped (``scrapped``, a ``scrapped`` incident), never silently lost. A
        moved station or plotter is switched off, carried (its pallet with it) and switched
        on where it now stands; a machine of another variant restarts with its new type.
        Added machines start (turntables last). Who stands where changes at once (physics),
        wires do not: that is the daemon's job. The cell's timing stays as it is.
        """
        async with self._changing:
            new = topology.model_copy(update={"timing": self.topology.timing})
            found = changes.diff(self.topology, new)
            stopping = [*found.removed, *found.restarted]
            await self._switch(stopping, on=False)
            for machine_id in found.removed:
                self._take_away(machine_id)
            self.topology = new
            self.physics.layout = Layout.of(new.layout)
            for machine_id in found.restarted:
                machine = self.machines[machine_id]
                machine.sync_type = sync_type_uri(new.machine(machine_id).sync)
                if machine_id in found.moved and isinstance(machine, Plotter):
                    machine.handover.held_by = None  # the turntable it was engaged with is not here
                    await machine.handover.reset()  # a READY that came in as it was switched off
            for machine_id in found.added:
                self._install(new.machine(machine_id))
            for machine in self.machines.values():
                if isinstance(machine, InputStation):
                    machine.order = new.plotter_order
            await self._switch([*found.added, *found.restarted], on=True)
            for line in found.lines(new):
                log.info("%s: %s", new.name, line)
            return found

    async def _switch(self, machine_ids: list[str], *, on: bool) -> None:
        """Switch machines on (turntables last) or off (turntables first), a batch at a time."""
        turntables = [i for i in machine_ids if self.machines[i].kind is Kind.TURNTABLE]
        others = [i for i in machine_ids if i not in turntables]
        for batch in (others, turntables) if on else (turntables, others):
            async with asyncio.TaskGroup() as switching:
                for machine_id in batch:
                    if on:
                        switching.create_task(self.start_machine(machine_id))
                    else:
                        switching.create_task(self.stop_machine(machine_id, forget_wirings=True))

    def _take_away(self, machine_id: str) -> None:
        for pallet, at in self.physics.pallets().items():
            if at == machine_id:
                reason = f"taken out of the cell with {machine_id}"
                self.physics.scrap(pallet, at)
                self.scrapped.append(Scrapped(pallet, machine_id, reason))
                self.incident_log.report(IncidentKind.SCRAPPED, machine_id, pallet, reason)
        del self.machines[machine_id]
        del self.runners[machine_id]

    async def add(
        self,
        machine_id: str,
        kind: Kind | str,
        *,
        at: str | None = None,
        sides: dict[str, str] | None = None,
        port: int | None = None,
        sync: str = "pallet-sync:1",
    ) -> changes.Diff:
        """Add a machine: a station or plotter ``at`` a free side, or a turntable whose
        ``sides`` face other turntables' free sides (``{"NORTH": "turntable1/SOUTH"}``)."""
        new = changes.added(
            self.topology, machine_id, Kind(kind), at=at, sides=sides, port=port, sync=sync
        )
        return await self.change(new)

    async def remove(self, machine_id: str) -> changes.Diff:
        """Take a machine out of the cell (a pallet on it is scrapped, with the reason)."""
        return await self.change(changes.removed(self.topology, machine_id))

    async def replace(
        self, old_id: str, new_id: str, *, port: int | None = None, sync: str | None = None
    ) -> changes.Diff:
        """Put a new machine (new id, new endpoint, same or newer type) where ``old_id`` stood."""
        return await self.change(
            changes.replaced(self.topology, old_id, new_id, port=port, sync=sync)
        )

    async def move(self, machine_id: str, to: str) -> changes.Diff:
        """Carry a station or plotter to the free side ``to`` (``turntable2/SOUTH``)."""
        return await self.change(changes.moved(self.topology, machine_id, to))

    async def change_variant(self, machine_id: str, sync: str) -> changes.Diff:
        """Give a machine another variant: its sync capability's type (``pallet-sync:2``)."""
        return await self.change(changes.with_variant(self.topology, machine_id, sync))

    # ------------------------------------------------------------------ addresses

    def endpoint(self, machine_id: str) -> str:
        """The machine's opc.tcp URL."""
        return self.runners[machine_id].endpoint

    def capability_node_id(self, machine_id: str, capability_id: str = SYNC_SERVER_ID) -> str:
        """The NodeId (as a string) of one of the machine's capabilities."""
        return self.machines[machine_id].capabilities[capability_id].node_id

    async def wiring(self, turntable_id: str) -> WiringAddress:
        """The turntable's Wiring endpoint: URL and NodeIds of SetWiring and ClearWiring."""
        runner = self.runners[turntable_id]
        assert runner.server is not None, f"{turntable_id} is not running"
        capability = self.machines[turntable_id].capabilities["Wiring"]
        node = runner.server.get_node(capability.node_id)
        methods = {
            d.BrowseName.Name: d.NodeId.to_string() for d in await node.get_children_descriptions()
        }
        return WiringAddress(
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

    def slow_wiring(self, machine_id: str, seconds: float | None) -> WiringDelay:
        """Make the machine's Wiring calls answer ``seconds`` late (None: hang; 0: normal).

        Only SetWiring and ClearWiring wait; the server answers everything else at once. The
        setting lasts across restarts; a hung call answers BadShutdown when the machine
        stops. Returns the delay, whose ``entered`` event is set when a call is held.
        """
        delay = self.runners[machine_id].wiring_delay
        delay.set(seconds)
        return delay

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
            scrapped=len(self.scrapped),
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

    def calls(self) -> list[tuple[str, CallRecord]]:
        """Every Wiring call the machines received (machine id, record), in time order."""
        found = [(m, record) for m, runner in self.runners.items() for record in runner.calls]
        return sorted(found, key=lambda item: item[1].at)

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
    discovery: Sequence[str] = (),
) -> AsyncIterator[SimulatedCell]:
    """Start every machine of ``topology`` (default: the paper's cell), yield, stop them all.

    ``ports``: "ephemeral" (the OS picks; tests) or "fixed" (the topology's ports).
    ``state_dir``: where machines persist their wirings (a temporary folder when None).
    ``timing``: replaces the topology's timing. ``proxies``: False saves a socket per
    machine but disables latency injection. ``factory``: share one between cells of a process.
    ``security``: the secured variant (wired/sim/security.py); None: unsecured, anonymous.
    ``discovery``: OPC UA discovery servers each machine registers with while it runs
    (wired/sim/registration.py).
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
        cell = SimulatedCell(
            topology,
            state_dir=state_dir,
            ports=ports,
            proxies=proxies,
            factory=factory or ServerFactory(),
            security=security,
            discovery=discovery,
        )
        async with asyncio.TaskGroup() as group:
            try:
                await cell._start(group)
                yield cell
            finally:
                await cell.close()
