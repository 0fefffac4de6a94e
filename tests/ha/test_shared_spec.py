"""Active/standby members share one desired state: the cell's spec in etcd, never a file's."""

from __future__ import annotations

import asyncio
import contextlib
import hashlib
import time
from collections.abc import AsyncIterator
from pathlib import Path
from typing import Any

import pytest
from structlog.testing import capture_logs

from tests.e2e.harness import Daemon, running_daemon, spec_text, wires_of
from tests.ha.etcd_process import ETCD, Cluster, running_etcd
from tests.ha.test_failover import LEASE, calls, leader_of
from wired.ha.elector import Elector, HaSettings
from wired.ha.etcd import EtcdClient
from wired.ha.spec import SharedSpec, compare_with_cell
from wired.observability.events import EventLog
from wired.observability.logging import get_logger
from wired.sim.cell import SimulatedCell
from wired.spec import LoadedSpec, load_spec_bytes

pytestmark = [
    pytest.mark.skipif(ETCD is None, reason="no etcd binary (Debian: etcd-server)"),
    pytest.mark.timeout(180),
]


def swapped(cell: SimulatedCell) -> list[tuple[str, str]]:
    """The lab cell's wires with turntable1's NORTH and SOUTH plotters swapped."""
    wires = dict(wires_of(cell))
    north, south = "turntable1/NORTH_CLIENT", "turntable1/SOUTH_CLIENT"
    wires[north], wires[south] = wires[south], wires[north]
    return list(wires.items())


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@contextlib.asynccontextmanager
async def member(spec: Path, etcd: Cluster, name: str) -> AsyncIterator[Daemon]:
    """One ``wired run --ha-etcd`` on its own spec file."""
    args = ("--ha-etcd", etcd.endpoints, "--ha-id", name, "--ha-lease", f"{LEASE:g}s")
    async with running_daemon(spec, *args) as daemon:
        yield daemon


async def cell_spec(daemon: Daemon) -> dict[str, Any]:
    document = await daemon.status()
    shared: dict[str, Any] = document["cellSpec"]
    return shared


async def condition(daemon: Daemon, kind: str) -> dict[str, Any]:
    document = await daemon.status()
    found: dict[str, Any] = next(c for c in document["conditions"] if c["type"] == kind)
    return found


async def eventually(check: Any, *, within: float) -> None:
    """Until ``await check()`` is true (polled), or AssertionError."""
    deadline = time.monotonic() + within
    while not await check():
        assert time.monotonic() < deadline, "not seen in time"
        await asyncio.sleep(0.1)


def wired_to(cell: SimulatedCell, turntable: str, side: str) -> str | None:
    active = cell.side(turntable, side).wire
    if active is None:
        return None
    endpoint = active.wire.remote_endpoint.rstrip("/")
    return next(m for m in cell.machines if cell.endpoint(m).rstrip("/") == endpoint)


async def test_differing_files_are_said_and_a_failover_makes_no_call(
    cell: SimulatedCell, etcd: Cluster, tmp_path: Path
) -> None:
    """box-b's file swaps turntable1's plotters: both members name box-b out of sync, the
    cell follows box-a's published spec, and kill -9 of the leader makes box-b lead
    without a single Wiring call."""
    first, second = tmp_path / "a.yaml", tmp_path / "b.yaml"
    first.write_text(spec_text(cell, wires_of(cell)))
    second.write_text(spec_text(cell, swapped(cell)))
    async with member(first, etcd, "box-a") as a:
        await eventually(lambda: _digest_is(a, digest(first)), within=10)
        async with member(second, etcd, "box-b") as b:
            assert await cell.wait_until(
                lambda: wired_to(cell, "turntable1", "NORTH") == "plotter1", within=30
            )
            await eventually(lambda: _out_of_sync(a, ["box-b"]), within=10)
            await eventually(lambda: _out_of_sync(b, ["box-b"]), within=10)
            assert (await condition(b, "SpecInSync"))["status"] == "False"
            assert (await condition(b, "SpecInSync"))["reason"] == "FileDiffers"
            assert (await condition(a, "SpecInSync"))["status"] == "True"
            assert (await cell_spec(b))["digest"] == digest(first)
            _, metrics = await b.get("/metrics")
            assert "wired_spec_in_sync 0.0" in metrics
            leader = await leader_of([a, b], within=10)
            assert leader is a
            before = calls(cell, b)
            a.process.kill()
            await a.process.wait()
            await eventually(lambda: _leads(b), within=4 * LEASE + 3)
            await eventually(lambda: _ready(b), within=10)
            assert calls(cell, b) == before == 0
            assert wired_to(cell, "turntable1", "NORTH") == "plotter1"
            assert wired_to(cell, "turntable1", "SOUTH") == "plotter2"
    assert cell.conflicts == 0


