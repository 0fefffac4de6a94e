"""Benchmark of the operator's page at scale (issue 25): a measurement, not a test.

    PYTHONPATH=. .venv/bin/python bench/page.py [--sizes 1,25] [--repairs 5] [--world fake]

For each size (copies of the 8-server lab cell, served by ``wired.sim.scale.Fleet``; each
copy a ``group`` in the spec) ``wired run`` runs as deployed and, once Ready, this measures:

1. ``/api/cell``: its bytes.
2. Draw: headless Chromium (Debian's, through Selenium) opens the page; the time from the
   navigation's start to the drawing on screen (``data-drawn-at``: ``performance.now()`` at
   the frame after every machine was drawn, so the browser's style, layout and paint of it
   are in), and the layout's share (``data-layout-ms``); the median of ``--loads`` loads of
   each kind: *first*, neither the browser nor the daemon keeping a layout (its localStorage
   cleared, and the daemon's ``/api/layouts`` store in the fake world: ELK compiles in its
   worker and lays the cell out; with ``--world sim`` only the very first load is one),
   *cold*, the browser keeping no layout (its localStorage cleared before each) but the
   daemon keeping the one an earlier page posted (ELK not started), and *warm*, a page
   opened again (the layouts the browser kept from the previous load). Beside each, the CPU
   time the page's renderer spent to get there (Chrome's ThreadTime and ProcessTime): on a
   machine shared with other work the wall time is mostly waiting for a CPU.
3. A one-wire repair: a turntable side cleared behind the daemon's back (asyncua
   ClearWiring); an SSE client on ``/api/stream`` records every event until the side is ok
   again: the largest event's bytes and their sum; the page in Chromium meanwhile reports
   the time it took to apply each delta (``data-update-ms``: from the message's arrival,
   before its JSON is parsed, to the frame that shows it).

``--world fake`` measures the same over ``tests.web.fleet.FleetPage`` (the page's routes and
stream over a fake world, the side ``ClearWiring`` cleared in it and two passes run): the
page's own figures, without 200 OPC UA servers and a daemon sharing the machine.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import logging
import shutil
import statistics
import sys
import tempfile
import time
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import aiohttp
from asyncua import Client, ua

from tests.e2e.harness import running_daemon
from wired.sim.right_wiring import correct_wiring
from wired.sim.scale import Fleet, replicate
from wired.sim.topology import default_topology_path, load_topology

POLICY = "policy: {prune: true, resync: 30s}"


@dataclass
class Result:
    copies: int
    servers: int = 0
    cell_bytes: int = 0
    first: list[float] = field(default_factory=list)
    first_layouts: list[float] = field(default_factory=list)
    cpu_first: list[tuple[float, float]] = field(default_factory=list)
    draws: list[float] = field(default_factory=list)
    layouts: list[float] = field(default_factory=list)
    warm: list[float] = field(default_factory=list)
    cpu_cold: list[tuple[float, float]] = field(default_factory=list)
    """Per cold load: the CPU seconds of the page's renderer to the drawing, its main thread
    and the whole process (the layout worker in it)."""
    cpu_warm: list[tuple[float, float]] = field(default_factory=list)
    event_max: list[int] = field(default_factory=list)
    event_sum: list[int] = field(default_factory=list)
    events: list[int] = field(default_factory=list)
    update_ms: list[float] = field(default_factory=list)
    update_script_ms: list[float] = field(default_factory=list)


def spec_text(endpoints: dict[str, str], wires: list[tuple[str, str]], groups: bool) -> str:
    lines = ["apiVersion: wired/v1", "kind: WiringSpec", "metadata: {name: line}", "servers:"]
    for name, url in sorted(endpoints.items()):
        group = f", group: {name.split('-')[0]}" if groups else ""
        lines.append(f'  {name}: {{endpoint: "{url}"{group}}}')
    lines += ["wires:"] + [f"  - {{required: {r}, provided: {p}}}" for r, p in wires]
    lines.append(POLICY)
    return "\n".join(lines) + "\n"


def chromium() -> Any:
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    from tests.web.conftest import FLAGS

    options = webdriver.ChromeOptions()
    options.binary_location = shutil.which("chromium") or "chromium"
    for flag in FLAGS:
        options.add_argument(flag)
    service = Service(executable_path=shutil.which("chromedriver") or "chromedriver")
    return webdriver.Chrome(service=service, options=options)


def poll(driver: Any, script: str, within: float) -> Any:
    deadline = time.monotonic() + within
    while time.monotonic() < deadline:
        value = driver.execute_script(script)
        if value:
            return value
        time.sleep(0.02)
    raise TimeoutError(script)


def renderer_cpu(driver: Any) -> tuple[float, float]:
    """CPU seconds of the page's renderer since it started (a navigation to another site
    starts one): its main thread, and the whole process. Unlike the wall times, these do
    not grow while the shared machine's other work holds the CPU."""
    metrics = driver.execute_cdp_cmd("Performance.getMetrics", {})["metrics"]
    values = {m["name"]: float(m["value"]) for m in metrics}
    return values["ThreadTime"], values["ProcessTime"]


