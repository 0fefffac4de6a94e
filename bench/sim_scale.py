"""Benchmark: N copies of the simulated cell over P processes; start time and memory per server.

    .venv/bin/python bench/sim_scale.py              # 25 copies (200 servers), 2 and 4 processes
    .venv/bin/python bench/sim_scale.py --copies 50 --processes 4 --json

For each process count it starts the fleet (unwired cells, no latency proxies), browses a
sample of servers with a plain asyncua client to prove they answer, samples the CPU the
idle fleet uses, and stops it. Results are printed as a table (or JSON lines).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import logging
import os
import random
import time
from pathlib import Path

from asyncua import Client

from wired.sim import default_topology_path, load_topology
from wired.sim.scale import Fleet, FleetReport

MIB = 2**20


async def browse_sample(endpoints: dict[str, str], count: int) -> float:
    """Connect to ``count`` random servers and browse their Objects folder; the mean seconds."""
    chosen = random.Random(7).sample(sorted(endpoints.values()), min(count, len(endpoints)))
    began = time.monotonic()
    for url in chosen:
        async with Client(url, timeout=10) as client:
            assert len(await client.nodes.objects.get_children()) >= 2
    return (time.monotonic() - began) / max(1, len(chosen))


def cpu_seconds(pids: list[int]) -> float:
    """User plus system CPU seconds consumed so far by the given processes."""
    ticks = os.sysconf("SC_CLK_TCK")
    total = 0
    for pid in pids:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        total += int(fields[11]) + int(fields[12])  # utime, stime
    return total / ticks


def measure(copies: int, processes: int, sample: int) -> dict[str, float | int]:
    """Start, probe and stop one fleet; the numbers."""
    with Fleet(load_topology(default_topology_path()), copies=copies, processes=processes) as fleet:
        report: FleetReport = fleet.start(within=900)
        pids = [worker.pid for worker in report.workers]
        before = cpu_seconds(pids)
        time.sleep(5.0)
        idle_cpu = (cpu_seconds(pids) - before) / 5.0
        browse = asyncio.run(browse_sample(report.endpoints, sample))
        stopping = time.monotonic()
    return {
        "copies": copies,
        "processes": processes,
        "servers": report.servers,
        "start_s": round(report.seconds, 2),
        "start_ms_per_server": round(1000 * report.seconds / report.servers, 1),
        "rss_total_mib": round(report.rss / MIB, 1),
        "rss_per_server_mib": round(report.rss_per_server / MIB, 2),
        "idle_cpu_cores": round(idle_cpu, 3),
        "browse_ms": round(1000 * browse, 1),
        "stop_s": round(time.monotonic() - stopping, 2),
    }


def main() -> None:
    """Parse the options, run each measurement, print the results."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--copies", type=int, default=25)
    parser.add_argument("--processes", type=int, nargs="+", default=[2, 4])
    parser.add_argument("--sample", type=int, default=10, help="servers to browse")
    parser.add_argument("--json", action="store_true", help="one JSON object per line")
    args = parser.parse_args()
    logging.getLogger("asyncua").setLevel(logging.ERROR)  # one warning per session otherwise
    header = False
    for processes in args.processes:
        result = measure(args.copies, processes, args.sample)
        if args.json:
            print(json.dumps(result), flush=True)
            continue
        if not header:
            print("  ".join(f"{k:>10}" for k in result), flush=True)
            header = True
        print("  ".join(f"{v:>10}" for v in result.values()), flush=True)


if __name__ == "__main__":
    main()