async def test_an_edit_of_either_file_becomes_the_cell_spec_on_both(
    cell: SimulatedCell, etcd: Cluster, tmp_path: Path
) -> None:
    """The standby's file is edited: it is proposed, both members follow it, the leader
    rewires the cell to it, and the member whose file it is not says so."""
    first, second = tmp_path / "a.yaml", tmp_path / "b.yaml"
    text = spec_text(cell, wires_of(cell))
    first.write_text(text)
    second.write_text(text)
    async with member(first, etcd, "box-a") as a:
        await eventually(lambda: _digest_is(a, digest(first)), within=10)
        async with member(second, etcd, "box-b") as b:
            assert await cell.wait_until(
                lambda: wired_to(cell, "turntable1", "NORTH") == "plotter1", within=30
            )
            edited = tmp_path / "b.new"
            edited.write_text(spec_text(cell, swapped(cell)))
            edited.replace(second)
            await eventually(lambda: _digest_is(a, digest(second)), within=10)
            await eventually(lambda: _digest_is(b, digest(second)), within=10)
            assert await cell.wait_until(
                lambda: wired_to(cell, "turntable1", "NORTH") == "plotter2", within=30
            )
            assert (await cell_spec(a))["generation"] == 2
            await eventually(lambda: _out_of_sync(b, ["box-a"]), within=10)
            assert (await condition(a, "SpecInSync"))["status"] == "False"
            assert b.named("spec.proposed")
    # No conflict is asserted: swapping a running turntable's plotters may meet a pallet in
    # the middle of a handover (break before make holds for the wires, not for the pallet).


async def test_a_proposal_on_an_old_revision_is_refused(tmp_path: Path) -> None:
    """box-b's edit, proposed on the revision it saw before box-a's accepted edit, is
    refused with both digests: the cell keeps box-a's, and box-b says it was refused."""
    text = SPEC.format(plotter="plotter1")
    with running_etcd(tmp_path) as etcd:
        a, b = shared(etcd.url, "box-a"), shared(etcd.url, "box-b")
        with capture_logs() as logs:
            try:
                await a.file_read(*spec_bytes(text), edited=False)  # publishes: etcd was empty
                await b.file_read(*spec_bytes(text), edited=False)  # finds it: in sync
                assert b.sync().in_sync
                assert a.cell is not None
                assert b.cell is not None
                first = a.cell.revision
                edit_a = spec_bytes(SPEC.format(plotter="plotter2"))
                await a.file_read(*edit_a, edited=True)
                assert a.cell.loaded.digest == edit_a[0].digest
                assert a.cell.revision > first
                edit_b = spec_bytes(SPEC.format(plotter="plotter3"))
                await b.file_read(*edit_b, edited=True)  # b last saw ``first``
            finally:
                await a._elector.client.close()
                await b._elector.client.close()
        refused = [e for e in logs if e["event"] == "spec.proposal_refused"]
        assert len(refused) == 1
        assert refused[0]["file_digest"] == edit_b[0].digest[:12]
        assert refused[0]["cell_digest"] == edit_a[0].digest[:12]
        sync = b.sync()
        assert not sync.in_sync
        assert sync.cell_digest == edit_a[0].digest
        assert sync.refused is not None
        assert b.cell.generation == 2