POSTED = "return window.WiredLayout.posting() === 0"
"""The page's layouts given to the daemon (answered), for the loads after it."""
DRAWN = (
    "const g = document.getElementById('graph');"
    " return document.querySelectorAll('g.machine').length === arguments[0] && g.dataset.drawnAt"
    " && [Number(g.dataset.drawnAt), Number(g.dataset.layoutMs)]"
)


async def ready(url: str, session: aiohttp.ClientSession, within: float) -> None:
    deadline = time.monotonic() + within
    while time.monotonic() < deadline:
        async with session.get(url + "/status") as reply:
            status = await reply.json()
        conditions = {c["type"]: c for c in status.get("conditions", [])}
        if conditions.get("Ready", {}).get("status") == "True":
            return
        await asyncio.sleep(0.5)
    raise TimeoutError("not Ready")


async def record_stream(
    url: str, session: aiohttp.ClientSession, sink: list[str], opened: asyncio.Event
) -> None:
    async with session.get(url + "/api/stream") as reply:
        data: list[str] = []
        async for raw in reply.content:
            line = raw.decode().rstrip("\n")
            if line.startswith("data: "):
                data.append(line[6:])
            elif line == "" and data:
                sink.append("\n".join(data))
                data = []
                opened.set()


Clear = Callable[[str, str], Awaitable[None]]
"""Clears one turntable side (turntable, side) behind the daemon's back."""


async def measure(copies: int, *, loads: int, repairs: int, workdir: Path) -> Result:
    """The figures over ``copies`` simulated lab cells (OPC UA servers) and ``wired run``."""
    result = Result(copies)
    topologies = replicate(load_topology(default_topology_path()), copies)
    wires = [
        (f"{w.turntable}/{w.local_capability_id}", f"{w.remote_machine}/{w.remote_capability_id}")
        for t in topologies
        for w in correct_wiring(t)
    ]
    turntables = sorted({w.turntable for t in topologies for w in correct_wiring(t)})
    driver = await asyncio.to_thread(chromium)
    try:
        with Fleet(load_topology(default_topology_path()), copies=copies, processes=4) as fleet:
            endpoints = fleet.start(within=900).endpoints
            result.servers = len(endpoints)
            path = workdir / f"spec-{copies}.yaml"
            path.write_text(spec_text(endpoints, wires, groups=copies > 1))
            async with (
                running_daemon(path, ready_within=900) as daemon,
                aiohttp.ClientSession() as session,
            ):
                await ready(daemon.url, session, within=600)

                async def clear(turntable: str, side: str) -> None:
                    async with Client(endpoints[turntable]) as client:
                        wiring = client.get_node("ns=2;s=capability/Wiring")
                        method = client.get_node("ns=2;s=capability/Wiring/ClearWiring")
                        args = [ua.Variant(x, ua.VariantType.String) for x in (side, "", "")]
                        await wiring.call_method(method, *args)

                await page_figures(
                    driver, daemon.url, session, result, loads=loads, repairs=repairs,
                    turntables=turntables, clear=clear, forget=None,
                )  # fmt: skip
    finally:
        await asyncio.to_thread(driver.quit)
    return result


async def measure_fake(copies: int, *, loads: int, repairs: int, workdir: Path) -> Result:
    """The same figures over ``tests.web.fleet.FleetPage``: the page, its document and its
    stream as ``wired run`` serves them, over a fake world instead of OPC UA servers (the
    daemon's side then costs nothing: the page's own figures, on a loaded machine)."""
    from tests.web.fleet import FleetPage

    result = Result(copies)
    driver = await asyncio.to_thread(chromium)
    try:
        fleet = FleetPage(workdir, copies=copies, groups=copies > 1)
        async with fleet as page, aiohttp.ClientSession() as session:
            result.servers = len(page.world.servers)

            async def clear(turntable: str, side: str) -> None:
                page.world.servers[turntable].capabilities[side].wires = []
                for _ in range(2):  # the pass that calls, then the pass that sees it
                    await page.settle()
                    await asyncio.sleep(0.5)  # each pass's document streamed on its own

            turntables = sorted(n for n in page.world.servers if "turntable" in n)
            await page_figures(
                driver, page.url, session, result, loads=loads, repairs=repairs,
                turntables=turntables, clear=clear, forget=page.layouts.clear,
            )  # fmt: skip
    finally:
        await asyncio.to_thread(driver.quit)
    return result


