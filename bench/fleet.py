"""Benchmark of the daemon over fleets of lab cells (issue 11): a measurement, not a test.

    PYTHONPATH=. .venv/bin/python bench/fleet.py [--sizes 1,25,125] [--repairs 20]

For each size (copies of the 8-server lab cell, served by ``wired.sim.scale.Fleet`` in
worker processes) ``wired run`` runs exactly as deployed: a child process, the deployed
policy (``prune: true, resync: 30s``), event subscriptions on. The cells start unwired
(checked on one turntable before the daemon starts). Measured, in this order:

1. Commissioning from zero: process start to /readyz, /readyz to Ready=True in /status,
   and the wires already applied when /readyz first answered.
2. Idle: daemon CPU (utime+stime from /proc) over 10 s once converged, and how many
   scans and passes happened meanwhile (a resync may fall in the window).
3. Repair: ``--repairs`` wires removed behind the daemon's back on random turntable sides
   (a plain asyncua ClearWiring), time from the call's return until the side lists a wire
   again; /metrics scraped before and 0.5 s after each, for the servers re-scanned and the
   discovery requests spent on the repair.
4. Spec edit: NORTH and SOUTH plotters swapped on up to 25 random turntables (50
   rewires; the one-cell size has only 2 turntables, so 4), written atomically; the time
   from the write until every moved side lists its new provider.
5. RSS (now and peak) from /proc/<pid>/status; the largest ``wired_event_loop_lag_seconds``
   scraped during the run (the daemon's worst lag of each 10 s window).

Prints one markdown table at the end (and each size's row as soon as it is measured).
With ``--profile DIR`` (py-spy on PATH), the daemon is sampled by py-spy from /readyz
to Ready and during the spec edit, each written to DIR as collapsed stacks
(``commissioning-N.txt``, ``edit-N.txt``; ``flamegraph.pl`` or speedscope draw them).
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import logging
import os
import random
import re
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import AsyncIterator, Awaitable, Callable
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path

from asyncua import Client, ua

from tests.e2e.harness import Daemon, running_daemon
from wired.sim.protocol import Side
from wired.sim.right_wiring import correct_wiring
from wired.sim.scale import Fleet, FleetReport, replicate
from wired.sim.topology import Topology, default_topology_path, load_topology

POLICY = "policy: {prune: true, resync: 30s}"
"""As deployed (config/factory-in-a-box.yaml)."""
CLK_TCK = os.sysconf("SC_CLK_TCK")
SIDES = ("NORTH_CLIENT", "SOUTH_CLIENT", "EAST_CLIENT", "WEST_CLIENT")


@dataclass
class Result:
    """What one size measured."""

    copies: int
    servers: int = 0
    wires: int = 0
    sim_up: float = 0.0
    sim_rss: int = 0
    to_readyz: float = 0.0
    readyz_to_ready: float = 0.0
    applied_at_readyz: int = 0
    commissioning_cpu: float = 0.0
    idle_cpu: float = 0.0
    idle_scans: int = 0
    idle_passes: int = 0
    repairs: list[float] = field(default_factory=list)
    rescanned: list[int] = field(default_factory=list)
    """Distinct servers browsed again per repair."""
    requests: list[int] = field(default_factory=list)
    """Discovery requests per repair."""
    edit_moved: int = 0
    edit: float = 0.0
    rss: int = 0
    hwm: int = 0
    lag: float = 0.0
    load: str = ""
    notes: list[str] = field(default_factory=list)


# ---------------------------------------------------------------------- the process


def cpu_seconds(pid: int) -> float:
    """utime + stime of ``pid`` in seconds."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


def memory(pid: int) -> tuple[int, int]:
    """VmRSS and VmHWM (peak) of ``pid`` in bytes."""
    found = {}
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        key, _, value = line.partition(":")
        if key in {"VmRSS", "VmHWM"}:
            found[key] = int(value.split()[0]) * 1024
    return found.get("VmRSS", 0), found.get("VmHWM", 0)


