"""Benchmarks of active/standby (measurements, not tests): takeover time and the cost of
coordination on a repair, on the simulated cell and a three-member etcd on loopback.

    PYTHONPATH=. .venv/bin/python bench/ha.py [--kills 10] [--stops 5] [--repairs 20] [--lease 2]

1. Takeover: two members; the leader is killed (kill -9) ``--kills`` times; the time from
   the kill until the other member's ``/status`` says it leads (polled every 20 ms). The
   killed member is started again (as the standby) before the next kill. Then ``--stops``
   times the same with SIGTERM (a clean stop revokes the lease).
2. Repair: a wire is removed behind the daemon's back ``--repairs`` times; the time until
   the actor lists it again. Once with one daemon without ``--ha-etcd``, once with the
   leader of two members (each call gated by an etcd transaction), in the same run.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import statistics
import tempfile
import time
from pathlib import Path

from tests.e2e.harness import Daemon, running_daemon, spec_text, wires_of
from tests.ha.etcd_process import running_cluster
from tests.ha.test_failover import leader_of, leadership, missing
from wired.sim.cell import SimulatedCell, start_cell


def ms(samples: list[float]) -> str:
    ordered = sorted(samples)
    return (
        f"p50 {statistics.median(ordered) * 1000:.0f} ms, max {ordered[-1] * 1000:.0f} ms"
        f" (n={len(ordered)})"
    )


async def repairs(cell: SimulatedCell, count: int) -> list[float]:
    """``count`` removals of turntable1's NORTH wire; seconds until each is back."""
    samples = []
    for _ in range(count):
        await cell.clear_wire("turntable1", "NORTH_CLIENT")
        start = time.monotonic()
        assert await cell.wait_until(lambda: not missing(cell, "turntable1", "NORTH"), within=20)
        samples.append(time.monotonic() - start)
        await asyncio.sleep(0.2)
    return samples


async def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--kills", type=int, default=10)
    parser.add_argument("--stops", type=int, default=5)
    parser.add_argument("--repairs", type=int, default=20)
    parser.add_argument("--lease", type=float, default=2.0)
    options = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp, running_cluster(Path(tmp)) as etcd:
        spec = Path(tmp) / "spec.yaml"
        async with start_cell() as cell:
            spec.write_text(spec_text(cell, wires_of(cell)))
            lease = ("--ha-lease", f"{options.lease:g}s")

            def member(name: str) -> contextlib.AbstractAsyncContextManager[Daemon]:
                return running_daemon(spec, "--ha-etcd", etcd.endpoints, "--ha-id", name, *lease)

            async with running_daemon(spec):
                await cell.wait_until(lambda: not missing(cell, "turntable1", "NORTH"), within=30)
                plain = await repairs(cell, options.repairs)
            takeovers: list[float] = []
            handovers: list[float] = []
            async with contextlib.AsyncExitStack() as stack:
                daemons = {n: await stack.enter_async_context(member(n)) for n in ("a", "b")}
                await leader_of(list(daemons.values()), within=10)
                coordinated = await repairs(cell, options.repairs)
                for signal_name in ["kill"] * options.kills + ["term"] * options.stops:
                    leader = await leader_of(list(daemons.values()), within=10)
                    name = next(n for n, d in daemons.items() if d is leader)
                    other = next(d for d in daemons.values() if d is not leader)
                    killed = time.monotonic()
                    if signal_name == "kill":
                        leader.process.kill()
                    else:
                        leader.process.terminate()
                    while not (await leadership(other))["leading"]:
                        assert time.monotonic() - killed < 4 * options.lease + 5
                        await asyncio.sleep(0.02)
                    (takeovers if signal_name == "kill" else handovers).append(
                        time.monotonic() - killed
                    )
                    await leader.process.wait()
                    daemons[name] = await stack.enter_async_context(member(name))
            print(f"etcd: 3 members on loopback; lease {options.lease:g} s")
            print(f"takeover after kill -9 of the leader: {ms(takeovers)}")
            if handovers:
                print(f"takeover after SIGTERM of the leader (lease revoked): {ms(handovers)}")
            print(f"repair without --ha-etcd: {ms(plain)}")
            print(f"repair with --ha-etcd (leader of two): {ms(coordinated)}")
            print(f"conflicts: {cell.conflicts}")


if __name__ == "__main__":
    asyncio.run(main())
