"""Benchmark: what one scan of a lab-cell server costs the client, in requests and CPU.

    PYTHONPATH=. .venv/bin/python bench/scan.py                  # against main's browser
    PYTHONPATH=. .venv/bin/python bench/scan.py --baseline 097c99e --reps 40

The lab cell (8 servers) runs in a worker process (``wired.sim.scale.Fleet``, one copy),
so the CPU measured here (``time.process_time`` of this process: robust to a shared
machine, unlike wall time) is the client's alone. One session per server, asyncua's
probe of it off. Paths, on the same sessions, in the same run:

* before: the baseline tree's ``ServerBrowser.scan`` (``git show REV:wired/opcua/browser.py``,
  loaded beside this tree's);
* walk: this tree's first scan of a session (level by level, no layout yet);
* layout: this tree's scan on the session's layout (what every later scan is);
* rescan: the targeted rescan of one capability's wire list (a model-change event's).

Then repairs on each turntable, as the daemon meets them: a client clears one of its
wires (ClearWiring), the server is scanned; the client sets it again (SetWiring), the
server is scanned. Before: two whole scans; after: two rescans of the capability the
event names. Only the scans are timed, not the calls. Each rescan is checked against a
whole scan made right after it (``equal``). This is a benchmark, not a test: it asserts
nothing.
"""

from __future__ import annotations

import argparse
import asyncio
import importlib.util
import logging
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Awaitable, Callable
from dataclasses import replace
from pathlib import Path
from types import ModuleType
from typing import Any

from asyncua import Client, ua

from wired.model.scan import ServerScan
from wired.opcua.browser import ServerBrowser, SessionMemory
from wired.opcua.settings import DiscoveryOptions
from wired.sim.right_wiring import correct_wiring
from wired.sim.scale import Fleet
from wired.sim.topology import default_topology_path, load_topology

OPTIONS = DiscoveryOptions()