def load_average() -> str:
    return " ".join(Path("/proc/loadavg").read_text().split()[:3])


# ---------------------------------------------------------------------- the daemon's view


def per_server(metrics: str, name: str) -> dict[str, float]:
    """A counter with a ``server`` label, by server: its other labels summed."""
    pattern = rf'^{name}\{{(?:[^}}]*,)?server="([^"]+)"(?:,[^}}]*)?\}} (\S+)$'
    totals: dict[str, float] = {}
    for server, value in re.findall(pattern, metrics, re.M):
        totals[server] = totals.get(server, 0.0) + float(value)
    return totals


def scalar(metrics: str, name: str) -> float:
    """The sum of every series of ``name`` (0 when absent)."""
    pattern = rf"^{name}(?:\{{[^}}]*\}})? (\S+)$"
    return sum(float(v) for v in re.findall(pattern, metrics, re.M))


@dataclass
class Scraper:
    """Scrapes /metrics; remembers the largest event-loop lag it saw."""

    daemon: Daemon
    lag: float = 0.0
    quiet: bool = False

    async def metrics(self) -> str:
        code, body = await self.daemon.get("/metrics")
        assert code == 200, body
        self.lag = max(self.lag, scalar(body, "wired_event_loop_lag_seconds"))
        return body

    async def sample(self, every: float = 4.0) -> None:
        """Scrape now and then (not while ``quiet``: an idle window or a repair)."""
        while True:
            await asyncio.sleep(every)
            if not self.quiet:
                await self.metrics()


async def ready(daemon: Daemon, *, within: float, poll: float = 0.1) -> float:
    """Wait for Ready=True in /status; the time it was seen (perf_counter)."""
    deadline = time.perf_counter() + within
    while True:
        try:
            conditions = (await daemon.status())["conditions"]
        except TimeoutError:  # /status did not answer in 5 s (a busy loop): ask again
            print("  /status did not answer within 5 s", flush=True)
            conditions = []
        if any(c["type"] == "Ready" and c["status"] == "True" for c in conditions):
            return time.perf_counter()
        if time.perf_counter() > deadline:
            raise TimeoutError(f"not Ready within {within} s: {conditions}")
        await asyncio.sleep(poll)


# ---------------------------------------------------------------------- the cell's view


def wiring_of(topologies: list[Topology]) -> list[tuple[str, str]]:
    return [
        (f"{w.turntable}/{w.local_capability_id}", f"{w.remote_machine}/{w.remote_capability_id}")
        for topology in topologies
        for w in correct_wiring(topology)
    ]


def spec_text(endpoints: dict[str, str], wires: list[tuple[str, str]]) -> str:
    lines = ["apiVersion: wired/v1", "kind: WiringSpec", "metadata: {name: fleet}", "servers:"]
    lines += [f'  {n}: {{endpoint: "{e}"}}' for n, e in sorted(endpoints.items())]
    lines += ["wires:"] + [f"  - {{required: {r}, provided: {p}}}" for r, p in wires]
    lines.append(POLICY)
    return "\n".join(lines) + "\n"


def write_atomically(path: Path, text: str) -> None:
    """As an editor or a ConfigMap update does: the reader never sees half a file."""
    partial = path.with_name(f".{path.name}.tmp")
    partial.write_text(text)
    os.replace(partial, path)


def wirings(capability: str) -> str:
    return f"ns=2;s=capability/{capability}/Wirings"


async def listed(client: Client, capability: str) -> int:
    """How many wires the side lists (one Browse)."""
    return len(await client.get_node(wirings(capability)).get_children())


async def remote_endpoints(client: Client, capabilities: list[str]) -> list[str | None]:
    """The RemoteEndpoint of each side's first wire, None when it has none (one Read)."""
    nodes = [ua.NodeId(f"capability/{c}/Wirings/1/RemoteEndpoint", 2) for c in capabilities]
    params = ua.ReadParameters()
    for node in nodes:
        item = ua.ReadValueId()
        item.NodeId = node
        item.AttributeId = ua.AttributeIds.Value
        params.NodesToRead.append(item)
    results = await client.uaclient.read(params)
    return [
        str(r.Value.Value).rstrip("/") if r.StatusCode.is_good() and r.Value else None
        for r in results
    ]


