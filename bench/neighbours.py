"""A repair beside a slow, a hung and a silent neighbour (issue 21): a measurement, not a test.

    PYTHONPATH=. .venv/bin/python bench/neighbours.py [--repairs 20] [--seed 21]

The lab cell (``wired.sim.cell.start_cell``, 8 servers) runs in this process; ``wired run``
runs as a child process exactly as the e2e tests start it. In each condition a fresh daemon
commissions the cell, then ``--repairs`` times turntable2's NORTH wire is removed behind the
daemon's back (``cell.clear_wire``) and timed from the clear's return until the side holds a
wire again (polled every millisecond in this process). One unrecorded repair warms each
daemon up; the pause between repairs is drawn from 0.2 to 0.6 s, so that the samples fall at
every phase of a neighbour's slow call. The conditions, in this order, in one run:

1. alone: the cell as it is;
2. beside a slow call: turntable1's SetWiring answers after 3 s
   (``cell.slow_wiring('turntable1', 3.0)``) and its NORTH wire is cleared again as soon as
   it is made, so that a call to turntable1 is in flight nearly all the time;
3. beside a hung call: turntable1's Wiring calls never answer (``slow_wiring(..., None)``),
   its spec timeout is 5 s, so each call times out and is retried on its key's backoff;
4. beside a black hole: a ninth server listed in the spec that accepts TCP and never
   answers (``wired.sim.blackhole.black_hole``; default timeout);
5. alone again: a control for the machine's load drifting during the run.

Printed per condition: p50, p95 and max, the ratio of each p50 to the first "alone", the
share of repairs that began while the neighbour's call was held (or the black hole had a
connection open), and the load average. Ratios are only meaningful within one run.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import logging
import os
import random
import statistics
import sys
import tempfile
import time
from collections.abc import AsyncIterator, Callable
from contextlib import asynccontextmanager
from dataclasses import dataclass, field
from pathlib import Path

from tests.e2e.harness import Daemon, running_daemon, spec_text, wires_of
from wired.sim.blackhole import BlackHole, black_hole
from wired.sim.cell import SimulatedCell, start_cell

VICTIM = ("turntable2", "NORTH")
NEIGHBOUR = ("turntable1", "NORTH")
SLOW = 3.0
"""Seconds turntable1's SetWiring takes in the slow condition (below the 5 s timeout)."""


@dataclass
class Condition:
    """What one condition measured."""

    name: str
    repairs: list[float] = field(default_factory=list)
    missed: int = 0
    """Repairs not made within the limit (counted at the limit)."""
    beside: int = 0
    """Repairs that began while the neighbour's call was held (or the hole held a socket)."""
    neighbour_calls: int = 0
    """Wiring calls turntable1 answered during the repairs."""
    held: int = 0
    """Wiring calls turntable1 held unanswered when the repairs ended."""
    failed: int = 0
    """``wire.failed`` events the daemon reported for turntable1 during the repairs."""
    load: str = ""
    pid: int = 0


def load_average() -> str:
    return " ".join(Path("/proc/loadavg").read_text().split()[:3])


def percentile(samples: list[float], q: float) -> float:
    ordered = sorted(samples)
    return ordered[min(len(ordered) - 1, round(q * (len(ordered) - 1)))]


def wired(cell: SimulatedCell, where: tuple[str, str]) -> bool:
    return cell.side(*where).wire is not None


def with_timeout(text: str, cell: SimulatedCell, machine: str, timeout: str) -> str:
    """The spec with ``machine``'s server given its own call and connect timeout."""
    old = f'  {machine}: {{endpoint: "{cell.endpoint(machine)}"}}'
    assert old in text, text
    return text.replace(old, old[:-1] + f", timeout: {timeout}}}")


def with_black_hole(text: str, hole: BlackHole) -> str:
    """The spec with a ninth server that never answers (no wire names it)."""
    return text.replace("wires:", f'  stalled: {{endpoint: "{hole.url}"}}\nwires:', 1)


async def until(check: Callable[[], bool], *, within: float, poll: float = 0.001) -> bool:
    deadline = time.perf_counter() + within
    while not check():
        if time.perf_counter() > deadline:
            return False
        await asyncio.sleep(poll)
    return True


async def keep_clearing(cell: SimulatedCell) -> None:
    """Clear turntable1's NORTH wire whenever the daemon has made it: its call never rests."""
    while True:
        await until(lambda: wired(cell, NEIGHBOUR), within=3600, poll=0.01)
        await cell.clear_wire(NEIGHBOUR[0], f"{NEIGHBOUR[1]}_CLIENT")


@asynccontextmanager
async def churning(cell: SimulatedCell) -> AsyncIterator[None]:
    task = asyncio.create_task(keep_clearing(cell))
    try:
        yield
    finally:
        task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await task


def failures(daemon: Daemon) -> list[dict[str, object]]:
    return [e for e in daemon.named("wire.failed") if e.get("server") == NEIGHBOUR[0]]


def neighbour_calls(cell: SimulatedCell) -> int:
    return sum(1 for machine, _ in cell.calls() if machine == NEIGHBOUR[0])


