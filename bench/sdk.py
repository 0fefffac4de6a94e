"""Benchmark of the SDK: server start with and without the cache, SetWiring round trip.

Run: ``.venv/bin/python bench/sdk.py``. Prints medians and 95th percentiles; it asserts
nothing (it is a measurement, not a test).
"""

from __future__ import annotations

import asyncio
import statistics
import tempfile
import time
from pathlib import Path

from asyncua import Client, Server, ua

from tests.integration.sdk_cell import call, gripper_server, robot_server
from wired.actor import new_server, stop_server


def quantiles(samples: list[float]) -> str:
    ordered = sorted(samples)
    p95 = ordered[int(0.95 * (len(ordered) - 1))]
    p50 = statistics.median(ordered)
    return f"p50 {p50 * 1000:.1f} ms, p95 {p95 * 1000:.1f} ms (n={len(ordered)})"


async def start_times(runs: int) -> None:
    plain, cached = [], []
    with tempfile.TemporaryDirectory() as cache:
        await stop_server(await _started(await new_server(name="warm", cache_dir=Path(cache))))
        for _ in range(runs):
            t = time.perf_counter()
            server = Server()
            await server.init()
            server.set_endpoint("opc.tcp://127.0.0.1:0/")
            server.set_security_policy([ua.SecurityPolicyType.NoSecurity])
            await server.start()
            plain.append(time.perf_counter() - t)
            await stop_server(server)
            t = time.perf_counter()
            server = await _started(await new_server(name="cached", cache_dir=Path(cache)))
            cached.append(time.perf_counter() - t)
            t = time.perf_counter()
            await stop_server(server)
    print(f"server start, asyncua default: {quantiles(plain)}")
    print(f"server start, wired.actor.new_server (cache): {quantiles(cached)}")


async def _started(server: Server) -> Server:
    await server.start()
    return server


async def set_wiring_round_trip(calls: int) -> None:
    samples = []
    async with gripper_server() as gripper, robot_server() as robot, Client(robot.url) as client:
        args = ("GripperClient", "GripServer", gripper.url, gripper.capability.node_id, "")
        for _ in range(calls):
            t = time.perf_counter()
            result = await call(client, robot.wiring, "SetWiring", *args)
            samples.append(time.perf_counter() - t)
            assert result.StatusCode.is_good()
    what = "SetWiring round trip (incl. remote check: connect, browse, read, resolve)"
    print(f"{what}: {quantiles(samples)}")


async def main() -> None:
    await start_times(5)
    await set_wiring_round_trip(200)


if __name__ == "__main__":
    asyncio.run(main())