async def until(check: Callable[[], Awaitable[bool]], *, within: float, poll: float) -> None:
    deadline = time.perf_counter() + within
    while not await check():
        if time.perf_counter() > deadline:
            raise TimeoutError("condition not met")
        await asyncio.sleep(poll)


# ---------------------------------------------------------------------- one size


async def measure(
    copies: int,
    *,
    repairs: int,
    processes: int,
    seed: int,
    sim_poll: float,
    workdir: Path,
    sim_nice: int = 10,
    profile: Path | None = None,
) -> Result:
    rng = random.Random(seed)
    result = Result(copies)
    topology = load_topology(default_topology_path())
    if sim_poll:
        timing = topology.timing.model_copy(update={"poll": sim_poll})
        topology = topology.model_copy(update={"timing": timing})
    topologies = replicate(topology, copies)
    wires = wiring_of(topologies)
    turntables = sorted({w.turntable for t in topologies for w in correct_wiring(t)})
    with Fleet(topology, copies=copies, processes=processes, niceness=sim_nice) as fleet:
        report: FleetReport = fleet.start(within=900)
        endpoints = report.endpoints
        result.servers, result.wires = len(endpoints), len(wires)
        result.sim_up, result.sim_rss = report.seconds, report.rss
        print(
            f"[{copies}] fleet up: {result.servers} servers in {report.seconds:.1f} s,"
            f" sim RSS {report.rss / 2**20:.0f} MiB; load {load_average()}",
            flush=True,
        )
        async with Client(endpoints[turntables[0]]) as client:
            unwired = [await listed(client, side) for side in SIDES]
        if any(unwired):
            raise RuntimeError(f"{turntables[0]} starts wired: {unwired}")
        path = workdir / f"fleet-{copies}.yaml"
        path.write_text(spec_text(endpoints, wires))

        spawned = time.perf_counter()
        async with running_daemon(path, ready_within=900) as daemon:
            pid = daemon.process.pid
            at_readyz = time.perf_counter()
            result.to_readyz = at_readyz - spawned
            result.applied_at_readyz = len(daemon.named("wire.applied"))
            print(f"[{copies}] spawn to /readyz {result.to_readyz:.2f} s", flush=True)
            scraper = Scraper(daemon)
            sampler = asyncio.create_task(scraper.sample())
            try:
                async with sampled(pid, profile, f"commissioning-{copies}"):
                    done = await ready(daemon, within=900)
                result.readyz_to_ready = done - at_readyz
                result.commissioning_cpu = cpu_seconds(pid)
                print(
                    f"[{copies}] spawn to /readyz {result.to_readyz:.2f} s"
                    f" ({result.applied_at_readyz} calls made by then),"
                    f" /readyz to Ready {result.readyz_to_ready:.2f} s;"
                    f" daemon CPU so far {result.commissioning_cpu:.1f} s",
                    flush=True,
                )
                await asyncio.sleep(2.0)  # the confirming pass of the last calls
                await idle(scraper, pid, result)
                await repair(scraper, endpoints, turntables, rng, repairs, result)
                async with sampled(pid, profile, f"edit-{copies}"):
                    await spec_edit(
                        scraper, path, endpoints, wires, turntables, topologies, rng, result
                    )
                await asyncio.sleep(1.0)
                await scraper.metrics()
                result.rss, result.hwm = memory(pid)
                result.lag = scraper.lag
                result.load = load_average()
            finally:
                sampler.cancel()
    return result