async def repairs(
    cell: SimulatedCell,
    result: Condition,
    count: int,
    rng: random.Random,
    *,
    beside: Callable[[], bool],
    within: float,
) -> None:
    """Clear turntable2's NORTH wire ``count`` times (plus one warm-up), time each repair."""
    calls_before = neighbour_calls(cell)
    for index in range(count + 1):
        assert await until(lambda: wired(cell, VICTIM), within=within), "victim not wired"
        await asyncio.sleep(rng.uniform(0.2, 0.6))
        alongside = beside()
        await cell.clear_wire(VICTIM[0], f"{VICTIM[1]}_CLIENT")
        began = time.perf_counter()
        made = await until(lambda: wired(cell, VICTIM), within=within)
        took = time.perf_counter() - began
        if index == 0:
            continue  # the warm-up
        result.repairs.append(took)
        result.missed += not made
        result.beside += alongside
        print(
            f"  [{result.name}] repair {index:>2}: {took * 1000:7.1f} ms"
            + (" (neighbour busy)" if alongside else "")
            + ("" if made else " NOT MADE"),
            flush=True,
        )
    result.neighbour_calls = neighbour_calls(cell) - calls_before
    result.load = load_average()


async def commissioned(cell: SimulatedCell, *, within: float) -> None:
    """Every turntable side the cell's plan wires holds a wire."""
    sides = [(p.turntable, p.local_capability_id.removesuffix("_CLIENT")) for p in cell.plan()]
    if not await until(lambda: all(wired(cell, s) for s in sides), within=within, poll=0.05):
        raise TimeoutError(f"not commissioned within {within} s")


async def run_condition(
    name: str, cell: SimulatedCell, workdir: Path, count: int, rng: random.Random, within: float
) -> Condition:
    result = Condition(name)
    path = workdir / f"{name.replace(' ', '-')}.yaml"
    text = spec_text(cell, wires_of(cell))
    delay = cell.slow_wiring(NEIGHBOUR[0], 0)
    async with contextlib.AsyncExitStack() as stack:
        beside: Callable[[], bool] = lambda: False  # noqa: E731
        if name.startswith("beside a black hole"):
            hole = await stack.enter_async_context(black_hole())
            text = with_black_hole(text, hole)
            beside = lambda: hole.open > 0  # noqa: E731
        if name.startswith("beside a hung"):
            text = with_timeout(text, cell, NEIGHBOUR[0], "5s")
        path.write_text(text)
        daemon = await stack.enter_async_context(running_daemon(path))
        result.pid = daemon.process.pid
        await commissioned(cell, within=60)
        if name.startswith(("beside a slow", "beside a hung")):
            cell.slow_wiring(NEIGHBOUR[0], SLOW if "slow" in name else None)
            delay.entered.clear()
            await cell.clear_wire(NEIGHBOUR[0], f"{NEIGHBOUR[1]}_CLIENT")
            if "slow" in name:
                await stack.enter_async_context(churning(cell))
            if not await until(delay.entered.is_set, within=30, poll=0.01):
                raise TimeoutError("the daemon never called turntable1")
            beside = lambda: delay.held > 0  # noqa: E731
        print(f"[{name}] daemon pid {result.pid}; load {load_average()}", flush=True)
        try:
            failed_before = len(failures(daemon))
            await repairs(cell, result, count, rng, beside=beside, within=within)
            result.held = delay.held
            result.failed = len(failures(daemon)) - failed_before
            for event in failures(daemon)[failed_before:]:
                print(f"  [{name}] {event.get('timestamp')} turntable1 {event.get('reason')}")
        finally:
            cell.slow_wiring(NEIGHBOUR[0], 0)  # release held calls before the daemon stops
    return result


HEADER = (
    "| condition | n | p50 ms | p95 ms | max ms | p50 / alone | target p50 ≤ 1.5x alone"
    " | repairs begun while the neighbour was busy"
    " | turntable1's calls answered (held at the end; failed) | load |\n"
    "|---|---|---|---|---|---|---|---|---|---|"
)


def row(result: Condition, alone: float) -> str:
    ms = [x * 1000 for x in result.repairs]
    p50 = statistics.median(ms)
    ratio = p50 / alone
    target = "-" if result.name.startswith("alone") else ("met" if ratio <= 1.5 else "NOT met")
    missed = f" ({result.missed} not made)" if result.missed else ""
    return (
        f"| {result.name} | {len(ms)}{missed} | {p50:.1f} | {percentile(ms, 0.95):.1f}"
        f" | {max(ms):.1f} | x{ratio:.2f} | {target}"
        f" | {result.beside} of {len(ms)}"
        f" | {result.neighbour_calls} ({result.held}; {result.failed}) | {result.load} |"
    )


CONDITIONS = (
    "alone",
    "beside a slow call (3 s)",
    "beside a hung call (timeout 5 s)",
    "beside a black hole",
    "alone again",
)


async def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repairs", type=int, default=20)
    parser.add_argument("--seed", type=int, default=21)
    parser.add_argument("--within", type=float, default=30.0, help="limit of one repair, s")
    parser.add_argument(
        "--only", default="", help="run 'alone' and the conditions starting with this text"
    )
    args = parser.parse_args()
    logging.getLogger("asyncua").setLevel(logging.ERROR)
    rng = random.Random(args.seed)
    print(f"{os.cpu_count()} cores; load {load_average()}", flush=True)
    results = []
    with tempfile.TemporaryDirectory() as folder:
        async with start_cell() as cell:
            for name in CONDITIONS:
                if args.only and name != "alone" and not name.startswith(args.only):
                    continue
                results.append(
                    await run_condition(name, cell, Path(folder), args.repairs, rng, args.within)
                )
    alone = statistics.median(results[0].repairs) * 1000
    print()
    print(HEADER)
    for result in results:
        print(row(result, alone))
    return 0


if __name__ == "__main__":
    sys.exit(asyncio.run(main()))
