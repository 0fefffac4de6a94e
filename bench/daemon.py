"""Benchmarks of the daemon (measurements, not tests): repair latency, spec edit to
converged, and memory when governing a fleet of servers.

    PYTHONPATH=. .venv/bin/python bench/daemon.py [--repairs 50] [--fleet 25]

1. Repair: a wire is removed behind the daemon's back (in the actor, as a person with a
   client would), N times; the time until the actor lists it again. Once with the
   daemon's event subscriptions, once with resync only (``--no-events``, resync 1 s), in
   the same run.
2. Spec edit: 1 and then 50 required capabilities are moved to another provider by
   editing the spec file; the time from the write until every one is wired anew.
3. Memory: the daemon's RSS when governing a fleet of simulated cells (8 servers each).
"""

from __future__ import annotations

import argparse
import asyncio
import statistics
import sys
import tempfile
import time
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from pathlib import Path

from tests.e2e.harness import Daemon, running_daemon
from tests.integration.sdk_cell import GRIPPER, gripper_server, robot_server
from wired.actor import ActorHost, endpoint_url, new_server, stop_server


def quantiles(samples: list[float]) -> str:
    ordered = sorted(samples)
    p95 = ordered[min(len(ordered) - 1, round(0.95 * (len(ordered) - 1)))]
    return (
        f"p50 {statistics.median(ordered) * 1000:.1f} ms, p95 {p95 * 1000:.1f} ms,"
        f" max {ordered[-1] * 1000:.1f} ms (n={len(ordered)})"
    )


def spec(servers: dict[str, str], wires: list[tuple[str, str]], resync: str = "30s") -> str:
    lines = ["apiVersion: wired/v1", "kind: WiringSpec", "metadata: {name: bench}", "servers:"]
    lines += [f'  {n}: {{endpoint: "{e}"}}' for n, e in servers.items()]
    lines += ["wires:"] + [f"  - {{required: {r}, provided: {p}}}" for r, p in wires]
    lines.append(f"policy: {{prune: true, resync: {resync}}}")
    return "\n".join(lines) + "\n"


async def repair_latency(repairs: int, *, events: bool, workdir: Path) -> list[float]:
    samples = []
    async with gripper_server() as gripper, robot_server() as robot:
        path = workdir / f"repair-{events}.yaml"
        resync = "30s" if events else "1s"
        path.write_text(
            spec(
                {"robot": robot.url, "gripper": gripper.url},
                [("robot/GripperClient", "gripper/GripServer")],
                resync,
            )
        )
        args = () if events else ("--no-events",)
        async with running_daemon(path, *args):
            await _until(lambda: bool(robot.gripper_client.wires), within=20)
            for _ in range(repairs):
                await asyncio.sleep(0.05)
                await robot.host.clear_wiring("GripperClient")
                began = time.perf_counter()
                await _until(lambda: bool(robot.gripper_client.wires), within=10)
                samples.append(time.perf_counter() - began)
    return samples


@asynccontextmanager
async def many_consumers(count: int) -> AsyncIterator[tuple[ActorHost, str, str, str]]:
    """A server with ``count`` required capabilities, and two unlimited providers."""
    providers = []
    for name in ("provider_a", "provider_b"):
        server = await new_server(name=name)
        host = await ActorHost.attach(server, definitions=[GRIPPER])
        idx = await server.register_namespace(f"urn:bench:{name}")
        device = await server.nodes.objects.add_object(idx, "Gripper")
        grip = await device.add_method(idx, "Grip", lambda parent: [], [], [])
        opened = await device.add_variable(idx, "Opened", True)
        actor = await host.actor(device)
        await actor.provide("GripServer", GRIPPER.type_uri, implemented_by=[grip, opened])
        await server.start()
        providers.append(server)
    consumer = await new_server(name="consumers")
    host = await ActorHost.attach(consumer, definitions=[GRIPPER])
    idx = await consumer.register_namespace("urn:bench:consumers")
    actor = await host.actor(await consumer.nodes.objects.add_object(idx, "Robots"))
    for i in range(count):
        await actor.require(f"C{i:03d}", GRIPPER.type_uri)
    await actor.enable_wiring()
    await consumer.start()
    try:
        yield host, endpoint_url(consumer), endpoint_url(providers[0]), endpoint_url(providers[1])
    finally:
        for server in (consumer, *providers):
            await stop_server(server)


