"""``wired run --state-dir``: a restart of the daemon while a turntable is down.

turntable1's NORTH side uses plotter1 (exclusive, MaxWirings 1). turntable1 goes down, the
daemon is stopped, and the spec is edited to swap plotter1 and plotter3 between the two
turntables: now turntable2 wants plotter1. A daemon that forgot what turntable1 had would
give plotter1 to turntable2 at once; turntable1 restores its stored wire to plotter1 when
it comes back, and for a while the plotter has two consumers. With the state directory the
restarted daemon remembers, waits for turntable1, breaks its wire, then makes the new ones.

Consumers are counted from the turntables' side: a plotter has no Wiring endpoint and lists
no wires (its Wirings folder stays empty). Two observers run through the whole episode: the
actors' own records, sampled in process (an exact snapshot every 20 ms), and a plain asyncua
client reading the turntables' Wirings folders as any OPC UA client would.

Run without ``--state-dir`` (``restart_while_down(..., state_dir=None)``), the episode fails
every time (5 of 5 runs): turntable2 is given plotter1 while turntable1 is down, and once
turntable1 is back both list plotter1 for about half a second (19 to 25 in-process samples)
before the daemon breaks one; the simulated plotter reports "two robots in one machine".
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import time
from collections import Counter
from collections.abc import AsyncIterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
from asyncua import Client

from tests.e2e.harness import running_daemon, spec_text, wires_of
from tests.faults.support import converged, machine_at, sdk_listing, watching
from wired.sim.cell import SimulatedCell, start_cell

pytestmark = [pytest.mark.slow, pytest.mark.timeout(180)]

TURNTABLES = ("turntable1", "turntable2")
PLOTTER_SIDES = ("NORTH_CLIENT", "SOUTH_CLIENT")
SWAP = {"plotter1": "plotter3", "plotter3": "plotter1"}
"""turntable1/NORTH_CLIENT -> plotter3 and turntable2/NORTH_CLIENT -> plotter1."""


@pytest.fixture
async def cell() -> AsyncIterator[SimulatedCell]:
    async with start_cell() as running:
        yield running


# ------------------------------------------------------------------ over OPC UA


class Lister:
    """A plain asyncua client on one turntable: the machines its plotter sides list."""

    def __init__(self, cell: SimulatedCell, turntable: str) -> None:
        self.cell = cell
        self.url = cell.endpoint(turntable)
        self.folders = [
            f"{cell.capability_node_id(turntable, side)}/Wirings" for side in PLOTTER_SIDES
        ]
        self.client: Client | None = None
        self.next_attempt = 0.0

    async def listed(self) -> list[str]:
        """The machines listed now; none while the turntable does not answer."""
        if self.client is None:
            if time.monotonic() < self.next_attempt:
                return []
            self.next_attempt = time.monotonic() + 0.3
            client = Client(self.url, timeout=1)
            try:
                await asyncio.wait_for(client.connect(), timeout=1)
            except Exception:  # refused, timed out, or asyncua's errors of a handshake cut off
                return []
            self.client = client
        try:
            return await asyncio.wait_for(self._read(self.client), timeout=1)
        except Exception:  # the turntable went away: read again once it answers
            client, self.client = self.client, None
            with contextlib.suppress(Exception):
                await asyncio.wait_for(client.disconnect(), timeout=1)
            return []

    async def _read(self, client: Client) -> list[str]:
        machines = []
        for folder in self.folders:
            for wire in await client.get_node(folder).get_children():
                endpoint = await (await wire.get_child("2:RemoteEndpoint")).read_value()
                machines.append(machine_at(self.cell, str(endpoint)))
        return machines

    async def close(self) -> None:
        if self.client is not None:
            with contextlib.suppress(Exception):
                await asyncio.wait_for(self.client.disconnect(), timeout=1)


@dataclass
class OpcuaWatch:
    """Reads turntable1, turntable2, turntable1 again, over and over: a plotter listed in
    all three reads had two consumers at the moment turntable2 was read."""

    cell: SimulatedCell
    violations: list[str] = field(default_factory=list)
    rounds: int = 0

    async def run(self) -> None:
        first, second = (Lister(self.cell, t) for t in TURNTABLES)
        try:
            before = await first.listed()
            while True:
                middle = await second.listed()
                after = await first.listed()
                # turntable1's wires in both of its reads, and turntable2's in between.
                users = (Counter(before) & Counter(after)) + Counter(middle)
                self.violations += [
                    f"{machine} listed by {n} plotter sides"
                    for machine, n in users.items()
                    if n > 1 and machine.startswith("plotter")
                ]
                self.rounds += 1
                before = after
                await asyncio.sleep(0.02)
        finally:
            await first.close()
            await second.close()


@contextlib.asynccontextmanager
async def watching_opcua(cell: SimulatedCell) -> AsyncIterator[OpcuaWatch]:
    watch = OpcuaWatch(cell)
    task = asyncio.create_task(watch.run())
    try:
        yield watch
    finally:
        task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await task


# ------------------------------------------------------------------ the episode


@dataclass
class Episode:
    """What the observers saw from the daemon's restart until the cell had converged."""

    in_process: list[str]
    over_opcua: list[str]
    samples: int
    violating_samples: int
    """In-process samples (20 ms apart) with an exclusive provider used twice."""
    rounds: int
    given_away_while_down: bool
    """turntable2 listed plotter1 while turntable1 was still down."""
    memory_at_restart: dict[str, Any] | None
    memory_at_end: dict[str, Any] | None


