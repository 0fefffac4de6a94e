"""The paper's moments of change, measured (a measurement, not a test): issue 14.

    PYTHONPATH=. .venv/bin/python bench/scenarios.py [--runs 3] [NAME ...]

Each scenario of ``wired.sim.scenarios`` (all of them by default) is run ``--runs`` times,
each run as ``wired sim scenario NAME`` runs it: the cell in-process with
``SCENARIO_TIMING``, ``wired run`` as a process on a spec the scenario writes and edits.
Per run: the time from the last change (the cell's or the spec's, whichever came last) to
the first pallet finished through the new or changed machine(s); the pallets finished
meanwhile through the untouched plotters; the daemon's successful wiring calls from the
change on (its ``/metrics``, commissioning not counted); handover conflicts (must be 0);
pallets lost (no record knows them, or a record of a pallet that is elsewhere: must be
0); pallets scrapped with a reason (a removed machine's). Prints one markdown table.
"""

from __future__ import annotations

import argparse
import asyncio
import logging
import statistics
import sys

from wired.sim.scenarios import SCENARIOS, Measured, measure


def quiet(text: str) -> None:
    """The scenarios' narration is not part of the table."""


async def runs(names: list[str], count: int) -> dict[str, list[Measured]]:
    """Every scenario ``count`` times, one at a time (they share the machine's cores)."""
    found: dict[str, list[Measured]] = {}
    for name in names:
        for attempt in range(count):
            measured = await measure(name, say=quiet)
            found.setdefault(name, []).append(measured)
            seconds = measured.outcome.seconds
            shown = f"{seconds:.1f} s" if seconds is not None else "never"
            print(f"{name} run {attempt + 1}/{count}: {shown}", file=sys.stderr, flush=True)
    return found


def spread(values: list[float], unit: str = "", digits: int = 1) -> str:
    """``median (min-max)``, or the one value."""
    if not values:
        return "-"
    if len(values) == 1:
        return f"{values[0]:.{digits}f}{unit}"
    low, high = min(values), max(values)
    median = statistics.median(values)
    return f"{median:.{digits}f}{unit} ({low:.{digits}f}-{high:.{digits}f})"


def table(found: dict[str, list[Measured]]) -> str:
    """The markdown table: one row per scenario, median (min-max) over its runs."""
    lines = [
        "| Scenario | Runs | Through | Time to first pallet | Untouched meanwhile"
        " | Calls | Conflicts | Lost | Scrapped |",
        "|----------|-----:|--------:|---------------------:|--------------------:"
        "|------:|----------:|-----:|---------:|",
    ]
    for name, measured in found.items():
        times = [m.outcome.seconds for m in measured if m.outcome.seconds is not None]
        through = sum(1 for m in measured if m.outcome.ok)
        untouched = [float(sum(m.outcome.untouched.values())) for m in measured]
        calls = [float(m.calls) for m in measured if m.calls is not None]
        lines.append(
            f"| {name} | {len(measured)} | {through}/{len(measured)}"
            f" | {spread(times, ' s')} | {spread(untouched, digits=0)}"
            f" | {spread(calls, digits=0)} | {sum(m.conflicts for m in measured)}"
            f" | {sum(m.lost for m in measured)} | {sum(m.scrapped for m in measured)} |"
        )
    return "\n".join(lines)


def main() -> int:
    """Parse, run, print the table; 1 if a run had a conflict, a lost pallet or no pallet."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", help=f"of {', '.join(SCENARIOS)} (default: all)")
    parser.add_argument("--runs", type=int, default=3, help="runs per scenario")
    args = parser.parse_args()
    unknown = [name for name in args.names if name not in SCENARIOS]
    if unknown:
        parser.error(f"no scenario {', '.join(unknown)}")
    logging.getLogger("asyncua").setLevel(logging.CRITICAL)
    names = args.names or list(SCENARIOS)
    found = asyncio.run(runs(names, args.runs))
    print(table(found))
    return 0 if all(m.ok for measured in found.values() for m in measured) else 1


if __name__ == "__main__":
    sys.exit(main())
