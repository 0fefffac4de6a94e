"""A takeover while a turntable is down: the new leader takes the memory the old one kept in
etcd, so the turntable's exclusive plotter is not given to a second consumer meanwhile.

box-a leads alone; turntable1 (NORTH side on plotter1, exclusive) goes down and box-a keeps
its last-seen wires in etcd. box-b starts only then (it never saw turntable1 up), box-a is
killed, and the spec is edited so that turntable2 wants plotter1. Without the memory box-b
would give plotter1 to turntable2 at once, and turntable1 would restore its stored wire to
it on its return: two consumers. With it, box-b waits for turntable1, breaks, then makes.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.e2e.harness import running_daemon, spec_text, wires_of
from tests.faults.support import converged, sdk_listing, watching
from tests.ha.etcd_process import ETCD, Cluster, read_key
from wired.sim.cell import SimulatedCell

pytestmark = pytest.mark.skipif(ETCD is None, reason="no etcd binary (Debian: etcd-server)")


SWAP = {"plotter1": "plotter3", "plotter3": "plotter1"}


def remembered(etcd: Cluster) -> list[str]:
    """The down servers the leader's memory in etcd lists."""
    raw = read_key(etcd.url, "/wired/e2e-cell/memory")
    return sorted(json.loads(raw)["servers"]) if raw else []


def swapped(cell: SimulatedCell) -> bool:
    listing = sdk_listing(cell)
    return listing.get(("turntable1", "NORTH_CLIENT")) == [
        ("plotter3", "SyncServer")
    ] and listing.get(("turntable2", "NORTH_CLIENT")) == [("plotter1", "SyncServer")]


async def test_new_leader_keeps_a_down_turntables_plotter(
    cell: SimulatedCell, etcd: Cluster, tmp_path: Path
) -> None:
    """After a takeover while turntable1 is down, plotter1 never has two consumers."""
    spec = tmp_path / "spec.yaml"
    spec.write_text(spec_text(cell, wires_of(cell), resync="5s"))
    ha = ("--ha-etcd", etcd.endpoints, "--ha-lease", "2s")
    async with running_daemon(spec, *ha, "--ha-id", "box-a") as first:
        assert await cell.wait_until(lambda: converged(cell), within=30)
        await cell.stop_machine("turntable1")
        assert await cell.wait_until(lambda: remembered(etcd) == ["turntable1"], within=20)
        async with running_daemon(spec, *ha, "--ha-id", "box-b") as second:
            first.process.kill()
            await first.process.wait()
            spec.write_text(spec_text(cell, wires_of(cell, swap=SWAP), resync="5s"))
            async with watching(cell) as watch:
                await second.wait_for_event(
                    "ha.leadership", within=10, where=lambda e: e.get("leading") is True
                )
                given_away = await cell.wait_until(
                    lambda: (
                        sdk_listing(cell).get(("turntable2", "NORTH_CLIENT"))
                        == [("plotter1", "SyncServer")]
                    ),
                    within=3,
                )
                await cell.start_machine("turntable1")
                assert await cell.wait_until(lambda: swapped(cell), within=30), sdk_listing(cell)
            assert not given_away
            assert watch.violations == []
            assert watch.samples > 20
