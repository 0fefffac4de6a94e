"""The paper's moments of change, live: replace, add, move, re-variant, maintain a machine.

Each scenario starts from a cell that produces, wired by the daemon from a spec file. It
then changes the cell as people on the shop floor would (``SimulatedCell.replace`` and friends),
edits the spec as the engineer would, and waits for pallets through the changed part while
it counts the pallets of the untouched paths. ``run_scenario`` (``wired sim scenario
NAME``, ``wired demo --scenario NAME``) starts the cell and ``wired run`` as a process and
narrates; the e2e tests run the same ``Scenario.change`` against their own daemon.

The simulator never imports the daemon: it is started as a program, as people start it.
"""

from __future__ import annotations

import asyncio
import sys
import tempfile
import time
import urllib.request
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

from wired.sim import changes
from wired.sim.cell import SimulatedCell, start_cell
from wired.sim.processes import free_port, stop_process
from wired.sim.topology import Timing, Topology, default_topology_path, load_topology

Say = Callable[[str], None]


class SpecFile:
    """The desired-state file an engineer edits: servers and wires, written whole each time."""

    def __init__(self, path: Path, cell: SimulatedCell, *, resync: str = "30s") -> None:
        self.path = path
        self.cell = cell
        self.resync = resync
        self.compatibility: dict[str, list[str]] = {}
        self.wires: dict[str, str] = {}
        for planned in cell.plan():
            required = f"{planned.turntable}/{planned.local_capability_id}"
            self.wires[required] = f"{planned.remote_machine}/{planned.remote_capability_id}"

    def text(self) -> str:
        """The spec: every machine of the cell now, the wires, the declared compatibility."""
        lines = ["apiVersion: wired/v1", "kind: WiringSpec", "metadata: {name: scenario}"]
        lines.append("servers:")
        for machine in self.cell.machines:
            lines.append(f'  {machine}: {{endpoint: "{self.cell.endpoint(machine)}"}}')
        lines.append("wires:" if self.wires else "wires: []")
        lines += [f"  - {{required: {r}, provided: {p}}}" for r, p in self.wires.items()]
        if self.compatibility:
            lines.append("compatibility:")
            for type_uri, others in self.compatibility.items():
                lines.append(f"  - {{type: {type_uri}, compatibleWith: [{', '.join(others)}]}}")
        lines.append(f"policy: {{prune: true, resync: {self.resync}}}")
        return "\n".join(lines) + "\n"

    def write(self) -> None:
        """Replace the file in one step (the daemon's watcher never sees half a file)."""
        temporary = self.path.with_suffix(".tmp")
        temporary.write_text(self.text(), encoding="utf-8")
        temporary.replace(self.path)

    def rewire_as_the_cell_stands(self) -> None:
        """Every turntable side wired to what stands there now (the engineer's edit)."""
        self.wires = {}
        for planned in self.cell.plan():
            required = f"{planned.turntable}/{planned.local_capability_id}"
            self.wires[required] = f"{planned.remote_machine}/{planned.remote_capability_id}"


@dataclass
class ScenarioOutcome:
    """What a scenario measured."""

    through: tuple[str, ...]
    """The plotters the change is about: production must resume through them."""
    changed_at: float = 0.0
    """Monotonic time of the last change (the cell's or the spec's, whichever came last)."""
    first_at: float | None = None
    """When the first pallet finished through ``through`` after the change."""
    untouched: dict[str, int] = field(default_factory=dict)
    """Pallets finished meanwhile on the untouched plotters."""
    ok: bool = True
    notes: list[str] = field(default_factory=list)

    @property
    def seconds(self) -> float | None:
        """From the last change to the first pallet through the changed part."""
        return None if self.first_at is None else self.first_at - self.changed_at


Change = Callable[[SimulatedCell, SpecFile, Say], Awaitable[ScenarioOutcome]]


@dataclass(frozen=True)
class Scenario:
    """One moment of change."""

    name: str
    summary: str
    change: Change
    topology: Callable[[Topology], Topology] = lambda topology: topology


def finished(cell: SimulatedCell, plotter: str) -> int:
    """Pallets finished through ``plotter``."""
    return cell.counters().finished_per_plotter.get(plotter, 0)


async def through(
    cell: SimulatedCell, outcome: ScenarioOutcome, *, within: float, say: Say, each: bool = True
) -> ScenarioOutcome:
    """Wait for pallets through ``outcome.through`` (each of them, or any), counting the rest."""
    base = {p: finished(cell, p) for p in cell.counters().finished_per_plotter}
    others = [p for p in cell.topology.plotter_order if p not in outcome.through]

    def done() -> bool:
        gained = [finished(cell, p) > base.get(p, 0) for p in outcome.through]
        return all(gained) if each else any(gained)

    outcome.ok &= await cell.wait_until(done, within=within)
    outcome.first_at = time.monotonic() if outcome.ok else None
    outcome.untouched = {p: finished(cell, p) - base.get(p, 0) for p in others}
    if outcome.ok:
        say(f"through {', '.join(outcome.through)} after {outcome.seconds:.1f} s")
    else:
        say(f"NOTHING through {', '.join(outcome.through)} within {within:.0f} s")
    return outcome


