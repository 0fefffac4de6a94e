"""A garbage server governed beside the simulated cell: findings and failed calls, no crash.

Raw asyncua adds to an SDK actor what no SDK would build: a capability without Type, one
whose Provided and MaxWirings have the wrong data types, two capabilities with one Id, an
Organizes cycle, a folder of 3000 objects, and a SetWiring that takes no arguments and
answers text. One of the cell's plotters is malformed in the running cell as well. The
daemon must report all that, keep the eight correct wires of the cell, and stay small.

The garbage server runs in a process of its own, as it would on a machine of its own: each
of the daemon's whole scans of its 3,000 objects costs the server a second or more of CPU,
which in the test's process starved the cell's servers of their answers.
"""

from __future__ import annotations

import asyncio
import contextlib
import multiprocessing
import time
from collections.abc import AsyncIterator
from dataclasses import dataclass
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

from asyncua import Server, ua

from tests.e2e.harness import running_daemon, wires_of
from tests.faults.support import calls, converged, rss_kib, spec_for
from tests.integration.test_discovery_garbage import add_objects, capability
from tests.waits import eventually
from wired.actor import ActorHost, endpoint_url, new_server
from wired.sim.cell import start_cell
from wired.sim.faults import Malformation

TYPE = "urn:test:t:1"
RSS_LIMIT_KIB = 300 * 1024
"""The daemon's resident memory with the garbage server governed: bounded, not growing."""
PASSES = 6
"""Scans of the garbage server (one per 2 s resync) that the daemon is watched for."""


async def garbage_server(tmp_path: Path) -> Server:
    """The SDK actor ``Robot`` (Client requires Source) with garbage added beside it."""
    server: Server = await new_server(name="garbage")
    host = await ActorHost.attach(server, state_dir=tmp_path / "garbage", definitions=[])
    ns = await server.register_namespace("urn:test:garbage")
    robot = await host.actor(await server.nodes.objects.add_object(ns, "Robot"))
    await robot.require("Client", TYPE)
    await robot.provide("Source", TYPE, max_wirings=1)
    wiring = await robot.enable_wiring()
    folder = None
    for child in await server.get_node(robot.node.nodeid).get_children():
        if (await child.read_browse_name()).Name == "Capabilities":
            folder = child
    assert folder is not None
    untyped = await folder.add_object(ns, "Untyped")
    await untyped.add_property(ns, "Id", "Untyped")
    await untyped.add_property(ns, "Provided", True)
    await untyped.add_folder(ns, "Wirings")
    badly = await folder.add_object(ns, "BadlyTyped")
    await badly.add_property(ns, "Id", "BadlyTyped")
    await badly.add_property(ns, "Type", TYPE)
    await badly.add_property(ns, "Provided", "yes")
    await badly.add_property(ns, "MaxWirings", "one")
    await badly.add_folder(ns, "Wirings")
    await capability(folder, ns, "Twice")
    twice = await capability(folder, ns, "TwiceAgain")
    await (await twice.get_child(f"{ns}:Id")).write_value("Twice")
    loop = await server.nodes.objects.add_object(ns, "Loop")
    inner = await loop.add_object(ns, "Inner")
    await inner.add_reference(loop.nodeid, ua.ObjectIds.Organizes)
    big = await server.nodes.objects.add_folder(ns, "Big")
    await add_objects(server, big.nodeid, ns, [f"Item{n}" for n in range(3000)])

    async def wrong(parent: ua.NodeId, *args: Any) -> list[ua.Variant]:
        return [ua.Variant("sure, whatever you say", ua.VariantType.String)]

    for method in await server.get_node(wiring.node_id).get_children():
        if (await method.read_browse_name()).Name == "SetWiring":
            await method.write_attribute(ua.AttributeIds.Executable, ua.DataValue(True))
            server.link_method(method, wrong)
            inputs = await method.get_child("0:InputArguments")
            await inputs.write_value(ua.Variant([], ua.VariantType.ExtensionObject))
    await server.start()
    await host.start()
    return server