async def idle(scraper: Scraper, pid: int, result: Result) -> None:
    """Daemon CPU over 10 s, converged, nobody touching anything (no scrape either)."""
    before = await scraper.metrics()
    scraper.quiet = True
    cpu, began = cpu_seconds(pid), time.perf_counter()
    await asyncio.sleep(10.0)
    used, took = cpu_seconds(pid) - cpu, time.perf_counter() - began
    scraper.quiet = False
    after = await scraper.metrics()
    result.idle_cpu = used / took
    scans_before = per_server(before, "wired_discovery_scans_total")
    scans_after = per_server(after, "wired_discovery_scans_total")
    result.idle_scans = int(sum(scans_after.values()) - sum(scans_before.values()))
    result.idle_passes = int(
        scalar(after, "wired_reconciles_total") - scalar(before, "wired_reconciles_total")
    )
    print(
        f"[{result.copies}] idle: {result.idle_cpu * 100:.1f} % of a core over {took:.1f} s"
        f" ({result.idle_scans} scans, {result.idle_passes} passes in the window)",
        flush=True,
    )


async def repair(
    scraper: Scraper,
    endpoints: dict[str, str],
    turntables: list[str],
    rng: random.Random,
    count: int,
    result: Result,
) -> None:
    """Remove a wire on a random turntable side, time until the side lists one again."""
    for index in range(count):
        victim, side = rng.choice(turntables), rng.choice(SIDES)
        async with Client(endpoints[victim]) as client:
            assert await listed(client, side) == 1, f"{victim}/{side} is not wired"
            before = await scraper.metrics()
            await asyncio.sleep(0.2)
            wiring = client.get_node("ns=2;s=capability/Wiring")
            method = client.get_node("ns=2;s=capability/Wiring/ClearWiring")
            args = [ua.Variant(x, ua.VariantType.String) for x in (side, "", "")]
            scraper.quiet = True
            await wiring.call_method(method, *args)
            began = time.perf_counter()
            folder = client.get_node(wirings(side))

            async def wired_again(folder: object = folder) -> bool:
                return len(await folder.get_children()) == 1  # type: ignore[attr-defined]

            await until(wired_again, within=60, poll=0.005)
            took = time.perf_counter() - began
            scraper.quiet = False
        await asyncio.sleep(0.5)  # the confirming scan after the call is counted too
        after = await scraper.metrics()
        scans = _delta(before, after, "wired_discovery_scans_total")
        spent = _delta(before, after, "wired_discovery_requests_total")
        result.repairs.append(took)
        result.rescanned.append(sum(1 for v in scans.values() if v > 0))
        result.requests.append(int(sum(spent.values())))
        others = sorted(s for s, v in scans.items() if v > 0 and s != victim)
        print(
            f"[{result.copies}] repair {index + 1:>2} {victim}/{side}: {took * 1000:.1f} ms,"
            f" {result.rescanned[-1]} servers re-scanned ({sum(scans.values()):.0f} scans),"
            f" {result.requests[-1]} requests" + (f"; also {others[:3]}…" if others else ""),
            flush=True,
        )
        await asyncio.sleep(0.3)


def _delta(before: str, after: str, name: str) -> dict[str, float]:
    old, new = per_server(before, name), per_server(after, name)
    return {s: v - old.get(s, 0.0) for s, v in new.items()}


def call_times(before: str, after: str) -> str:
    """How many wiring calls were made between two scrapes, and their mean time, by method."""
    said = []

    def series(metrics: str, name: str, method: str) -> float:
        found = re.findall(rf'^{name}\{{method="{method}"\}} (\S+)$', metrics, re.M)
        return float(found[0]) if found else 0.0

    name = "wired_wiring_call_duration_seconds"
    for method in ("ClearWiring", "SetWiring"):
        count = series(after, f"{name}_count", method) - series(before, f"{name}_count", method)
        took = series(after, f"{name}_sum", method) - series(before, f"{name}_sum", method)
        if count:
            said.append(f"{method} x{count:.0f}, mean {took / count * 1000:.0f} ms")
    return "; ".join(said) or "none"


