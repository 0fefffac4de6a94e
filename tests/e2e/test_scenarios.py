"""The paper's moments of change, the daemon as a process and the cell live in-process.

Each test runs one ``wired.sim.scenarios`` scenario against ``wired run``: production
resumes through the changed part, the untouched plotters keep producing, no conflict, no
pallet lost, and the daemon says what it did.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.e2e.harness import Daemon, running_daemon
from wired.sim.cell import SimulatedCell, start_cell
from wired.sim.scenarios import (
    SCENARIO_TIMING,
    SCENARIOS,
    ScenarioOutcome,
    SpecFile,
    finished,
    healthy,
)
from wired.sim.topology import default_topology_path, load_topology

pytestmark = pytest.mark.timeout(60)


async def run(
    name: str, tmp_path: Path
) -> tuple[SimulatedCell, Daemon, ScenarioOutcome, dict[str, int]]:
    """Start the scenario's cell and daemon, produce, change; return what each plotter did."""
    scenario = SCENARIOS[name]
    topology = scenario.topology(load_topology(default_topology_path()))
    async with start_cell(topology, timing=SCENARIO_TIMING, state_dir=tmp_path / "state") as cell:
        spec = SpecFile(tmp_path / "spec.yaml", cell, resync="5s")
        spec.write()
        async with running_daemon(spec.path) as daemon:
            assert await cell.wait_until(lambda: cell.counters().finished >= 4, within=20)
            plotters = list(cell.topology.plotter_order)
            before = {p: finished(cell, p) for p in plotters}
            outcome = await scenario.change(cell, spec, lambda text: None)
            untouched = [p for p in plotters if p in cell.machines and p not in outcome.through]
            await cell.wait_until(
                lambda: all(finished(cell, p) > before[p] for p in untouched), within=10
            )
            gained = {p: finished(cell, p) - before[p] for p in untouched}
            assert await cell.wait_until(lambda: healthy(cell), within=5), (
                cell.unaccounted(),
                cell.ghosts(),
            )
            return cell, daemon, outcome, gained


def assert_produced(outcome: ScenarioOutcome, gained: dict[str, int]) -> None:
    """Through the changed part, and on every untouched path."""
    assert outcome.ok, outcome
    assert outcome.seconds is not None
    assert gained
    assert all(n > 0 for n in gained.values()), gained


def applied(daemon: Daemon, required: str) -> bool:
    """Whether the daemon reported a wire of ``required`` applied."""
    return any(required in str(event) for event in daemon.named("wire.applied"))


async def test_replace_plotter(tmp_path: Path) -> None:
    """plotter2 replaced by plotter5: the daemon wires plotter5, its pallet is accounted for."""
    cell, daemon, outcome, gained = await run("replace-plotter", tmp_path)
    assert_produced(outcome, gained)
    assert applied(daemon, "turntable1/SOUTH_CLIENT")
    assert all(s.machine == "plotter2" and s.reason for s in cell.scrapped)
    assert cell.conflicts == 0


async def test_add_turntable(tmp_path: Path) -> None:
    """turntable3 with plotter5 and plotter6 where plotter2 stood: commissioned, both produce."""
    cell, daemon, outcome, gained = await run("add-turntable", tmp_path)
    assert_produced(outcome, gained)
    for required in ("turntable3/WEST_CLIENT", "turntable3/EAST_CLIENT", "turntable3/NORTH"):
        assert applied(daemon, required), required
    assert cell.conflicts == 0


async def test_move_plotter(tmp_path: Path) -> None:
    """plotter2 carried to turntable2/SOUTH: wired there, it produces; nothing scrapped."""
    cell, daemon, outcome, gained = await run("move-plotter", tmp_path)
    assert_produced(outcome, gained)
    assert applied(daemon, "turntable2/SOUTH_CLIENT")
    assert cell.scrapped == []
    assert cell.conflicts == 0


async def test_variant_change(tmp_path: Path) -> None:
    """plotter3 as pallet-sync:2, whose published type declares pallet-sync:1 compatible:
    no type mismatch is reported, and plotter3 goes on producing."""
    cell, daemon, outcome, gained = await run("variant-change", tmp_path)
    assert_produced(outcome, gained)
    assert not any("TypeMismatch" in str(e) for e in daemon.named("drift.detected"))
    assert cell.conflicts == 0


async def test_maintenance(tmp_path: Path) -> None:
    """plotter2 unwired, switched off and back: the others go on, plotter2 produces again."""
    cell, daemon, outcome, gained = await run("maintenance", tmp_path)
    assert_produced(outcome, gained)
    assert len([e for e in daemon.named("wire.applied") if "SOUTH_CLIENT" in str(e)]) >= 2
    assert cell.conflicts == 0