def _serve_garbage(state_dir: str, answer: Connection) -> None:
    """A child process's life: the garbage server, its endpoint sent back, until terminated."""

    async def serve() -> None:
        server = await garbage_server(Path(state_dir))
        answer.send(endpoint_url(server))
        await asyncio.Event().wait()

    asyncio.run(serve())


@contextlib.asynccontextmanager
async def garbage_process(tmp_path: Path) -> AsyncIterator[str]:
    """The garbage server in a process of its own: its endpoint; stopped however the test ends."""
    context = multiprocessing.get_context("spawn")
    ours, theirs = context.Pipe()
    process = context.Process(target=_serve_garbage, args=(str(tmp_path), theirs), daemon=True)
    process.start()
    try:
        started = await asyncio.to_thread(ours.poll, 60)
        assert started, "the garbage server did not start within 60 s"
        url: str = ours.recv()
        yield url
    finally:
        process.terminate()
        await asyncio.to_thread(process.join, 10)
        if process.is_alive():
            process.kill()


@dataclass
class Seen:
    """What a daemon governing the garbage server beside the cell showed."""

    alive: bool
    healthz: int
    converged: bool
    rss_kib: int
    drift: set[str]
    garbage_calls: int
    failed_passes: int


async def governed_garbage(tmp_path: Path) -> Seen:
    """Run the daemon for ``PASSES`` scans of the garbage server (~12 s) beside the cell (two
    plotters malformed)."""
    async with garbage_process(tmp_path) as url, start_cell() as cell:
        await cell.malform("plotter4", Malformation.PROVIDED_WRONG_TYPE)
        await cell.malform("plotter3", Malformation.MISSING_ID)
        spec = tmp_path / "spec.yaml"
        text = spec_for(cell, wires_of(cell), timeout="5s", resync="2s")
        text = text.replace(
            "wires:",
            f'  garbage: {{endpoint: "{url}"}}\nwires:\n'
            "  - {required: garbage/Client, provided: garbage/Source}\n"
            "  - {required: garbage/Twice, provided: garbage/BadlyTyped}",
            1,
        )
        spec.write_text(text)
        async with running_daemon(spec) as daemon:
            assert await cell.wait_until(lambda: converged(cell), within=30)
            began, scanned = time.time(), (await daemon.scans())["garbage"]

            async def passes_over_the_garbage() -> bool:
                return (await daemon.scans())["garbage"] >= scanned + PASSES

            await eventually(
                passes_over_the_garbage,
                within=PASSES * 2 * 8,  # a whole scan of 3,000 objects: seconds under load
                interval=0.2,
                what=f"{PASSES} more scans of the garbage server (resync 2 s)",
            )
            seen = Seen(
                alive=daemon.process.returncode is None,
                healthz=(await daemon.get("/healthz"))[0],
                converged=converged(cell),
                rss_kib=rss_kib(daemon.process.pid),
                drift={f"{e['capability']}:{e['kind']}" for e in daemon.named("drift.detected")},
                garbage_calls=len(
                    [c for c in calls(daemon, since=began) if c["server"] == "garbage"]
                ),
                failed_passes=len(daemon.named("reconcile.failed")),
            )
    return seen


async def test_garbage_server_is_reported_and_the_cell_stays_wired(tmp_path: Path) -> None:
    """Drift for the garbage, the cell's own eight wires made, the daemon alive, no failed
    pass, and its memory bounded after many passes."""
    seen = await governed_garbage(tmp_path)
    assert seen.alive
    assert seen.healthz == 200
    assert seen.failed_passes == 0
    assert seen.converged
    assert "Twice:CapabilityMissing" in seen.drift  # BadlyTyped is no capability
    assert "Client:MissingWire" in seen.drift
    assert seen.rss_kib <= RSS_LIMIT_KIB


async def test_set_wiring_that_answers_text_and_does_nothing_is_not_called_each_pass(
    tmp_path: Path,
) -> None:
    """A SetWiring with the wrong signature answering text is not called again and again:
    at most 6 calls over six passes, 2 s apart (the backoff of 0.5, 1, 2, 4 s)."""
    seen = await governed_garbage(tmp_path)
    assert seen.garbage_calls <= 6