def timeline(events: list[dict[str, object]], since: float) -> str:
    """When the daemon's events of a change came, in ms after ``since`` (a wall clock):
    the first and the last of each name, and how many."""
    times: dict[str, list[float]] = {}
    for event in events:
        stamp = event.get("timestamp")
        if isinstance(stamp, str):
            at = datetime.fromisoformat(stamp.replace("Z", "+00:00")).timestamp()
            times.setdefault(str(event.get("event")), []).append((at - since) * 1000)
    ordered = sorted(times.items(), key=lambda item: min(item[1]))
    return "; ".join(f"{name} x{len(at)} {min(at):.0f}..{max(at):.0f} ms" for name, at in ordered)


@contextlib.asynccontextmanager
async def sampled(pid: int, folder: Path | None, name: str) -> AsyncIterator[None]:
    """py-spy samples ``pid`` while the block runs (nothing when ``folder`` is None)."""
    if folder is None:
        yield
        return
    folder.mkdir(parents=True, exist_ok=True)
    out = folder / f"{name}.txt"
    spy = await asyncio.create_subprocess_exec(
        "py-spy", "record", "--pid", str(pid), "--format", "raw", "--rate", "250",
        "--nonblocking", "--output", str(out),
        stdout=asyncio.subprocess.DEVNULL, stderr=asyncio.subprocess.DEVNULL,
    )  # fmt: skip
    await asyncio.sleep(0.5)  # attached
    try:
        yield
    finally:
        spy.send_signal(2)  # py-spy writes what it sampled on SIGINT
        await asyncio.wait_for(spy.wait(), 30)
        print(f"profile of {name}: {out}", flush=True)


async def spec_edit(
    scraper: Scraper,
    path: Path,
    endpoints: dict[str, str],
    wires: list[tuple[str, str]],
    turntables: list[str],
    topologies: list[Topology],
    rng: random.Random,
    result: Result,
) -> None:
    """Swap NORTH and SOUTH plotters on up to 25 turntables (exclusive providers: a swap
    keeps one consumer each), write the spec, time until every moved side is wired anew."""
    layout = {t: sides for topology in topologies for t, sides in topology.layout.items()}
    chosen = sorted(rng.sample(turntables, min(25, len(turntables))))
    swap: dict[str, str] = {}
    expected: dict[str, dict[str, str]] = {}
    for turntable in chosen:
        north, south = str(layout[turntable][Side.NORTH]), str(layout[turntable][Side.SOUTH])
        swap[f"{turntable}/NORTH_CLIENT"] = f"{south}/SyncServer"
        swap[f"{turntable}/SOUTH_CLIENT"] = f"{north}/SyncServer"
        expected[turntable] = {
            "NORTH_CLIENT": endpoints[south].rstrip("/"),
            "SOUTH_CLIENT": endpoints[north].rstrip("/"),
        }
    edited = [(r, swap.get(r, p)) for r, p in wires]
    result.edit_moved = len(swap)
    clients = {t: Client(endpoints[t]) for t in chosen}
    for client in clients.values():
        await client.connect()
    try:
        for turntable, client in clients.items():
            now = await remote_endpoints(client, list(expected[turntable]))
            assert all(now), f"{turntable} is not wired before the edit: {now}"
            assert now != list(expected[turntable].values())
        before = await scraper.metrics()
        scraper.quiet = True
        seen = len(scraper.daemon.events)
        wall = time.time()
        write_atomically(path, spec_text(endpoints, edited))
        began = time.perf_counter()
        pending = set(chosen)

        async def moved() -> bool:
            async def check(turntable: str) -> None:
                sides = list(expected[turntable])
                now = await remote_endpoints(clients[turntable], sides)
                if now == [expected[turntable][s] for s in sides]:
                    pending.discard(turntable)

            await asyncio.gather(*(check(t) for t in list(pending)))
            return not pending

        await until(moved, within=120, poll=0.02)  # 25 reads a round: gently, on the sims
        result.edit = time.perf_counter() - began
        scraper.quiet = False
        print(f"[{result.copies}] spec edit: {timeline(scraper.daemon.events[seen:], wall)}")
        print(f"[{result.copies}] spec edit's calls: {call_times(before, await scraper.metrics())}")
    finally:
        for client in clients.values():
            await client.disconnect()
    print(
        f"[{result.copies}] spec edit, {result.edit_moved} rewired: {result.edit * 1000:.0f} ms",
        flush=True,
    )