async def _replace_plotter(cell: SimulatedCell, spec: SpecFile, say: Say) -> ScenarioOutcome:
    say("plotter2 is replaced by a new plotter5 at turntable1/SOUTH (new id, new endpoint).")
    await cell.replace("plotter2", "plotter5")
    say("The engineer edits the spec: plotter5 instead of plotter2.")
    spec.wires["turntable1/SOUTH_CLIENT"] = "plotter5/SyncServer"
    spec.write()
    outcome = ScenarioOutcome(("plotter5",), changed_at=time.monotonic())
    return await through(cell, outcome, within=25, say=say)


async def _add_turntable(cell: SimulatedCell, spec: SpecFile, say: Say) -> ScenarioOutcome:
    say("plotter2 leaves turntable1/SOUTH; turntable3 stands there with plotter5 and plotter6.")
    await cell.remove("plotter2")
    await cell.add("turntable3", "turntable", sides={"NORTH": "turntable1/SOUTH"})
    await cell.add("plotter5", "plotter", at="turntable3/WEST")
    await cell.add("plotter6", "plotter", at="turntable3/EAST")
    say("The engineer edits the spec: turntable3 and its plotters, wired where they stand.")
    spec.rewire_as_the_cell_stands()
    spec.write()
    outcome = ScenarioOutcome(("plotter5", "plotter6"), changed_at=time.monotonic())
    return await through(cell, outcome, within=25, say=say)


def _without_plotter4(topology: Topology) -> Topology:
    """The default cell with turntable2/SOUTH free, to move a plotter to."""
    return changes.removed(topology, "plotter4")


async def _move_plotter(cell: SimulatedCell, spec: SpecFile, say: Say) -> ScenarioOutcome:
    say("plotter2 is carried from turntable1/SOUTH to the free turntable2/SOUTH.")
    await cell.move("plotter2", "turntable2/SOUTH")
    say("The engineer edits the spec: turntable2/SOUTH wired to plotter2, turntable1/SOUTH free.")
    del spec.wires["turntable1/SOUTH_CLIENT"]
    spec.wires["turntable2/SOUTH_CLIENT"] = "plotter2/SyncServer"
    spec.write()
    outcome = ScenarioOutcome(("plotter2",), changed_at=time.monotonic())
    return await through(cell, outcome, within=25, say=say)


async def _variant_change(cell: SimulatedCell, spec: SpecFile, say: Say) -> ScenarioOutcome:
    say("plotter3 gets a new head: its sync capability is now pallet-sync:2.")
    await cell.change_variant("plotter3", "pallet-sync:2")
    say(
        "Its published type (wired/actor/types) declares it compatible with pallet-sync:1:"
        " the daemon sees no mismatch, and the spec needs no edit."
    )
    outcome = ScenarioOutcome(("plotter3",), changed_at=time.monotonic())
    return await through(cell, outcome, within=25, say=say)


async def _maintenance(cell: SimulatedCell, spec: SpecFile, say: Say) -> ScenarioOutcome:
    say("plotter2 goes for maintenance: its wire leaves the spec, then it is switched off.")
    wire = spec.wires.pop("turntable1/SOUTH_CLIENT")
    spec.write()
    await cell.wait_until(lambda: cell.side("turntable1", "SOUTH").wire is None, within=15)
    await asyncio.sleep(1.0)  # a pallet already on its way to plotter2 comes back
    await cell.stop_machine("plotter2")
    await asyncio.sleep(2.0)
    say("plotter2 is back: switched on, its wire back in the spec.")
    await cell.start_machine("plotter2")
    spec.wires["turntable1/SOUTH_CLIENT"] = wire
    spec.write()
    outcome = ScenarioOutcome(("plotter2",), changed_at=time.monotonic())
    return await through(cell, outcome, within=25, say=say)


SCENARIOS: dict[str, Scenario] = {
    s.name: s
    for s in (
        Scenario("replace-plotter", "plotter2 replaced by a new plotter5", _replace_plotter),
        Scenario("add-turntable", "turntable3 with two plotters", _add_turntable),
        Scenario("move-plotter", "plotter2 moved", _move_plotter, _without_plotter4),
        Scenario("variant-change", "plotter3 becomes pallet-sync:2", _variant_change),
        Scenario("maintenance", "plotter2 out and back", _maintenance),
    )
}

SCENARIO_TIMING = Timing(
    transfer=0.03, rotate=0.03, plot=0.15, feed=0.03, count=0.02, poll=0.03, retry=0.4
)


# ---------------------------------------------------------------------------- running one


