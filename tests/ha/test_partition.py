"""A partition between the leader and etcd, through a TCP proxy the test cuts: the cut-off
leader stops calling within half a lease, the other member takes over, and at no moment do
two members call (from the machines' own record of each call: its time and calling session)."""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections.abc import AsyncIterator
from pathlib import Path

import pytest

from tests.e2e.harness import Daemon, free_port, running_daemon, spec_text, wires_of
from tests.faults.support import watching
from tests.ha.etcd_process import ETCD, Cluster
from tests.ha.test_failover import LEASE, converged, leader_of, leadership, missing
from wired.sim.cell import SimulatedCell

pytestmark = pytest.mark.skipif(ETCD is None, reason="no etcd binary (Debian: etcd-server)")


class Proxy:
    """TCP from a free loopback port to ``upstream``; ``cut`` drops every byte both ways (the
    sockets stay open, as in a partition), ``heal`` forwards again."""

    def __init__(self, upstream: str) -> None:
        host, port = upstream.removeprefix("http://").rsplit(":", 1)
        self.upstream = (host, int(port))
        self.port = free_port()
        self.cut_off = False
        self._tasks: set[asyncio.Task[None]] = set()

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def cut(self) -> None:
        self.cut_off = True

    def heal(self) -> None:
        self.cut_off = False

    async def _pump(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        with contextlib.suppress(OSError):
            while data := await reader.read(65536):
                if not self.cut_off:
                    writer.write(data)
                    await writer.drain()
        writer.close()

    async def _serve(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        try:
            up_reader, up_writer = await asyncio.open_connection(*self.upstream)
        except OSError:
            writer.close()
            return
        pumps = [
            asyncio.create_task(self._pump(reader, up_writer)),
            asyncio.create_task(self._pump(up_reader, writer)),
        ]
        self._tasks.update(pumps)
        await asyncio.gather(*pumps, return_exceptions=True)
        self._tasks.difference_update(pumps)

    @contextlib.asynccontextmanager
    async def running(self) -> AsyncIterator[Proxy]:
        server = await asyncio.start_server(self._serve, "127.0.0.1", self.port)
        try:
            yield self
        finally:
            server.close()
            for task in list(self._tasks):
                task.cancel()
            await asyncio.gather(*self._tasks, return_exceptions=True)


def call_times(cell: SimulatedCell, daemon: Daemon) -> list[float]:
    """When (epoch seconds) each Wiring call of ``daemon`` reached a machine, by the
    machines' own record of the calling session."""
    prefix = f"wired {daemon.member} "
    return [r.at for _, r in cell.calls() if r.caller.startswith(prefix)]


async def test_leader_cut_from_etcd_stops_calling_and_the_other_takes_over(
    cell: SimulatedCell, etcd: Cluster, tmp_path: Path
) -> None:
    """Proxy to etcd cut: the old leader's last call precedes the new one's first, within half
    a lease of the cut; never two callers, and no exclusive provider with two consumers."""
    spec = tmp_path / "spec.yaml"
    spec.write_text(spec_text(cell, wires_of(cell)))
    lease = ("--ha-lease", f"{LEASE:g}s")
    async with (
        Proxy(etcd.members[0].url).running() as proxy,
        running_daemon(spec, "--ha-etcd", proxy.url, "--ha-id", "box-a", *lease) as cut,
    ):
        assert await leader_of([cut], within=10) is cut
        async with running_daemon(
            spec, "--ha-etcd", etcd.endpoints, "--ha-id", "box-b", *lease
        ) as other:
            assert await converged(cell)
            assert (await leadership(other))["leader"] == "box-a"
            async with watching(cell) as watch:
                proxy.cut()
                cut_at = time.time()
                # Drift all along: whoever may call repairs it.
                deadline = time.monotonic() + 3 * LEASE + 5
                while time.monotonic() < deadline and not (
                    call_times(cell, other) and not missing(cell, "turntable1", "NORTH")
                ):
                    if not missing(cell, "turntable1", "NORTH"):
                        await cell.clear_wire("turntable1", "NORTH_CLIENT")
                    await asyncio.sleep(0.5)
                assert call_times(cell, other), "the other member never called"
                assert (await leadership(other))["leading"]
                old, new = call_times(cell, cut), call_times(cell, other)
                assert max(old) <= cut_at + LEASE / 2 + 0.1, (max(old) - cut_at, LEASE / 2)
                assert max(old) < min(new)
                print(
                    f"old leader's last call {max(old) - cut_at:+.2f} s after the cut, "
                    f"new leader's first {min(new) - cut_at:+.2f} s"
                )
                proxy.heal()
                await asyncio.sleep(LEASE)
                assert not (await leadership(cut))["leading"]
                assert call_times(cell, cut) == old
            assert watch.violations == []
            assert watch.samples > 20
    assert cell.conflicts == 0
