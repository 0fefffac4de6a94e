"""A cold start where every server answers slowly at first: all are connected in the end,
each once, and none is torn down for another's timeout."""

from __future__ import annotations

import asyncio
from urllib.parse import urlsplit

from tests.integration.sdk_cell import gripper_server
from wired.model.cell import Server
from wired.opcua.informer import Informer, Scanned
from wired.opcua.settings import ConnectionSettings
from wired.sim.proxy import LatencyProxy

SERVERS = 12
SLOW = 0.5
"""Seconds added to every answer at first: a handshake of several round trips then takes
longer than the timeout, so the first attempts fail."""
TIMEOUT = 1.0


async def test_servers_slow_at_first_are_all_connected_once_in_the_end() -> None:
    """Twelve servers (one SDK server behind twelve proxies) answer 0.5 s late for the
    first 2 s, with a 1 s timeout and 4 connects at once: the first attempts time out, yet
    in the end every server has a session and is scanned, each session was made once, and
    they all stay up while the cell is quiet."""
    async with gripper_server() as gripper:
        port = urlsplit(gripper.url).port
        assert port is not None
        proxies = [LatencyProxy(host="127.0.0.1") for _ in range(SERVERS)]
        endpoints = {}
        for i, proxy in enumerate(proxies):
            proxy.latency = SLOW
            endpoints[f"m{i:02d}"] = f"opc.tcp://127.0.0.1:{await proxy.start(port)}"
        seen: dict[str, Server] = {}
        everyone = asyncio.Event()

        def on_server(name: str, server: Server, scanned: Scanned) -> None:
            seen[name] = server
            if len(seen) == SERVERS and all(s.reachable for s in seen.values()):
                everyone.set()

        informer = Informer(on_server=on_server, connect_limit=4)
        informer.follow(
            endpoints,
            settings={n: ConnectionSettings() for n in endpoints},
            timeouts={n: TIMEOUT for n in endpoints},
        )
        running = asyncio.create_task(informer.run())
        try:
            await asyncio.sleep(2.0)  # the slow start under test
            assert informer.pool.connects < SERVERS  # the slow start did cost attempts
            for proxy in proxies:
                proxy.latency = 0.0
            await asyncio.wait_for(everyone.wait(), 40.0)
            assert all(informer.pool.up().values())
            assert informer.pool.connects == SERVERS
            await asyncio.sleep(1.0)  # quiet: nothing is torn down or made again
            assert all(informer.pool.up().values())
            assert informer.pool.connects == SERVERS
        finally:
            informer.stop()
            await asyncio.wait_for(running, 10.0)
            for proxy in proxies:
                await proxy.stop()
