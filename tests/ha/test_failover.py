"""Active/standby ``wired run`` on a real etcd over the simulated cell: one caller at a time."""

from __future__ import annotations

import asyncio
import contextlib
import signal
import time
from collections.abc import AsyncIterator
from pathlib import Path

import pytest

from tests.e2e.harness import Daemon, running_daemon, spec_text, wires_of
from tests.ha.etcd_process import ETCD, Cluster
from wired.sim.cell import SimulatedCell

pytestmark = pytest.mark.skipif(ETCD is None, reason="no etcd binary (Debian: etcd-server)")

LEASE = 2.0
"""Seconds: etcd's shortest practical lease keeps the file quick."""


@contextlib.asynccontextmanager
async def members(spec: Path, etcd: Cluster, *names: str) -> AsyncIterator[list[Daemon]]:
    """One ``wired run --ha-etcd`` per name, all on ``spec``."""
    async with contextlib.AsyncExitStack() as stack:
        daemons = []
        for name in names:
            args = ("--ha-etcd", etcd.endpoints, "--ha-id", name, "--ha-lease", f"{LEASE:g}s")
            daemons.append(await stack.enter_async_context(running_daemon(spec, *args)))
        try:
            yield daemons
        finally:
            for daemon in daemons:  # a frozen member must be able to stop
                if daemon.process.returncode is None:
                    daemon.process.send_signal(signal.SIGCONT)


def calls(cell: SimulatedCell, daemon: Daemon) -> int:
    """Wiring calls the machines received from this member's sessions, by their own record
    (``wired <member> Session<n>``), not by what the member says it did."""
    prefix = f"wired {daemon.member} "
    return sum(1 for _, record in cell.calls() if record.caller.startswith(prefix))


async def leadership(daemon: Daemon) -> dict[str, object]:
    document = await daemon.status()
    leading: dict[str, object] = document["leadership"]
    return leading


async def leader_of(daemons: list[Daemon], *, within: float) -> Daemon:
    """The one member that leads, waited for; fails if two do."""
    deadline = time.monotonic() + within
    while time.monotonic() < deadline:
        alive = [d for d in daemons if d.process.returncode is None]
        states = [await leadership(d) for d in alive]
        leading = [d for d, s in zip(alive, states, strict=True) if s["leading"]]
        assert len(leading) <= 1, states
        if leading:
            return leading[0]
        await asyncio.sleep(0.1)
    raise AssertionError(f"no leader within {within} s")


def missing(cell: SimulatedCell, turntable: str, side: str) -> bool:
    return cell.side(turntable, side).wire is None


async def converged(cell: SimulatedCell) -> bool:
    return await cell.wait_until(
        lambda: all(
            not missing(cell, t, s) for t, s in [("turntable1", "NORTH"), ("turntable2", "NORTH")]
        ),
        within=30,
    )


async def test_one_leader_repairs_and_the_standby_calls_nothing(
    cell: SimulatedCell, etcd: Cluster, tmp_path: Path
) -> None:
    """Two members: exactly one leads and wires the cell; a wire removed is repaired by it alone."""
    spec = tmp_path / "spec.yaml"
    spec.write_text(spec_text(cell, wires_of(cell)))
    async with members(spec, etcd, "box-a", "box-b") as daemons:
        leader = await leader_of(daemons, within=10)
        standby = next(d for d in daemons if d is not leader)
        assert await converged(cell)
        await cell.clear_wire("turntable1", "NORTH_CLIENT")
        assert await cell.wait_until(lambda: not missing(cell, "turntable1", "NORTH"), within=10)
        assert calls(cell, leader) >= 9
        assert calls(cell, standby) == 0
        # Every call the machines received came from the leader's sessions.
        assert {r.caller.rsplit(" ", 1)[0] for _, r in cell.calls()} == {f"wired {leader.member}"}
        state = await leadership(standby)
        assert state["leader"] == ("box-a" if leader is daemons[0] else "box-b")
        assert state["standby"] == ["box-b" if leader is daemons[0] else "box-a"]
        conditions = {c["type"]: c for c in (await standby.status())["conditions"]}
        assert conditions["Leader"]["status"] == "False"
        assert conditions["Leader"]["reason"] == "Standby"
        _, metrics = await leader.get("/metrics")
        assert "wired_leader 1.0" in metrics
        assert "wired_coordination_up 1.0" in metrics
    assert cell.conflicts == 0


async def test_killed_leader_is_replaced_within_two_leases(
    cell: SimulatedCell, etcd: Cluster, tmp_path: Path
) -> None:
    """kill -9 the leader: the standby leads within ~two leases and repairs a removed wire."""
    spec = tmp_path / "spec.yaml"
    spec.write_text(spec_text(cell, wires_of(cell)))
    async with members(spec, etcd, "box-a", "box-b") as daemons:
        leader = await leader_of(daemons, within=10)
        assert await converged(cell)
        killed = time.monotonic()
        leader.process.kill()
        await leader.process.wait()
        await cell.clear_wire("turntable2", "NORTH_CLIENT")
        assert await cell.wait_until(
            lambda: not missing(cell, "turntable2", "NORTH"), within=2 * LEASE + 3
        )
        took = time.monotonic() - killed
        successor = next(d for d in daemons if d is not leader)
        assert (await leadership(successor))["leading"]
        assert calls(cell, successor) >= 1
        print(f"takeover and repair after kill -9: {took:.2f} s (lease {LEASE:g} s)")
    assert cell.conflicts == 0