# ---------------------------------------------------------------------- the table


def percentile(samples: list[float], q: float) -> float:
    ordered = sorted(samples)
    return ordered[min(len(ordered) - 1, round(q * (len(ordered) - 1)))]


HEADER = (
    "| copies | servers | wires | spawn → /readyz s | /readyz → Ready s | repair p50 ms"
    " | p95 ms | max ms | servers re-scanned per repair | discovery requests per repair"
    " | spec edit → converged | idle CPU (10 s) | RSS MiB (peak) | worst loop lag ms | load |\n"
    "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
)


def row(r: Result) -> str:
    ms = [x * 1000 for x in r.repairs]
    return (
        f"| {r.copies} | {r.servers} | {r.wires} | {r.to_readyz:.2f}"
        f" ({r.applied_at_readyz} calls made) | {r.readyz_to_ready:.2f}"
        f" | {statistics.median(ms):.1f} | {percentile(ms, 0.95):.1f} | {max(ms):.1f}"
        f" | median {statistics.median(r.rescanned):g} (max {max(r.rescanned)})"
        f" | median {statistics.median(r.requests):g} (max {max(r.requests)})"
        f" | {r.edit * 1000:.0f} ms ({r.edit_moved} rewires)"
        f" | {r.idle_cpu * 100:.1f} % ({r.idle_scans} scans)"
        f" | {r.rss / 2**20:.0f} ({r.hwm / 2**20:.0f}) | {r.lag * 1000:.0f} | {r.load} |"
    )


def revision() -> str:
    head = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=False
    ).stdout.strip()
    dirty = subprocess.run(
        ["git", "status", "--porcelain", "--", "wired"], capture_output=True, text=True
    ).stdout.split("\n")
    changed = [line[3:] for line in dirty if line.strip()]
    return f"{head}" + (f" with uncommitted changes in {', '.join(changed)}" if changed else "")


async def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sizes", default="1,25,125", help="copies of the 8-server lab cell")
    parser.add_argument("--repairs", type=int, default=20)
    parser.add_argument("--processes", type=int, default=4, help="sim worker processes")
    parser.add_argument("--seed", type=int, default=11)
    parser.add_argument(
        "--profile", type=Path, default=None, help="folder for py-spy samples of the daemon"
    )
    parser.add_argument(
        "--sim-nice",
        type=int,
        default=10,
        help="niceness added to the simulator's processes, so that the daemon's figures are"
        " the daemon's where the fleet would take its cores (0: as the daemon)",
    )
    parser.add_argument(
        "--sim-poll",
        type=float,
        default=1.0,
        help="seconds between a wired turntable side's reads of its neighbour (the lab's"
        " topology says 0.05: at 25 cells that alone is 4,000 reads/s, which saturates two"
        " cores; 0 keeps the topology's)",
    )
    args = parser.parse_args()
    logging.getLogger("asyncua").setLevel(logging.ERROR)  # "session timeout 600000 ms" x N
    sizes = [int(s) for s in args.sizes.split(",")]
    print(
        f"wired {revision()}; {os.cpu_count()} cores; load {load_average()};"
        f" sim poll {args.sim_poll or 'as in the topology'} s",
        flush=True,
    )
    results = []
    with tempfile.TemporaryDirectory() as folder:
        for copies in sizes:
            measured = await measure(
                copies,
                repairs=args.repairs,
                processes=args.processes,
                seed=args.seed,
                sim_poll=args.sim_poll,
                sim_nice=args.sim_nice,
                workdir=Path(folder),
                profile=args.profile,
            )
            results.append(measured)
            print(HEADER.splitlines()[0], row(measured), sep="\n", flush=True)
    print()
    print(HEADER)
    for measured in results:
        print(row(measured))
    return 0


if __name__ == "__main__":
    sys.exit(asyncio.run(main()))