SPEC = """\
apiVersion: wired/v1
kind: WiringSpec
metadata: {{name: unit}}
servers:
  turntable1: {{endpoint: "opc.tcp://127.0.0.1:4841"}}
  {plotter}: {{endpoint: "opc.tcp://127.0.0.1:4842"}}
wires:
  - {{required: turntable1/NORTH_CLIENT, provided: {plotter}/SyncServer}}
"""


def spec_bytes(text: str) -> tuple[LoadedSpec, bytes]:
    loaded = load_spec_bytes(text.encode("utf-8"), source="spec.yaml")
    return loaded, loaded.raw


def shared(url: str, member: str) -> SharedSpec:
    settings = HaSettings((url,), member, lease=4.0)
    elector = Elector(
        client=EtcdClient(settings.endpoints, timeout=1.0),
        settings=settings,
        spec=lambda: "unit",
        log=get_logger("wired.ha"),
    )
    log = get_logger("wired.ha")
    return SharedSpec(elector=elector, spec=lambda: "unit", log=log, events=EventLog(log=log))


async def _digest_is(daemon: Daemon, expected: str) -> bool:
    return (await cell_spec(daemon)).get("digest") == expected


async def _out_of_sync(daemon: Daemon, members: list[str]) -> bool:
    return (await cell_spec(daemon)).get("outOfSync") == members


async def _leads(daemon: Daemon) -> bool:
    return bool((await daemon.status())["leadership"]["leading"])


async def _ready(daemon: Daemon) -> bool:
    return (await condition(daemon, "Ready"))["status"] == "True"


async def test_plan_shows_how_a_file_differs_from_the_cells_spec(tmp_path: Path) -> None:
    """``wired plan --ha-etcd``'s comparison: none in etcd, the same file, and a file that
    differs shown as a unified diff from the cell's spec to the file."""
    first = spec_bytes(SPEC.format(plotter="plotter1"))
    edited = spec_bytes(SPEC.format(plotter="plotter2"))
    with running_etcd(tmp_path) as etcd:
        endpoints = (etcd.url,)
        none = await compare_with_cell(endpoints, name="unit", loaded=first[0])
        assert "holds no spec for cell unit" in none
        a = shared(etcd.url, "box-a")
        try:
            await a.file_read(*first, edited=False)
        finally:
            await a._elector.client.close()
        same = await compare_with_cell(endpoints, name="unit", loaded=first[0])
        assert same.startswith("spec.yaml is the cell's spec in etcd")
        differs = await compare_with_cell(endpoints, name="unit", loaded=edited[0])
        assert differs.startswith("spec.yaml differs from the cell's spec in etcd")
        assert "-  plotter1: " in differs
        assert "+  plotter2: " in differs
        assert "generation 1, by box-a" in differs


async def test_a_proposal_waits_while_etcd_does_not_answer_and_is_made_after(
    tmp_path: Path,
) -> None:
    """An edit proposed while etcd is frozen changes nothing and is kept (the member keeps
    following the spec it read); once etcd answers, the next refresh makes the proposal."""
    first = spec_bytes(SPEC.format(plotter="plotter1"))
    edited = spec_bytes(SPEC.format(plotter="plotter2"))
    with running_etcd(tmp_path) as etcd:
        a = shared(etcd.url, "box-a")
        try:
            await a.file_read(*first, edited=False)
            assert a.cell is not None
            etcd.freeze()
            try:
                await a.file_read(*edited, edited=True)  # etcd does not answer: it waits
                assert a.cell.loaded.digest == first[0].digest
                assert not a.sync().in_sync
            finally:
                etcd.thaw()
            await a.refresh()
            assert a.cell.loaded.digest == edited[0].digest
            assert a.cell.generation == 2
            assert a.sync().in_sync
        finally:
            await a._elector.client.close()