async def page_figures(
    driver: Any,
    url: str,
    session: aiohttp.ClientSession,
    result: Result,
    *,
    loads: int,
    repairs: int,
    turntables: list[str],
    clear: Clear,
    forget: Callable[[], None] | None,
) -> None:
    """The document's bytes, first, cold and warm draws, and ``repairs`` one-wire repairs;
    ``forget`` empties the daemon's layouts (None: it cannot, only the first load is one)."""
    async with session.get(url + "/api/cell") as reply:
        result.cell_bytes = len(await reply.read())
    drawn_script = DRAWN.replace("arguments[0]", str(result.servers))
    await asyncio.to_thread(driver.execute_cdp_cmd, "Performance.enable", {})
    for kind in ("first", "cold", "warm"):
        for _ in range(loads if kind != "first" or forget is not None else 1):
            if kind == "first" and forget is not None:
                forget()
            await asyncio.to_thread(driver.get, "about:blank")
            await asyncio.to_thread(driver.get, url + "/")
            drawn, layout = await asyncio.to_thread(poll, driver, drawn_script, 60)
            cpu = await asyncio.to_thread(renderer_cpu, driver)
            if kind == "first":
                await asyncio.to_thread(poll, driver, POSTED, 60)
                result.first.append(drawn)
                result.first_layouts.append(layout)
                result.cpu_first.append(cpu)
            elif kind == "cold":
                result.draws.append(drawn)
                result.layouts.append(layout)
                result.cpu_cold.append(cpu)
            else:
                result.warm.append(drawn)
                result.cpu_warm.append(cpu)
            if kind != "warm":
                await asyncio.to_thread(driver.execute_script, "localStorage.clear()")
        if kind == "cold":  # a load that keeps its layouts for the warm ones
            await asyncio.to_thread(driver.get, url + "/")
            await asyncio.to_thread(poll, driver, drawn_script, 60)
    for index in range(repairs):
        victim = turntables[(index * 7) % len(turntables)]
        side = ("NORTH_CLIENT", "SOUTH_CLIENT")[index % 2]
        ref = f"{victim}/{side}"
        updates = int(
            await asyncio.to_thread(
                driver.execute_script,
                "return Number(document.getElementById('graph').dataset.updates||0)",
            )
        )
        sink: list[str] = []
        opened = asyncio.Event()  # the whole document came: the stream is open
        recorder = asyncio.create_task(record_stream(url, session, sink, opened))
        await opened.wait()
        await clear(victim, side)
        seen_bad = False
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            await asyncio.sleep(0.05)
            states = [_state(json.loads(e), ref) for e in sink[1:]]
            seen_bad = seen_bad or any(s not in (None, "ok") for s in states)
            if seen_bad and states and states[-1] == "ok":
                break
        await asyncio.sleep(0.5)  # the events that follow the repair (a view)
        recorder.cancel()
        events = [len(e.encode()) for e in sink[1:]]
        result.events.append(len(events))
        result.event_max.append(max(events))
        result.event_sum.append(sum(events))
        after = await asyncio.to_thread(
            driver.execute_script,
            "const g = document.getElementById('graph').dataset;"
            " return [Number(g.updates||0), Number(g.updateMs||0), Number(g.updateScriptMs||0)]",
        )
        if after[0] > updates:
            result.update_ms.append(after[1])
            result.update_script_ms.append(after[2])


def _state(event: dict[str, Any], ref: str) -> str | None:
    for wire in event.get("wires", []):
        if wire.get("required") == ref:
            return str(wire.get("state"))
    return None


def row(r: Result) -> str:
    median = statistics.median

    def cpu(loads: list[tuple[float, float]]) -> str:
        main, process = (median(x[i] for x in loads) * 1000 for i in (0, 1))
        return f"CPU {main:.0f} ms main thread, {process:.0f} ms in all"

    return (
        f"| {r.servers} | {r.cell_bytes / 1024:.0f} KiB | {median(r.first):.0f} ms"
        f" (layout {median(r.first_layouts):.0f} ms; {cpu(r.cpu_first)})"
        f" | {median(r.draws):.0f} ms"
        f" (layout {median(r.layouts):.0f} ms; {cpu(r.cpu_cold)})"
        f" | {median(r.warm):.0f} ms ({cpu(r.cpu_warm)})"
        f" | {max(r.event_max) / 1024:.1f} KiB"
        f" ({median(r.events):.0f} events, {median(r.event_sum) / 1024:.1f} KiB in all) |"
        f" {median(r.update_ms or [0]):.1f} ms ({median(r.update_script_ms or [0]):.1f} ms of"
        f" script; largest {max(r.update_ms, default=0):.1f} ms) |"
    )


async def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sizes", default="1,25", help="copies of the 8-server lab cell")
    parser.add_argument("--loads", type=int, default=5)
    parser.add_argument("--repairs", type=int, default=5)
    parser.add_argument(
        "--world",
        choices=("sim", "fake"),
        default="sim",
        help="sim: OPC UA servers and wired run; fake: the page over a fake world",
    )
    options = parser.parse_args()
    how = measure if options.world == "sim" else measure_fake
    logging.getLogger("asyncua").setLevel(logging.CRITICAL)
    rows = []
    with tempfile.TemporaryDirectory() as workdir:
        for copies in (int(s) for s in options.sizes.split(",")):
            result = await how(
                copies, loads=options.loads, repairs=options.repairs, workdir=Path(workdir)
            )
            rows.append(row(result))
            print(rows[-1], flush=True)
    print(
        "| machines | /api/cell | drawn, first (median) | drawn, cold (median)"
        " | drawn, warm (median) | largest event of a repair | redraw |"
    )
    print("|---|---|---|---|---|---|---|")
    print("\n".join(rows))
    return 0


if __name__ == "__main__":
    sys.exit(asyncio.run(main()))