@dataclass
class Measured:
    """One scenario's run: what ``report`` says and ``bench/scenarios.py`` tabulates."""

    name: str
    outcome: ScenarioOutcome
    calls: int | None
    """The daemon's successful wiring calls from the change on (commissioning not counted)."""
    conflicts: int
    lost: int
    """Pallets no record knows, plus records of pallets that are elsewhere."""
    scrapped: int

    @property
    def ok(self) -> bool:
        """Production resumed through the changed part, no conflict, nothing lost."""
        return self.outcome.ok and self.conflicts == 0 and self.lost == 0


Hold = Callable[[int], Awaitable[None]]
"""Called with the daemon's port once the scenario is measured, before anything stops."""


async def measure(name: str, *, say: Say, hold: Hold | None = None) -> Measured:
    """Start a cell (ephemeral ports) and ``wired run`` as a process, run one scenario."""
    scenario = SCENARIOS[name]
    topology = scenario.topology(load_topology(default_topology_path()))
    with tempfile.TemporaryDirectory(prefix="wired-scenario-") as folder:
        workdir = Path(folder)
        async with start_cell(topology, timing=SCENARIO_TIMING, state_dir=workdir) as cell:
            spec = SpecFile(workdir / "spec.yaml", cell, resync="5s")
            spec.write()
            port = free_port()
            say(
                f"Cell up ({len(cell.machines)} machines); wired run, its live wiring page"
                f" on http://127.0.0.1:{port}/"
            )
            daemon = await asyncio.create_subprocess_exec(
                sys.executable, "-m", "wired.cli", "run", str(spec.path), "--port", str(port),
                "--log-format", "console", stdin=asyncio.subprocess.DEVNULL,
            )  # fmt: skip
            try:
                ok = await cell.wait_until(lambda: cell.counters().finished >= 4, within=40)
                production(cell, say, "before the change")
                before = wiring_calls(port)
                outcome = await scenario.change(cell, spec, say)
                outcome.ok &= ok
                production(cell, say, "after the change")
                after = wiring_calls(port)
                calls = after - before if after is not None and before is not None else None
                outcome.ok &= await cell.wait_until(lambda: healthy(cell), within=5)
                measured = Measured(
                    name,
                    outcome,
                    calls,
                    cell.conflicts,
                    len(cell.unaccounted()) + len(cell.ghosts()),
                    len(cell.scrapped),
                )
                say(report(measured))
                if hold is not None:
                    await hold(port)
            finally:
                await stop_process(daemon)
    return measured


async def run_scenario(name: str, *, keep_running: bool = False, out: TextIO | None = None) -> int:
    """Run one scenario and narrate it; 0 if it held (``wired sim scenario NAME``).

    ``keep_running``: leave cell and daemon up afterwards (until cancelled, e.g. Ctrl-C).
    """
    stream = out or sys.stdout
    start = time.monotonic()

    def say(text: str) -> None:
        print(f"[{name} {time.monotonic() - start:5.1f}s] {text}", file=stream, flush=True)

    async def forever(port: int) -> None:
        say(f"Cell and daemon keep running (http://127.0.0.1:{port}/); Ctrl-C stops both.")
        await asyncio.Event().wait()

    measured = await measure(name, say=say, hold=forever if keep_running else None)
    return 0 if measured.ok else 1


def healthy(cell: SimulatedCell) -> bool:
    """No pallet lost or ghosted, no conflict."""
    return not cell.unaccounted() and not cell.ghosts() and cell.conflicts == 0


def production(cell: SimulatedCell, say: Say, when: str) -> None:
    """One line of production counts."""
    c = cell.counters()
    per = ", ".join(f"{p} {n}" for p, n in c.finished_per_plotter.items())
    say(f"production {when}: {c.finished} finished ({per}), {c.in_flight} in flight")


def report(measured: Measured) -> str:
    """The measured line: time to the first pallet, untouched paths, calls, conflicts, lost."""
    outcome = measured.outcome
    seconds = f"{outcome.seconds:.1f} s" if outcome.seconds is not None else "never"
    meanwhile = sum(outcome.untouched.values())
    calls = measured.calls if measured.calls is not None else "?"
    return (
        f"first pallet through {', '.join(outcome.through)}: {seconds} after the last change;"
        f" {meanwhile} pallets meanwhile on the untouched paths; wiring calls for the change"
        f" {calls}; conflicts {measured.conflicts}; lost {measured.lost};"
        f" scrapped {measured.scrapped}"
    )


def wiring_calls(port: int) -> int | None:
    """Successful SetWiring/ClearWiring calls so far, from the daemon's /metrics."""
    try:
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/metrics", timeout=5) as response:
            text = response.read().decode()
    except OSError:
        return None
    return int(
        sum(
            float(line.rsplit(" ", 1)[1])
            for line in text.splitlines()
            if line.startswith("wired_wiring_calls_total{") and 'result="ok"' in line
        )
    )