async def spec_edit_latency(count: int, moved: int, *, workdir: Path) -> float:
    async with many_consumers(count) as (host, consumers, a, b):
        servers = {"consumers": consumers, "provider_a": a, "provider_b": b}
        path = workdir / f"edit-{moved}.yaml"
        wires = [(f"consumers/C{i:03d}", "provider_a/GripServer") for i in range(count)]
        path.write_text(spec(servers, wires))
        async with running_daemon(path):
            await _until(lambda: all(_to(host, f"C{i:03d}", a) for i in range(count)), within=60)
            wires = [
                (r, "provider_b/GripServer" if i < moved else p) for i, (r, p) in enumerate(wires)
            ]
            path.write_text(spec(servers, wires))
            began = time.perf_counter()
            await _until(lambda: all(_to(host, f"C{i:03d}", b) for i in range(moved)), within=60)
            return time.perf_counter() - began


def _to(host: ActorHost, capability_id: str, endpoint: str) -> bool:
    wires = list(host.capability(capability_id).wires.values())
    return len(wires) == 1 and wires[0].wire.remote_endpoint.rstrip("/") == endpoint.rstrip("/")


async def fleet_memory(copies: int, *, workdir: Path) -> str:
    from wired.sim.right_wiring import correct_wiring
    from wired.sim.scale import Fleet, replicate
    from wired.sim.topology import default_topology_path, load_topology

    topology = load_topology(default_topology_path())
    topologies = replicate(topology, copies)
    with Fleet(topology, copies=copies, processes=4) as fleet:
        report = fleet.start()
        endpoints = report.endpoints
        wires = [
            (
                f"{w.turntable}/{w.local_capability_id}",
                f"{w.remote_machine}/{w.remote_capability_id}",
            )
            for topology in topologies
            for w in correct_wiring(topology)
        ]
        path = workdir / "fleet.yaml"
        path.write_text(spec(dict(endpoints), wires))
        async with running_daemon(path, ready_within=120) as daemon:
            began = time.perf_counter()
            await _converged(daemon, within=300)
            converged = time.perf_counter() - began
            rss = _rss(daemon.process.pid)
        return (
            f"{len(endpoints)} servers, {len(wires)} wires:"
            f" converged {converged:.1f} s after ready;"
            f" daemon RSS {rss / 2**20:.0f} MiB"
        )


async def _converged(daemon: Daemon, *, within: float) -> None:
    deadline = time.monotonic() + within
    while time.monotonic() < deadline:
        document = await daemon.status()
        ready = [c for c in document["conditions"] if c["type"] == "Ready"]
        if ready and ready[0]["status"] == "True":
            return
        await asyncio.sleep(0.5)
    raise TimeoutError("the fleet did not converge")


def _rss(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) * 1024
    return 0


async def _until(condition: object, *, within: float) -> None:
    deadline = time.monotonic() + within
    while not condition():  # type: ignore[operator]
        if time.monotonic() > deadline:
            raise TimeoutError("condition not met")
        await asyncio.sleep(0.001)


async def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repairs", type=int, default=50)
    parser.add_argument("--fleet", type=int, default=25, help="copies of the 8-server cell")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        workdir = Path(folder)
        with_events = await repair_latency(args.repairs, events=True, workdir=workdir)
        print(f"repair, with subscriptions:      {quantiles(with_events)}", flush=True)
        resync_only = await repair_latency(args.repairs, events=False, workdir=workdir)
        print(f"repair, resync only (1 s):       {quantiles(resync_only)}", flush=True)
        for moved in (1, 50):
            took = await spec_edit_latency(50, moved, workdir=workdir)
            print(f"spec edit to converged, {moved:>2} rewired: {took * 1000:.0f} ms", flush=True)
        if args.fleet:
            print(f"fleet: {await fleet_memory(args.fleet, workdir=workdir)}", flush=True)


if __name__ == "__main__":
    sys.exit(asyncio.run(main()))
