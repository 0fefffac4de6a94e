"""``wired run`` as a process against the simulated cell: the daemon's promises, end to end."""

from __future__ import annotations

import asyncio
import json
import signal
import time
from collections.abc import AsyncIterator
from pathlib import Path

import pytest

from tests.e2e.harness import WIRED, running_daemon, spec_text, wires_of
from tests.faults.support import when
from tests.waits import eventually
from wired.sim.cell import SimulatedCell, start_cell
from wired.sim.right_wiring import PlannedWire
from wired.sim.topology import Kind


@pytest.fixture
async def cell() -> AsyncIterator[SimulatedCell]:
    async with start_cell() as running:
        yield running


def wired_to(cell: SimulatedCell, turntable: str, side: str) -> str | None:
    """The machine a turntable side is wired to, as the turntable itself knows it."""
    active = cell.side(turntable, side).wire
    if active is None:
        return None
    endpoint = active.wire.remote_endpoint.rstrip("/")
    return next(m for m in cell.machines if cell.endpoint(m).rstrip("/") == endpoint)


async def produced(cell: SimulatedCell, more_than: int, *, within: float) -> bool:
    return await cell.wait_until(lambda: cell.counters().finished > more_than, within=within)


def calls_on(cell: SimulatedCell, machine: str) -> set[tuple[str, str]]:
    """The (server, capability) of every call that wiring ``machine`` from nothing makes:
    its required capabilities' wires, and its providers' listings of a turntable consumer."""
    made = {(machine, p.local_capability_id) for p in cell.plan() if p.turntable == machine}
    made |= {
        (machine, p.remote_capability_id)
        for p in cell.plan()
        if p.remote_machine == machine and cell.machines[machine].kind is Kind.TURNTABLE
    }
    return made


async def test_commissioning_from_zero_wires_to_production(
    cell: SimulatedCell, tmp_path: Path
) -> None:
    """An unwired cell produces nothing; the daemon wires it from the spec and pallets flow."""
    assert not await produced(cell, 0, within=1.5)
    spec = tmp_path / "spec.yaml"
    spec.write_text(spec_text(cell, wires_of(cell)))
    async with running_daemon(spec) as daemon:
        assert await produced(cell, 2, within=30)
        assert wired_to(cell, "turntable1", "NORTH") == "plotter1"
        document = await daemon.status()
        assert document["observedGeneration"] == 1
        await daemon.ready(within=30)
        # Eight wires and the two turntables' listings of their neighbour: ten calls, once each.
        applied = [(e["server"], e["capability"]) for e in daemon.named("wire.applied")]
        assert len(applied) == 10, applied
        assert len(set(applied)) == 10, applied
    assert cell.conflicts == 0


async def test_wire_removed_behind_the_back_is_restored(
    cell: SimulatedCell, tmp_path: Path
) -> None:
    """A wire cleared in the turntable by someone else is set again by the daemon."""
    spec = tmp_path / "spec.yaml"
    spec.write_text(spec_text(cell, wires_of(cell)))
    async with running_daemon(spec):
        assert await cell.wait_until(
            lambda: wired_to(cell, "turntable1", "NORTH") == "plotter1", within=20
        )
        await cell.clear_wire("turntable1", "NORTH_CLIENT")
        assert wired_to(cell, "turntable1", "NORTH") is None
        assert await cell.wait_until(
            lambda: wired_to(cell, "turntable1", "NORTH") == "plotter1", within=10
        )


async def test_wrong_wire_is_replaced(cell: SimulatedCell, tmp_path: Path) -> None:
    """A side wired to the wrong plotter is rewired to the one the spec names."""
    spec = tmp_path / "spec.yaml"
    spec.write_text(spec_text(cell, wires_of(cell)))
    async with running_daemon(spec):
        assert await cell.wait_until(
            lambda: wired_to(cell, "turntable2", "NORTH") == "plotter3", within=20
        )
        await cell.set_wire(PlannedWire("turntable2", "NORTH_CLIENT", "plotter1", "SyncServer"))
        assert wired_to(cell, "turntable2", "NORTH") == "plotter1"
        assert await cell.wait_until(
            lambda: wired_to(cell, "turntable2", "NORTH") == "plotter3", within=10
        )