def baseline_browser(revision: str) -> ModuleType:
    """The browser module of ``revision``, imported beside this tree's."""
    source = subprocess.run(
        ["git", "show", f"{revision}:wired/opcua/browser.py"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    path = Path(tempfile.mkdtemp(prefix="wired-bench-")) / "baseline_browser.py"
    path.write_text(source)
    spec = importlib.util.spec_from_file_location("baseline_browser", path)
    assert spec is not None
    assert spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


async def measured(
    scan: Callable[..., Awaitable[tuple[ServerScan | None, int]]], *arguments: Any
) -> tuple[ServerScan | None, float, int]:
    """One scan's result, its CPU in ms and its requests."""
    began = time.process_time()
    result, requests = await scan(*arguments)
    return result, (time.process_time() - began) * 1000, requests


def kind(machine: str) -> str:
    """The machine's kind, from its id (``c000-plotter3``: plotter)."""
    return machine.split("-", 1)[1].rstrip("0123456789")


async def call(client: Client, wiring: str, method: str, *arguments: str) -> None:
    """A Wiring method, called as a client would; raises unless Good."""
    request = ua.CallMethodRequest()
    request.ObjectId = ua.NodeId.from_string(wiring)
    request.MethodId = ua.NodeId.from_string(f"{wiring}/{method}")
    request.InputArguments = [ua.Variant(a, ua.VariantType.String) for a in arguments]
    [result] = await client.uaclient.call([request])
    result.StatusCode.check()


async def run(endpoints: dict[str, str], topology: Any, reps: int, old: ModuleType) -> None:
    clients = {
        m: Client(url, timeout=10, watchdog_intervall=3600.0) for m, url in endpoints.items()
    }
    for client in clients.values():
        await client.connect()
    memory, old_limits = SessionMemory(), old.LimitsCache()
    rows: dict[str, dict[str, list[tuple[float, int]]]] = {}
    scans: dict[str, ServerScan] = {}

    def new(machine: str) -> ServerBrowser:
        return ServerBrowser(clients[machine].uaclient, options=OPTIONS, limits=memory)

    async def before(machine: str) -> tuple[ServerScan, int]:
        browser = old.ServerBrowser(clients[machine].uaclient, options=OPTIONS, limits=old_limits)
        scan = await browser.scan(endpoints[machine])
        return scan, browser.requests

    async def walk(machine: str) -> tuple[ServerScan, int]:
        memory.forget(clients[machine].uaclient)
        browser = new(machine)
        return await browser.scan(endpoints[machine]), browser.requests

    async def layout(machine: str) -> tuple[ServerScan, int]:
        browser = new(machine)
        return await browser.scan(endpoints[machine]), browser.requests

    async def rescan(machine: str, affected: list[str]) -> tuple[ServerScan | None, int]:
        browser = new(machine)
        return await browser.rescan(endpoints[machine], affected), browser.requests

    for machine in endpoints:  # sessions warm, limits read, layouts made
        await before(machine)
        scans[machine] = (await layout(machine))[0]
    for _ in range(reps):
        for machine in endpoints:
            row = rows.setdefault(kind(machine), {})
            for name, path in (("before", before), ("walk", walk), ("layout", layout)):
                _, cpu, requests = await measured(path, machine)
                row.setdefault(name, []).append((cpu, requests))
            capability = scans[machine].capabilities[0].node_id
            _, cpu, requests = await measured(rescan, machine, [capability])
            row.setdefault("rescan", []).append((cpu, requests))

    # Repairs: every turntable wire of the correct plan, cleared and set again by a client.
    by_id = {
        (m, str(c.properties["Id"].value if "Id" in c.properties else c.properties["ID"].value)): c
        for m, s in scans.items()
        for c in s.capabilities
    }
    planned = correct_wiring(topology)
    arguments_of: list[list[str]] = []
    for wire in planned:  # the cell starts unwired: wire it as the daemon would
        wiring = by_id[(wire.turntable, "Wiring")].node_id
        remote = by_id[(wire.remote_machine, wire.remote_capability_id)]
        role = remote.properties.get("Role")  # (a prototype unit's ROLE is no role)
        arguments = [
            wire.local_capability_id,
            wire.remote_capability_id,
            endpoints[wire.remote_machine],
            remote.node_id,
            str(role.value if role is not None and role.value else ""),
        ]
        await call(clients[wire.turntable], wiring, "SetWiring", *arguments)
        arguments_of.append(arguments)
    for machine in endpoints:
        await layout(machine)
    repairs: dict[str, list[tuple[float, int]]] = {"before": [], "after": []}
    equal = 0
    for index in range(reps):
        wire, set_again = planned[index % len(planned)], arguments_of[index % len(planned)]
        machine, client = wire.turntable, clients[wire.turntable]
        wiring = by_id[(machine, "Wiring")].node_id
        capability = by_id[(machine, wire.local_capability_id)].node_id
        for path in ("before", "after"):
            cost = [0.0, 0]
            for method, arguments in (
                ("ClearWiring", [wire.local_capability_id, "", ""]),
                ("SetWiring", set_again),
            ):
                await call(client, wiring, method, *arguments)
                if path == "before":
                    _, cpu, requests = await measured(before, machine)
                else:
                    found, cpu, requests = await measured(rescan, machine, [capability])
                    whole = (await layout(machine))[0]
                    equal += found is not None and replace(found, requests=0) == replace(
                        whole, requests=0
                    )
                cost[0] += cpu
                cost[1] += int(requests)
            repairs[path].append((cost[0], int(cost[1])))
    for client in clients.values():
        await client.disconnect()

    def cell(samples: list[tuple[float, int]]) -> tuple[float, float]:
        return statistics.median(c for c, _ in samples), statistics.median(r for _, r in samples)

    print(f"\n{reps} rounds; CPU ms is the median of process_time per scan, this process only\n")
    print(
        "| server | before: requests, CPU | walk (first scan) | layout"
        " | rescan (one capability) | before / layout (CPU) |"
    )
    print("|---|---|---|---|---|---|")
    for name, row in sorted(rows.items()):
        cells = {path: cell(samples) for path, samples in row.items()}
        shown = [
            f"{cells[p][1]:.0f} req, {cells[p][0]:.2f} ms"
            for p in ("before", "walk", "layout", "rescan")
        ]
        ratio = cells["before"][0] / cells["layout"][0]
        print(f"| {name} | " + " | ".join(shown) + f" | x{ratio:.1f} |")
    b, a = cell(repairs["before"]), cell(repairs["after"])
    print("\n| a repair's scans (clear, then set: two scans) | requests | CPU |")
    print("|---|---|---|")
    print(f"| before (two whole scans) | {b[1]:.0f} | {b[0]:.2f} ms |")
    print(f"| after (two rescans) | {a[1]:.0f} | {a[0]:.2f} ms |")
    print(f"| ratio | x{b[1] / a[1]:.1f} | x{b[0] / a[0]:.1f} |")
    print(f"\nrescans equal to a whole scan made right after: {equal} of {2 * reps}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--baseline", default="main", help="git revision of the old browser")
    parser.add_argument("--reps", type=int, default=30, help="rounds of every measurement")
    args = parser.parse_args()
    logging.getLogger("asyncua").setLevel(logging.CRITICAL)
    old = baseline_browser(args.baseline)
    with Fleet(load_topology(default_topology_path()), copies=1, processes=1) as fleet:
        report = fleet.start()
        print(f"lab cell up in {report.seconds:.1f} s; python {sys.version.split()[0]}")
        asyncio.run(run(report.endpoints, fleet.cells[0], args.reps, old))


if __name__ == "__main__":
    main()