def swapped(cell: SimulatedCell) -> bool:
    """Both NORTH sides are wired as the edited spec says (in process)."""
    listing = sdk_listing(cell)
    return listing.get(("turntable1", "NORTH_CLIENT")) == [
        ("plotter3", "SyncServer")
    ] and listing.get(("turntable2", "NORTH_CLIENT")) == [("plotter1", "SyncServer")]


def memory_of(state_dir: Path | None) -> dict[str, Any] | None:
    """The daemon's memory file of the harness's spec (e2e-cell), if there is one."""
    path = state_dir / "e2e-cell.memory.json" if state_dir is not None else None
    if path is None or not path.exists():
        return None
    document: dict[str, Any] = json.loads(path.read_text())
    return document


def remembers(state_dir: Path | None, server: str) -> bool:
    document = memory_of(state_dir)
    return document is not None and server in document["servers"]


async def restart_while_down(
    cell: SimulatedCell, tmp_path: Path, *, state_dir: Path | None
) -> Episode:
    """The episode of the module's docstring; ``state_dir`` None runs it without persistence."""
    spec = tmp_path / "spec.yaml"
    spec.write_text(spec_text(cell, wires_of(cell), resync="5s"))
    options = ("--state-dir", str(state_dir)) if state_dir is not None else ()
    async with running_daemon(spec, *options) as first:
        assert await cell.wait_until(lambda: converged(cell), within=30)
        await cell.stop_machine("turntable1")
        await first.wait_for_event(
            "server.down", within=20, where=lambda e: e.get("server") == "turntable1"
        )
        if state_dir is not None:
            assert await cell.wait_until(lambda: remembers(state_dir, "turntable1"), within=10)
    memory_at_restart = memory_of(state_dir)
    spec.write_text(spec_text(cell, wires_of(cell, swap=SWAP), resync="5s"))
    async with watching(cell) as in_process, watching_opcua(cell) as over_opcua:
        async with running_daemon(spec, *options) as second:
            await second.wait_for_event("spec.loaded", within=10)
            given_away = await cell.wait_until(
                lambda: (
                    sdk_listing(cell).get(("turntable2", "NORTH_CLIENT"))
                    == [("plotter1", "SyncServer")]
                ),
                within=3,
            )
            await cell.start_machine("turntable1")
            assert await cell.wait_until(lambda: swapped(cell), within=40), sdk_listing(cell)
            await asyncio.sleep(1.0)  # a late flip would show here
            assert swapped(cell)
        return Episode(
            in_process=sorted(set(in_process.violations)),
            over_opcua=sorted(set(over_opcua.violations)),
            samples=in_process.samples,
            violating_samples=len(in_process.violations),
            rounds=over_opcua.rounds,
            given_away_while_down=given_away,
            memory_at_restart=memory_at_restart,
            memory_at_end=memory_of(state_dir),
        )


async def test_restart_while_a_turntable_is_down_never_gives_its_plotter_a_second_consumer(
    cell: SimulatedCell, tmp_path: Path
) -> None:
    """With --state-dir, a daemon restarted while turntable1 is down keeps plotter1 for it:
    at no sample does plotter1 have two consumers, and the swapped spec is reached."""
    state_dir = tmp_path / "state"
    episode = await restart_while_down(cell, tmp_path, state_dir=state_dir)
    assert episode.in_process == []
    assert episode.over_opcua == []
    assert episode.samples > 50
    assert episode.rounds > 20
    assert not episode.given_away_while_down
    assert episode.memory_at_restart is not None
    assert list(episode.memory_at_restart["servers"]) == ["turntable1"]
    assert episode.memory_at_end is not None
    assert episode.memory_at_end["servers"] == {}  # turntable1 seen again: forgotten