async def test_spec_edit_rewires_live_while_other_paths_produce(
    cell: SimulatedCell, tmp_path: Path
) -> None:
    """Adding a wire to the spec file wires it without stopping the paths already producing."""
    spec = tmp_path / "spec.yaml"
    spec.write_text(spec_text(cell, wires_of(cell, omit=["turntable2/SOUTH_CLIENT"])))
    async with running_daemon(spec) as daemon:
        assert await produced(cell, 1, within=30)
        assert wired_to(cell, "turntable2", "SOUTH") is None
        before = cell.counters()
        spec.write_text(spec_text(cell, wires_of(cell)))
        assert await cell.wait_until(
            lambda: wired_to(cell, "turntable2", "SOUTH") == "plotter4", within=10
        )
        assert (await daemon.status())["observedGeneration"] == 2
        assert await produced(cell, before.finished + 2, within=30)
        assert await cell.wait_until(
            lambda: cell.counters().finished_per_plotter["plotter4"] > 0, within=30
        )


async def test_restarted_actor_that_forgot_its_wires_is_rewired(
    cell: SimulatedCell, tmp_path: Path
) -> None:
    """A turntable replaced by a blank one (no stored wires) is rewired by the daemon."""
    spec = tmp_path / "spec.yaml"
    spec.write_text(spec_text(cell, wires_of(cell)))
    async with running_daemon(spec) as daemon:
        assert await cell.wait_until(
            lambda: wired_to(cell, "turntable1", "WEST") == "input1", within=20
        )
        restarted = time.time()
        await cell.restart_machine("turntable1", forget_wirings=True)
        assert await cell.wait_until(
            lambda: wired_to(cell, "turntable1", "WEST") == "input1", within=20
        )
        # Every wire of the blank turntable was made again by the daemon, once each.
        want = calls_on(cell, "turntable1")
        assert len(want) == 5, want  # its four sides, and its listing of turntable2 (EAST_SERVER)

        def remade() -> list[tuple[str, str]]:
            return [
                (e["server"], e["capability"])
                for e in daemon.named("wire.applied")
                if e["server"] == "turntable1" and when(e) >= restarted
            ]

        await eventually(
            lambda: set(remade()) == want, within=20, what=f"{want} remade", seen=remade
        )
        assert sorted(remade()) == sorted(want)
        before = cell.counters().finished
        assert await produced(cell, before, within=30)


async def test_broken_spec_edit_keeps_the_wiring_and_is_applied_once_fixed(
    cell: SimulatedCell, tmp_path: Path
) -> None:
    """An invalid edit is rejected with the old wiring kept; the fixed file is applied."""
    spec = tmp_path / "spec.yaml"
    spec.write_text(spec_text(cell, wires_of(cell)))
    async with running_daemon(spec) as daemon:
        assert await cell.wait_until(
            lambda: wired_to(cell, "turntable1", "SOUTH") == "plotter2", within=20
        )
        spec.write_text(spec_text(cell, wires_of(cell)).replace("prune:", "prnue:"))
        rejected = await daemon.wait_for_event("spec.rejected", within=10)
        assert any("did you mean 'prune'" in error for error in rejected["errors"])
        document = await daemon.status()
        assert "prnue" in document["specError"]
        assert document["observedGeneration"] == 1
        assert wired_to(cell, "turntable1", "SOUTH") == "plotter2"
        spec.unlink()  # a vanished file unwires nothing either
        vanished = await daemon.wait_for_event(
            "spec.rejected",
            within=10,
            where=lambda e: any("cannot read" in error for error in e["errors"]),
        )
        assert vanished["kept_generation"] == 1
        assert "cannot read" in (await daemon.status())["specError"]
        assert wired_to(cell, "turntable1", "SOUTH") == "plotter2"
        spec.write_text(spec_text(cell, wires_of(cell, omit=["turntable1/SOUTH_CLIENT"])))
        assert await cell.wait_until(
            lambda: wired_to(cell, "turntable1", "SOUTH") is None, within=10
        )
        assert (await daemon.status())["observedGeneration"] == 2


