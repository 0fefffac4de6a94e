"""``wired sim``: run a simulated cell and print its status every few seconds.

    python -m wired.sim [TOPOLOGY] [--ports fixed|ephemeral] [--wire] [--duration SECONDS]

The first Ctrl-C (or SIGTERM) stops the cell cleanly (all servers closed at once); a
second one stops waiting for the goodbyes. ``main`` parses; ``run`` is the program.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import logging
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

from wired.actor import Account, UserDirectory, hash_password
from wired.actor.pki import Pki
from wired.contract import WIRING_ROLE
from wired.sim.cell import PortMode, start_cell
from wired.sim.security import CellSecurity
from wired.sim.status import render
from wired.sim.topology import Topology, TopologyError, default_topology_path, load_topology
from wired.sim.wiring import apply_plan


@dataclass(frozen=True, slots=True)
class Options:
    """What the command line asked for."""

    topology: Path
    ports: PortMode
    wire: bool
    duration: float | None
    interval: float
    state_dir: Path | None
    verbose: bool
    pki: Path | None = None
    wiring_user: str = "wired"
    password_file: Path | None = None


def parse(argv: list[str] | None = None) -> Options:
    """Parse the command line (argparse exits with status 2 on a usage error)."""
    parser = argparse.ArgumentParser(
        prog="wired sim", description="Run the simulated production cell on this machine."
    )
    parser.add_argument(
        "topology",
        nargs="?",
        type=Path,
        default=default_topology_path(),
        help="topology YAML (default: the paper's cell, config/topology-factory-in-a-box.yaml)",
    )
    parser.add_argument(
        "--ports",
        choices=["ephemeral", "fixed"],
        default="ephemeral",
        help="ports the OS picks (default) or the topology's fixed ports",
    )
    parser.add_argument(
        "--wire", action="store_true", help="wire the cell correctly at start (SetWiring)"
    )
    parser.add_argument(
        "--duration", type=_positive, default=None, help="exit after this many seconds"
    )
    parser.add_argument(
        "--interval", type=_positive, default=2.0, help="seconds between status prints"
    )
    parser.add_argument(
        "--state-dir", type=Path, default=None, help="keep wirings here (default: temporary)"
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="log the simulator's events")
    parser.add_argument(
        "--pki",
        type=Path,
        default=None,
        help="secure the cell with this PKI (made by `wired certs DIR --names <machines>`)",
    )
    parser.add_argument(
        "--wiring-user", default="wired", help="with --pki: the user allowed to rewire"
    )
    parser.add_argument(
        "--password-file",
        type=Path,
        default=None,
        help="with --pki: the wiring user's password (first line); without, nobody may rewire",
    )
    args = parser.parse_args(argv)
    return Options(
        topology=args.topology,
        ports=args.ports,
        wire=args.wire,
        duration=args.duration,
        interval=args.interval,
        state_dir=args.state_dir,
        verbose=args.verbose,
        pki=args.pki,
        wiring_user=args.wiring_user,
        password_file=args.password_file,
    )


def main(argv: list[str] | None = None) -> int:
    """The entry point: 0 when stopped by a signal or ``--duration``, 1 on an error.

    130 when a second signal cut the shutdown short.
    """
    options = parse(argv)
    logging.basicConfig(
        level=logging.INFO if options.verbose else logging.WARNING,
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
    )
    # asyncua logs every failed goodbye to a stopped server as an error with a traceback.
    logging.getLogger("asyncua").setLevel(logging.CRITICAL)
    try:
        return asyncio.run(run(options))
    except (asyncio.CancelledError, KeyboardInterrupt):  # a second signal: no goodbyes
        return 130


async def run(options: Options, *, out: TextIO = sys.stdout) -> int:
    """Start the cell, optionally wire it, print status until stopped."""
    try:
        topology = load_topology(options.topology)
    except TopologyError as exc:
        print(f"wired sim: {exc}", file=sys.stderr)
        return 1
    stop = asyncio.Event()
    _install_signals(stop)
    failed = False
    try:
        await _serve(topology, options, stop, out)
    except* OSError as errors:  # e.g. a fixed port already in use
        for error in _leaves(errors):
            print(f"wired sim: {error}", file=sys.stderr)
        failed = True
    return 1 if failed else 0


def _security(options: Options) -> CellSecurity | None:
    """The secured cell's settings, when ``--pki`` asks for one."""
    if options.pki is None:
        return None
    accounts = []
    if options.password_file is not None:
        password = options.password_file.read_text(encoding="utf-8").splitlines()[0]
        accounts.append(
            Account(options.wiring_user, hash_password(password), frozenset({WIRING_ROLE}))
        )
    return CellSecurity(Pki(options.pki), users=UserDirectory(accounts))


async def _serve(topology: Topology, options: Options, stop: asyncio.Event, out: TextIO) -> None:
    began = time.monotonic()
    security = _security(options)
    async with start_cell(
        topology, ports=options.ports, state_dir=options.state_dir, security=security
    ) as cell:
        up = time.monotonic() - began
        print(f"{topology.name}: {len(cell.machines)} machines up in {up:.2f}s", file=out)
        for machine_id in cell.machines:
            print(f"  {machine_id:<12} {cell.endpoint(machine_id)}", file=out)
        if options.wire:
            results = await apply_plan(cell)
            failed = [r for r in results if not r.ok]
            print(f"wired {len(results) - len(failed)} of {len(results)} wires", file=out)
            for result in failed:
                print(f"  {result.planned}: {result.status}", file=out)
        started = time.monotonic()
        while not stop.is_set():
            print(render(cell.view(), elapsed=time.monotonic() - started), file=out, flush=True)
            wait = options.interval
            if options.duration is not None:
                wait = min(wait, options.duration - (time.monotonic() - started))
                if wait <= 0:
                    break
            with contextlib.suppress(TimeoutError):
                async with asyncio.timeout(wait):
                    await stop.wait()
        stopping = time.monotonic()
    print(f"stopped in {time.monotonic() - stopping:.2f}s", file=out)


def _install_signals(stop: asyncio.Event) -> None:
    """First SIGINT/SIGTERM: stop cleanly. Second: cancel the program (no goodbyes)."""
    loop = asyncio.get_running_loop()
    task = asyncio.current_task()

    def signalled() -> None:
        if stop.is_set() and task is not None:
            task.cancel()
        stop.set()

    for number in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(number, signalled)


def _leaves(group: BaseExceptionGroup[OSError]) -> list[BaseException]:
    """The exceptions inside nested exception groups (one per failed machine)."""
    found: list[BaseException] = []
    for error in group.exceptions:
        found.extend(_leaves(error) if isinstance(error, BaseExceptionGroup) else [error])
    return found


def _positive(text: str) -> float:
    value = float(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"{text} is not a positive number of seconds")
    return value
