"""A soak: minutes of random drift on the simulated cell under one daemon (seeded, bounded).

Every 1-3 s one of: a wire cleared behind the daemon's back, a side moved to the wrong
plotter (its rightful user cleared first), a machine restarted with or without its stored
wirings. Each drift must be repaired before the next; production must keep rising, also
after the last drift, with no machine left holding the record of a pallet that is not
there; the daemon's resident memory and its established TCP connections must stay flat.
WIRED_SOAK_SECONDS (default 60) and WIRED_SOAK_SEED (default 7) change the run.

The wrong-wire injection is two calls; the daemon may re-set the cleared side between
them, or the cleared side may be mid-handover, so that the injection itself puts two
sides on one plotter. Conflicts and double consumers are therefore asserted after every
other kind of drift only.
"""

from __future__ import annotations

import asyncio
import os
import random
import statistics
import time
from pathlib import Path

import pytest

from tests.e2e.harness import running_daemon, wires_of
from tests.faults.support import (
    converged,
    established_tcp,
    rss_kib,
    spec_for,
    watching,
)
from wired.sim.cell import SimulatedCell, start_cell
from wired.sim.right_wiring import PlannedWire

SOAK_SECONDS = float(os.environ.get("WIRED_SOAK_SECONDS", "60"))
SEED = int(os.environ.get("WIRED_SOAK_SEED", "7"))
REPAIR_WITHIN = 20.0
"""Seconds for one drift to be repaired (a restarted machine's session is re-made first)."""
RSS_GROWTH_KIB = 16 * 1024
"""How much the daemon's resident memory may grow from its warm level to the end."""


async def drift(cell: SimulatedCell, rng: random.Random) -> str:
    """Inject one random drift; say what it was."""
    plan = cell.plan()
    kind = rng.choice(["clear", "clear", "wrong", "restart"])
    if kind == "clear":
        victim = rng.choice(plan)
        await cell.clear_wire(victim.turntable, victim.local_capability_id)
        return f"clear {victim.turntable}/{victim.local_capability_id}"
    if kind == "wrong":
        plotted = [p for p in plan if p.remote_machine.startswith("plotter")]
        moved, robbed = rng.sample(plotted, 2)
        await cell.clear_wire(robbed.turntable, robbed.local_capability_id)
        await cell.set_wire(
            PlannedWire(
                moved.turntable, moved.local_capability_id, robbed.remote_machine, "SyncServer"
            )
        )
        return f"wrong {moved.turntable}/{moved.local_capability_id} -> {robbed.remote_machine}"
    machine = rng.choice(sorted(cell.machines))
    forget = rng.random() < 0.5
    await cell.restart_machine(machine, forget_wirings=forget)
    return f"restart {machine}{' (forgotten)' if forget else ''}"


@pytest.mark.slow
async def test_soak_with_random_drift_repairs_everything_and_stays_flat(tmp_path: Path) -> None:
    """Random drift for WIRED_SOAK_SECONDS: each one repaired, production rising, no conflict
    but those a wrong-wire injection itself causes, the daemon's memory and sessions flat."""
    rng = random.Random(SEED)
    async with start_cell() as cell:
        spec = tmp_path / "spec.yaml"
        spec.write_text(spec_for(cell, wires_of(cell), timeout="2s", resync="5s"))
        async with watching(cell) as watch, running_daemon(spec) as daemon:
            pid = daemon.process.pid
            assert await cell.wait_until(lambda: converged(cell), within=20)
            await asyncio.sleep(5)  # warm: the first passes and sessions are made
            one_each = len(cell.machines)  # one session per governed server
            assert await cell.wait_until(lambda: established_tcp(pid) == one_each, within=10)
            rss_start, tcp_start = rss_kib(pid), established_tcp(pid)
            produced_start = cell.counters().finished
            repairs: list[float] = []
            injected: list[str] = []
            rss: list[int] = []
            tcp: list[int] = []
            ends = time.monotonic() + SOAK_SECONDS
            while time.monotonic() < ends:
                conflicts, doubled = cell.conflicts, len(watch.violations)
                injected.append(await drift(cell, rng))
                began = time.monotonic()
                assert await cell.wait_until(lambda: converged(cell), within=REPAIR_WITHIN), (
                    f"not repaired: {injected[-1]}"
                )
                repairs.append(time.monotonic() - began)
                if not injected[-1].startswith("wrong"):
                    assert cell.conflicts == conflicts, f"conflict after {injected[-1]}"
                    assert watch.violations[doubled:] == [], f"after {injected[-1]}"
                rss.append(rss_kib(pid))
                tcp.append(established_tcp(pid))
                await asyncio.sleep(rng.uniform(1, 3))
                if injected[-1].startswith("wrong"):
                    await asyncio.sleep(3)  # its own conflict may be reported late: not the next's
            await asyncio.sleep(6)  # a resync: sessions of restarted machines are settled
            assert await cell.wait_until(lambda: not cell.ghosts(), within=5), cell.ghosts()
            still = cell.counters().finished
            assert await cell.wait_until(lambda: cell.counters().finished > still, within=20)
            # A session being re-made after a stall counts twice for a moment: sample settled.
            await cell.wait_until(lambda: established_tcp(pid) <= tcp_start, within=15)
            rss_end, tcp_end = rss_kib(pid), established_tcp(pid)
            produced = cell.counters().finished - produced_start
            assert (await daemon.get("/healthz"))[0] == 200
    print(
        f"soak {SOAK_SECONDS:.0f} s seed {SEED}: {len(injected)} drifts, repair median"
        f" {statistics.median(repairs):.2f} s max {max(repairs):.2f} s; produced {produced};"
        f" RSS {rss_start} -> {rss_end} KiB (max {max(rss)}); TCP {tcp_start} -> {tcp_end}"
        f" (max {max(tcp)}); conflicts {cell.conflicts}"
    )
    assert len(injected) >= SOAK_SECONDS / 10
    assert produced > 0
    assert rss_end - rss_start <= RSS_GROWTH_KIB
    assert tcp_end <= tcp_start