async def test_frozen_leader_makes_no_call_when_it_resumes(
    cell: SimulatedCell, etcd: Cluster, tmp_path: Path
) -> None:
    """SIGSTOP the leader past its lease: the other leads; resumed, the old one calls nothing."""
    spec = tmp_path / "spec.yaml"
    spec.write_text(spec_text(cell, wires_of(cell)))
    async with members(spec, etcd, "box-a", "box-b") as daemons:
        frozen = await leader_of(daemons, within=10)
        other = next(d for d in daemons if d is not frozen)
        assert await converged(cell)
        frozen.process.send_signal(signal.SIGSTOP)
        assert await leader_of([other], within=2 * LEASE + 2) is other
        await cell.clear_wire("turntable1", "NORTH_CLIENT")
        assert await cell.wait_until(lambda: not missing(cell, "turntable1", "NORTH"), within=10)
        before = calls(cell, frozen)
        # Drift waiting for it as it wakes: it sees the event and must not call.
        await cell.clear_wire("turntable2", "NORTH_CLIENT")
        frozen.process.send_signal(signal.SIGCONT)
        assert await cell.wait_until(lambda: not missing(cell, "turntable2", "NORTH"), within=10)
        await asyncio.sleep(LEASE)
        assert calls(cell, frozen) == before
        assert not (await leadership(frozen))["leading"]
    assert cell.conflicts == 0


async def test_etcd_unreachable_means_no_calls_then_one_leader(
    cell: SimulatedCell, etcd: Cluster, tmp_path: Path
) -> None:
    """etcd frozen: nobody calls, the Leader condition says EtcdUnreachable; back: one repairs."""
    spec = tmp_path / "spec.yaml"
    spec.write_text(spec_text(cell, wires_of(cell)))
    async with members(spec, etcd, "box-a", "box-b") as daemons:
        await leader_of(daemons, within=10)
        assert await converged(cell)
        before = [calls(cell, d) for d in daemons]
        etcd.freeze()
        await asyncio.sleep(LEASE)  # the leader's half lease is over
        await cell.clear_wire("turntable1", "NORTH_CLIENT")
        await asyncio.sleep(LEASE)
        assert missing(cell, "turntable1", "NORTH")
        assert [calls(cell, d) for d in daemons] == before
        for daemon in daemons:
            conditions = {c["type"]: c for c in (await daemon.status())["conditions"]}
            assert conditions["Leader"]["status"] == "False"
            assert conditions["Leader"]["reason"] == "EtcdUnreachable", conditions["Leader"]
            _, metrics = await daemon.get("/metrics")
            assert "wired_coordination_up 0.0" in metrics
            assert "wired_leader 0.0" in metrics
        etcd.thaw()
        await leader_of(daemons, within=3 * LEASE)
        assert await cell.wait_until(lambda: not missing(cell, "turntable1", "NORTH"), within=10)
    assert cell.conflicts == 0


async def test_one_etcd_member_lost_keeps_the_leader_two_lost_stop_every_call(
    cell: SimulatedCell, etcd: Cluster, tmp_path: Path
) -> None:
    """One of three etcd members stopped: the leader leads on and repairs; two: nobody calls."""
    spec = tmp_path / "spec.yaml"
    spec.write_text(spec_text(cell, wires_of(cell)))
    async with members(spec, etcd, "box-a", "box-b") as daemons:
        leader = await leader_of(daemons, within=10)
        assert await converged(cell)
        raft = etcd.raft_leader()
        assert raft is not None
        # A follower, the first endpoint if it is one: the members' clients must move on.
        first = next(m for m in etcd.members if m is not raft)
        etcd.stop(first)
        await asyncio.sleep(LEASE)  # more than the half lease the leader may call for
        assert await leader_of(daemons, within=1) is leader
        await cell.clear_wire("turntable1", "NORTH_CLIENT")
        assert await cell.wait_until(lambda: not missing(cell, "turntable1", "NORTH"), within=10)
        assert (await leadership(leader))["leading"]
        assert all(not e.get("event", "").startswith("ha.stepped") for e in leader.events)
        # A second member gone: no quorum, etcd answers nothing that counts.
        etcd.stop(next(m for m in etcd.members if m.process.poll() is None))
        await asyncio.sleep(LEASE)
        before = [calls(cell, d) for d in daemons]
        await cell.clear_wire("turntable2", "NORTH_CLIENT")
        await asyncio.sleep(LEASE)
        assert missing(cell, "turntable2", "NORTH")
        assert [calls(cell, d) for d in daemons] == before
        for daemon in daemons:
            document = await daemon.status()
            conditions = {c["type"]: c for c in document["conditions"]}
            assert conditions["Leader"]["status"] == "False"
            assert conditions["Leader"]["reason"] == "EtcdUnreachable", conditions["Leader"]
            assert not document["leadership"]["coordinationUp"]
    assert cell.conflicts == 0
