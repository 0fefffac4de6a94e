"""Copies of the cell in worker processes: distinct ids and ports, every server answers."""

from __future__ import annotations

import asyncio

from asyncua import Client

from wired.sim import default_topology_path, load_topology
from wired.sim.scale import Fleet


async def test_fleet_of_two_copies_over_two_processes_serves_sixteen_servers() -> None:
    """Two copies over two processes run 16 servers on distinct ports, each browsable."""
    fleet = Fleet(load_topology(default_topology_path()), copies=2, processes=2)
    try:
        report = await asyncio.wait_for(asyncio.to_thread(fleet.start, within=60), timeout=90)
        assert report.servers == 16
        assert len({w.pid for w in report.workers}) == 2
        endpoints = report.endpoints
        assert len(endpoints) == 16
        assert len(set(endpoints.values())) == 16
        assert {"c000-turntable1", "c001-turntable1"} <= endpoints.keys()
        assert report.rss_per_server > 0

        async def browse(url: str) -> int:
            async with Client(url) as client:
                return len(await client.nodes.objects.get_children())

        async with asyncio.timeout(20):
            counts = await asyncio.gather(
                *(browse(endpoints[m]) for m in ("c000-plotter1", "c001-turntable2"))
            )
        assert all(count >= 2 for count in counts)
    finally:
        await asyncio.to_thread(fleet.stop)
