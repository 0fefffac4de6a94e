"""What the fault tests observe from outside: safety, convergence, call rates, process figures.

A daemon is judged only by what anybody could see: the wires the actors list (in process,
through the simulated cell's SDK hosts, or over OPC UA with a fresh discovery), the events
the daemon writes, and the process's entries in /proc.
"""

from __future__ import annotations

import asyncio
import contextlib
import os
from collections import Counter
from collections.abc import AsyncIterator, Iterable
from dataclasses import dataclass, field
from datetime import datetime
from typing import Any

from tests.e2e.harness import Daemon, spec_text
from wired.controller.throttle import BURST, PER_MINUTE
from wired.opcua import DiscoveryOptions, discover
from wired.sim.cell import SimulatedCell
from wired.sim.topology import Kind

CALL_BOUND = BURST + PER_MINUTE
"""Wiring calls one server may receive in any 60 s window: the throttle's burst plus a minute."""

Listing = dict[tuple[str, str], list[tuple[str, str]]]
"""(machine, capability Id) to the (machine, capability Id) of each wire it lists, in order."""


def machine_at(cell: SimulatedCell, endpoint: str) -> str:
    """The machine behind an endpoint (the endpoint itself when it is not the cell's)."""
    wanted = endpoint.rstrip("/")
    return next((m for m in cell.machines if cell.endpoint(m).rstrip("/") == wanted), endpoint)


def sdk_listing(cell: SimulatedCell) -> Listing:
    """Every running machine's capabilities and their wires, as the actors hold them now."""
    listing: Listing = {}
    for machine, runner in cell.runners.items():
        if runner.sdk is None:
            continue
        for capability_id, capability in runner.sdk.capabilities.items():
            listing[(machine, capability_id)] = [
                (machine_at(cell, a.wire.remote_endpoint), a.wire.remote_capability_id)
                for a in capability.wires.values()
            ]
    return listing


async def opcua_listing(cell: SimulatedCell) -> Listing:
    """The wires every machine lists in its address space, seen by a fresh discovery."""
    seen = await discover(
        [cell.endpoint(m) for m in cell.machines], options=DiscoveryOptions(timeout=5)
    )
    listing: Listing = {}
    for server, _, capability in seen.capabilities():
        key = (machine_at(cell, server.endpoint), capability.id)
        listing.setdefault(key, []).extend(
            (machine_at(cell, w.remote_endpoint), w.remote_capability_id) for w in capability.wires
        )
    return listing


def expected_listing(cell: SimulatedCell) -> Listing:
    """The listing of a correctly wired cell: each required capability its one wire, each
    turntable provider its one consumer (the turntables' neighbour link), all else empty."""
    listing: Listing = {}
    for machine, runner in cell.runners.items():
        assert runner.sdk is not None, f"{machine} is not running"
        for capability_id in runner.sdk.capabilities:
            listing[(machine, capability_id)] = []
    for planned in cell.plan():
        listing[(planned.turntable, planned.local_capability_id)] = [
            (planned.remote_machine, planned.remote_capability_id)
        ]
        if cell.machines[planned.remote_machine].kind is Kind.TURNTABLE:
            listing[(planned.remote_machine, planned.remote_capability_id)] = [
                (planned.turntable, planned.local_capability_id)
            ]
    return listing


def spec_for(
    cell: SimulatedCell, wires: list[tuple[str, str]], *, timeout: str = "1s", resync: str = "5s"
) -> str:
    """The harness's spec for the running cell, with a per-server call ``timeout``."""
    text = spec_text(cell, wires, resync=resync)
    return text.replace("{endpoint:", f"{{timeout: {timeout}, endpoint:")


def wired_part(listing: Listing) -> Listing:
    """The capabilities of a listing that list at least one wire."""
    return {key: wires for key, wires in listing.items() if wires}


def exclusive_violations(cell: SimulatedCell) -> list[str]:
    """Exclusive providers (MaxWirings=1) that two running required capabilities use now."""
    users: Counter[tuple[str, str]] = Counter()
    limits: dict[tuple[str, str], int | None] = {}
    for machine, runner in cell.runners.items():
        if runner.sdk is None:
            continue
        for capability_id, capability in runner.sdk.capabilities.items():
            if capability.provided:
                limits[(machine, capability_id)] = capability.max_wirings
                continue
            for active in capability.wires.values():
                remote = machine_at(cell, active.wire.remote_endpoint)
                users[(remote, active.wire.remote_capability_id)] += 1
    return [
        f"{m}/{c} used by {n}"
        for (m, c), n in users.items()
        if n > 1 and (limits.get((m, c)) or 1) <= 1
    ]


def converged(cell: SimulatedCell) -> bool:
    """Every required capability of the plan has exactly its one correct wire (in process)."""
    listing = sdk_listing(cell)
    return all(
        listing.get((p.turntable, p.local_capability_id))
        == [(p.remote_machine, p.remote_capability_id)]
        for p in cell.plan()
    )


@dataclass
class SafetyWatch:
    """Samples the cell every ``interval`` seconds and remembers every exclusivity violation."""

    cell: SimulatedCell
    interval: float = 0.02
    violations: list[str] = field(default_factory=list)
    samples: int = 0

    async def run(self) -> None:
        while True:
            self.violations.extend(exclusive_violations(self.cell))
            self.samples += 1
            await asyncio.sleep(self.interval)


@contextlib.asynccontextmanager
async def watching(cell: SimulatedCell) -> AsyncIterator[SafetyWatch]:
    """A running SafetyWatch for the block; stopped however the block ends."""
    watch = SafetyWatch(cell)
    task = asyncio.create_task(watch.run())
    try:
        yield watch
    finally:
        task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await task


def when(event: dict[str, Any]) -> float:
    """An event's ISO timestamp as seconds since the epoch."""
    return datetime.fromisoformat(str(event["timestamp"])).timestamp()


def calls(daemon: Daemon, *, since: float = 0.0) -> list[dict[str, Any]]:
    """The wiring calls the daemon made (applied or failed), after ``since`` (epoch seconds)."""
    return [
        e
        for e in daemon.events
        if e.get("event") in ("wire.applied", "wire.failed") and when(e) >= since
    ]


def busiest_minute(events: Iterable[dict[str, Any]]) -> dict[str, int]:
    """Per server, the most calls it received in any 60 s window."""
    times: dict[str, list[float]] = {}
    for event in events:
        times.setdefault(str(event["server"]), []).append(when(event))
    most = {}
    for server, stamps in times.items():
        stamps.sort()
        start, best = 0, 0
        for end, stamp in enumerate(stamps):
            while stamp - stamps[start] >= 60:
                start += 1
            best = max(best, end - start + 1)
        most[server] = best
    return most


def rss_kib(pid: int) -> int:
    """Resident memory of a process, from /proc/PID/status."""
    with open(f"/proc/{pid}/status") as status:
        for line in status:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    raise AssertionError(f"no VmRSS for {pid}")


def established_tcp(pid: int) -> int:
    """TCP connections of a process in state ESTABLISHED (its fds matched to /proc/net/tcp*)."""
    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        with contextlib.suppress(OSError):
            target = os.readlink(f"/proc/{pid}/fd/{fd}")
            if target.startswith("socket:["):
                inodes.add(target[8:-1])
    count = 0
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        with contextlib.suppress(OSError), open(table) as rows:
            next(rows)
            for row in rows:
                fields = row.split()
                if fields[3] == "01" and fields[9] in inodes:
                    count += 1
    return count