async def test_plan_and_apply_exit_codes(cell: SimulatedCell, tmp_path: Path) -> None:
    """`wired plan --detailed-exitcode`: 2 with changes, 0 once `wired apply` converged the
    cell, 1 for a bad spec; `apply --dry-run` calls nothing."""
    spec = tmp_path / "spec.yaml"
    spec.write_text(spec_text(cell, wires_of(cell)))

    async def wired(*args: str) -> tuple[int, str]:
        process = await asyncio.create_subprocess_exec(
            WIRED, *args, stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.STDOUT
        )
        out, _ = await asyncio.wait_for(process.communicate(), timeout=60)
        assert process.returncode is not None
        return process.returncode, out.decode()

    code, out = await wired("plan", str(spec), "--detailed-exitcode")
    assert code == 2, out
    assert "+ turntable1/NORTH_CLIENT -> plotter1/SyncServer" in out
    assert "+ turntable1/EAST_SERVER lists turntable2/WEST_CLIENT (its consumer)" in out
    told = "2 provider(s) told of their consumer"
    assert f"Plan: 8 to wire, 0 to rewire, 0 to unwire, {told}." in out
    code, out = await wired("plan", str(spec), "--json")
    assert code == 0
    assert json.loads(out)["summary"] == {"add": 8, "change": 0, "remove": 0, "listings": 2}
    code, out = await wired("apply", str(spec), "--dry-run")
    assert code == 2, out
    assert wired_to(cell, "turntable1", "NORTH") is None
    code, out = await wired("apply", str(spec))
    assert code == 0, out
    assert "Apply complete." in out
    assert wired_to(cell, "turntable1", "NORTH") == "plotter1"
    code, out = await wired("plan", str(spec), "--detailed-exitcode")
    assert code == 0, out
    assert "No changes" in out
    bad = tmp_path / "bad.yaml"
    bad.write_text("apiVersion: wired/v9\n")
    code, out = await wired("plan", str(bad), "--detailed-exitcode")
    assert code == 1
    assert "bad.yaml:1:13" in out


async def test_control_endpoints(cell: SimulatedCell, tmp_path: Path) -> None:
    """/healthz, /readyz, /status and /metrics answer, and SIGTERM stops the daemon in time."""
    spec = tmp_path / "spec.yaml"
    spec.write_text(spec_text(cell, wires_of(cell)))
    async with running_daemon(spec) as daemon:
        assert (await daemon.get("/healthz"))[0] == 200
        assert (await daemon.get("/readyz"))[0] == 200
        assert await cell.wait_until(
            lambda: wired_to(cell, "turntable2", "EAST") == "output1", within=20
        )
        await daemon.ready(within=30)
        code, metrics = await daemon.get("/metrics")
        assert code == 200
        assert 'wired_server_up{server="turntable1"} 1.0' in metrics
        # The ten calls of commissioning (eight wires, two listings), all answered Good.
        assert 'wired_wiring_calls_total{method="SetWiring",result="ok"} 10.0' in metrics
        for method in ("SetWiring", "ClearWiring"):
            for result in ("retryable", "permanent"):
                series = f'wired_wiring_calls_total{{method="{method}",result="{result}"}} 0.0'
                assert series in metrics
        document = await daemon.status()
        assert document["kind"] == "WiringStatus"
        assert {w["required"] for w in document["wires"]} == {r for r, _ in wires_of(cell)}
        status = await asyncio.create_subprocess_exec(
            WIRED, "status", "--url", daemon.url, stdout=asyncio.subprocess.PIPE
        )
        out, _ = await asyncio.wait_for(status.communicate(), timeout=30)
        assert status.returncode == 0  # Ready
        assert "turntable1/NORTH_CLIENT" in out.decode()
        assert "Ready:" in out.decode()
        started = asyncio.get_running_loop().time()
        daemon.process.send_signal(signal.SIGTERM)
        assert await asyncio.wait_for(daemon.process.wait(), timeout=10) == 0
        assert asyncio.get_running_loop().time() - started < 10
