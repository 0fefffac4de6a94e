"""``wired sim``: run a simulated cell and print its status every few seconds.

    python -m wired.sim [TOPOLOGY] [--ports fixed|ephemeral] [--wire] [--duration SECONDS]
                        [--slow-wiring MACHINE=SECONDS|hang] [--black-hole PORT]

Ports are the topology's own when it gives every machine one (the shipped cell: 4840-4847,
the ports ``config/factory-in-a-box.yaml`` names), so ``wired run`` on the shipped spec
finds the cell; ``--ports ephemeral`` lets the OS pick. ``--wire`` wires what the shipped
spec says, providers' listings included, so that ``wired plan`` then has nothing to do.
``--slow-wiring`` makes a machine's SetWiring and ClearWiring answer late or hang once
``--wire`` is done (a slow PLC); ``--black-hole`` adds a port that accepts connections and
never answers (a stalled box).

The first Ctrl-C (or SIGTERM) stops the cell cleanly (all servers closed at once); a
second one stops waiting for the goodbyes. ``main`` parses; ``run`` is the program.
A start-up failure (a port in use, a file that cannot be read) is one line and exit 1.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import gc
import logging
import math
import os
import re
import signal
import sys
import time
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

from wired.actor import Account, UserDirectory, hash_password
from wired.actor.pki import Pki
from wired.contract import WIRING_ROLE
from wired.sim.blackhole import black_hole
from wired.sim.cell import PortMode, SimulatedCell, start_cell
from wired.sim.right_wiring import PlannedWire
from wired.sim.security import CellSecurity
from wired.sim.status import render
from wired.sim.topology import Topology, TopologyError, default_topology_path, load_topology
from wired.sim.wiring import WiringResult, apply_plan

_ADDRESS = re.compile(r"\('(?P<host>[^']*)', (?P<port>\d+)\)")
"""The address in asyncio's bind error: ``... bind on address ('127.0.0.1', 4840): ...``."""


@dataclass(frozen=True, slots=True)
class Options:
    """What the command line asked for."""

    topology: Path
    ports: PortMode | None
    """None: the topology's ports when it gives every machine one, else ephemeral."""
    wire: bool
    duration: float | None
    interval: float
    state_dir: Path | None
    verbose: bool
    pki: Path | None = None
    wiring_user: str = "wired"
    password_file: Path | None = None
    slow_wiring: tuple[tuple[str, float | None], ...] = ()
    """Machines whose Wiring calls answer late: (machine id, seconds; None: hang)."""
    black_holes: tuple[int, ...] = ()
    """Ports of black-hole servers (0: the OS picks)."""
    discovery: tuple[str, ...] = ()
    """OPC UA discovery servers (LDS) every machine registers with."""


def parser() -> argparse.ArgumentParser:
    """The argument parser of ``wired sim`` (every default in its help)."""
    command = argparse.ArgumentParser(prog="wired sim")
    add_arguments(command)
    return command


def add_arguments(command: argparse.ArgumentParser) -> None:
    """What ``wired sim`` does and its options (``wired.cli`` shows them in its tree too)."""
    command.description = "Run the simulated production cell on this machine."
    command.add_argument(
        "topology",
        nargs="?",
        type=Path,
        default=default_topology_path(),
        help="topology YAML (default: the paper's cell, config/topology-factory-in-a-box.yaml)",
    )
    command.add_argument(
        "--ports",
        choices=["ephemeral", "fixed"],
        default=None,
        help="the topology's fixed ports, or ports the OS picks (default: fixed when the"
        " topology gives every machine a port, as the shipped one does, else ephemeral)",
    )
    command.add_argument(
        "--wire",
        action="store_true",
        help="wire every turntable side to what faces it at start, providers' listings"
        " included (for the shipped cell: what config/factory-in-a-box.yaml says)",
    )
    command.add_argument(
        "--duration",
        type=_positive,
        default=None,
        help="exit after this many seconds (default: run until Ctrl-C)",
    )
    command.add_argument(
        "--interval",
        type=_positive,
        default=2.0,
        help="seconds between status prints (default: %(default)s)",
    )
    command.add_argument(
        "--state-dir", type=Path, default=None, help="keep wirings here (default: temporary)"
    )
    command.add_argument("-v", "--verbose", action="store_true", help="log the simulator's events")
    command.add_argument(
        "--pki",
        type=Path,
        default=None,
        help="secure the cell with this PKI (made by `wired certs DIR --names <machines>`)",
    )
    command.add_argument(
        "--wiring-user",
        default="wired",
        help="with --pki: the user allowed to rewire (default: %(default)s)",
    )
    command.add_argument(
        "--password-file",
        type=Path,
        default=None,
        help="with --pki: the wiring user's password (first line); without, nobody may rewire",
    )
    command.add_argument(
        "--slow-wiring",
        type=_slow_wiring,
        action="append",
        default=[],
        metavar="MACHINE=SECONDS|hang",
        help="the machine's SetWiring and ClearWiring answer SECONDS late, or never (hang);"
        " everything else it answers at once (repeatable; default: none)",
    )
    command.add_argument(
        "--lds",
        type=_discovery_url,
        action="append",
        default=[],
        metavar="URL",
        help="register every machine with this OPC UA discovery server while it runs,"
        " renewed every 30 s (secured with --pki; repeatable; default: none)",
    )
    command.add_argument(
        "--black-hole",
        type=int,
        action="append",
        default=[],
        metavar="PORT",
        help="also listen on PORT (0: the OS picks), accept connections and never answer,"
        " like a stalled box (repeatable; default: none)",
    )


def _discovery_url(text: str) -> str:
    if not re.fullmatch(r"opc\.tcp://[^/:\s]+:\d{1,5}(/\S*)?", text, re.IGNORECASE):
        raise argparse.ArgumentTypeError(f"{text!r} is not an opc.tcp://host:port endpoint")
    return text


def parse(argv: list[str] | None = None) -> Options:
    """Parse the command line (argparse exits with status 2 on a usage error)."""
    args = parser().parse_args(argv)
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
        slow_wiring=tuple(args.slow_wiring),
        black_holes=tuple(args.black_hole),
        discovery=tuple(args.lds),
    )


def main(argv: list[str] | None = None) -> int:
    """The entry point: 0 when stopped by a signal or ``--duration``, 1 on an error.

    130 when a second signal cut the shutdown short.
    """
    if argv and argv[0] == "scenario":
        return scenario_main(argv[1:])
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
    finally:
        leave_to_the_os()


def scenario_main(argv: list[str]) -> int:
    """``wired sim scenario NAME``: one of the paper's moments of change, narrated."""
    from wired.sim.scenarios import SCENARIOS, run_scenario

    choose = argparse.ArgumentParser(
        prog="wired sim scenario",
        description="Start a cell and wired run, change the cell and the spec, narrate.",
    )
    choose.add_argument("name", choices=sorted(SCENARIOS), help="which moment of change")
    name = choose.parse_args(argv).name
    logging.getLogger("asyncua").setLevel(logging.CRITICAL)
    try:
        return asyncio.run(run_scenario(name))
    finally:
        leave_to_the_os()


def leave_to_the_os() -> None:
    """Let the process exit without collecting the garbage of a stopped cell.

    Every machine's server holds an OPC UA address space, about 200,000 objects in cycles
    for the shipped cell; the interpreter's collections at exit took 0.3-1.9 s after the
    cell had stopped in 0.05 s. Frozen objects are left out of those collections: the OS
    frees the memory at once.
    """
    gc.freeze()


async def run(options: Options, *, out: TextIO = sys.stdout) -> int:
    """Start the cell, optionally wire it, print status until stopped."""
    try:
        topology = load_topology(options.topology)
    except TopologyError as exc:
        print(f"wired sim: {exc}", file=sys.stderr)
        return 1
    known = {machine.id for machine in topology.machines}
    unknown = [machine_id for machine_id, _ in options.slow_wiring if machine_id not in known]
    if unknown:
        print(
            f"wired sim: --slow-wiring names no machine of the cell: {', '.join(unknown)}",
            file=sys.stderr,
        )
        return 1
    try:
        security = _security(options)
    except OSError as exc:
        print(f"wired sim: cannot read {exc.filename}: {exc.strerror}", file=sys.stderr)
        return 1
    stop = asyncio.Event()
    _install_signals(stop)
    failed = False
    try:
        await _serve(topology, options, security, stop, out)
    except* OSError as errors:  # e.g. a fixed port already in use
        hint = "" if ports_of(options, topology) == "ephemeral" else " (--ports ephemeral?)"
        print(f"wired sim: {cannot_listen(errors)}{hint}", file=sys.stderr)
        failed = True
    return 1 if failed else 0


def ports_of(options: Options, topology: Topology) -> PortMode:
    """The ports asked for; without ``--ports``, fixed when every machine has a port."""
    if options.ports is not None:
        return options.ports
    return "fixed" if all(m.port is not None for m in topology.machines) else "ephemeral"


def cannot_listen(errors: BaseExceptionGroup[OSError]) -> str:
    """One line for the machines that could not start: the addresses, then the reason.

    ``cannot listen on 127.0.0.1:4840, 127.0.0.1:4841: Address already in use`` rather
    than a traceback (or a line) per machine.
    """
    by_reason: dict[str, list[str]] = {}
    for error in _leaves(errors):
        match = _ADDRESS.search(str(error))
        if match is None or not isinstance(error, OSError) or not error.errno:
            by_reason.setdefault(str(error), [])
            continue
        address = f"{match['host']}:{match['port']}"
        by_reason.setdefault(os.strerror(error.errno), []).append(address)
    parts = [
        f"cannot listen on {', '.join(addresses)}: {reason}" if addresses else reason
        for reason, addresses in by_reason.items()
    ]
    return "; ".join(parts)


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


async def _serve(
    topology: Topology,
    options: Options,
    security: CellSecurity | None,
    stop: asyncio.Event,
    out: TextIO,
) -> None:
    began = time.monotonic()
    loaded = _read(options.topology)  # what the cell starts from: a save during start-up counts
    async with (
        start_cell(
            topology,
            ports=ports_of(options, topology),
            state_dir=options.state_dir,
            security=security,
            discovery=options.discovery,
        ) as cell,
        contextlib.AsyncExitStack() as faults,
    ):
        holes = [
            await faults.enter_async_context(black_hole(topology.host, port))
            for port in options.black_holes
        ]
        up = time.monotonic() - began
        print(f"{topology.name}: {len(cell.machines)} machines up in {up:.2f}s", file=out)
        for machine_id in cell.machines:
            print(f"  {machine_id:<12} {cell.endpoint(machine_id)}", file=out)
        for line in fault_lines(options, [hole.url for hole in holes]):
            print(line, file=out)
        if options.wire:
            wires, listings = await wire_as_specified(cell)
            for line in wiring_report(wires, listings):
                print(line, file=out)
        for machine_id, seconds in options.slow_wiring:  # after --wire: it would wait on them
            cell.slow_wiring(machine_id, seconds)
        started = time.monotonic()
        watcher = asyncio.create_task(
            watch_topology(cell, options.topology, stop, out, seen=loaded)
        )
        try:
            await _print_status(cell, options, stop, out, started)
        finally:
            watcher.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await watcher
        stopping = time.monotonic()
    print(f"stopped in {time.monotonic() - stopping:.2f}s", file=out)


def fault_lines(options: Options, hole_urls: list[str]) -> list[str]:
    """What the cell's operator is told of the faults asked for, one line each."""
    lines = [
        f"  {machine_id}: Wiring calls "
        + ("hang (never answered)" if seconds is None else f"answer {seconds:g}s late")
        for machine_id, seconds in options.slow_wiring
    ]
    lines += [
        f"  {f'black-hole{index}':<12} {url} (accepts connections, never answers)"
        for index, url in enumerate(hole_urls, 1)
    ]
    return lines


async def watch_topology(
    cell: SimulatedCell,
    path: Path,
    stop: asyncio.Event,
    out: TextIO,
    *,
    every: float = 0.5,
    seen: str | None = None,
) -> None:
    """Apply each saved change of the topology file to the running cell (``SimulatedCell.change``).

    Polled (``every`` seconds, by content): the file is small and a missed inotify event
    would leave the cell behind its file. A file that does not load is said in one line
    and ignored until the next save; timing changes wait for the next start. ``seen``: the
    text the cell was started from (default: the file as it is when the watch begins).
    """
    seen = _read(path) if seen is None else seen
    while not stop.is_set():
        await asyncio.sleep(every)
        text = _read(path)
        if text == seen or text is None:
            continue
        seen = text
        try:
            found = await cell.change(load_topology(path))
        except (TopologyError, KeyError, ValueError) as exc:
            print(f"wired sim: {path} not applied: {exc}", file=out, flush=True)
            continue
        for line in found.lines(cell.topology) or ["nothing to change"]:
            print(f"{path.name}: {line}", file=out, flush=True)


def _read(path: Path) -> str | None:
    try:
        return path.read_text(encoding="utf-8")
    except OSError:
        return None


async def _print_status(
    cell: SimulatedCell, options: Options, stop: asyncio.Event, out: TextIO, started: float
) -> None:
    """Print the status block every ``interval`` seconds until stopped or ``duration``."""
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


def provider_listings(cell: SimulatedCell, plan: Iterable[PlannedWire]) -> list[PlannedWire]:
    """The providers' listings of ``plan``: each provider with a Wiring endpoint lists its
    consumer, as ``wired apply`` makes it list it.

    In the shipped cell that is each turntable's ``<SIDE>_SERVER`` facing the other turntable
    (stations and plotters have no Wiring endpoint): without the listing, ``wired plan`` on
    ``config/factory-in-a-box.yaml`` still wants two calls after ``--wire``.
    """
    return [
        PlannedWire(p.remote_machine, p.remote_capability_id, p.turntable, p.local_capability_id)
        for p in plan
        if "Wiring" in cell.machines[p.remote_machine].capabilities
    ]


async def wire_as_specified(cell: SimulatedCell) -> tuple[list[WiringResult], list[WiringResult]]:
    """Wire ``cell`` as its spec says: the consumers' wires, then the providers' listings."""
    plan = cell.plan()
    wires = await apply_plan(cell, plan)
    if not all(result.ok for result in wires):
        return wires, []  # a listing of a wire that failed would be a dangling one
    return wires, await apply_plan(cell, provider_listings(cell, plan))


def wiring_report(wires: list[WiringResult], listings: list[WiringResult]) -> list[str]:
    """What ``--wire`` did: how many wires and listings were set, and each failure."""
    wired = sum(1 for result in wires if result.ok)
    head = f"wired {wired} of {len(wires)} wires"
    if listings:
        listed = sum(1 for result in listings if result.ok)
        head += f"; {listed} of {len(listings)} providers list their consumer"
    return [head] + [
        f"  {result.planned}: {result.status}" for result in (*wires, *listings) if not result.ok
    ]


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


def _slow_wiring(text: str) -> tuple[str, float | None]:
    machine_id, equals, delay = text.partition("=")
    if not machine_id or not equals:
        raise argparse.ArgumentTypeError(f"{text!r} is not MACHINE=SECONDS or MACHINE=hang")
    if delay == "hang":
        return machine_id, None
    try:
        seconds = float(delay)
    except ValueError:
        seconds = -1.0
    if not 0 <= seconds < math.inf:  # also refuses nan
        raise argparse.ArgumentTypeError(f"{delay!r} is not a number of seconds or 'hang'")
    return machine_id, seconds


def _positive(text: str) -> float:
    value = float(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"{text} is not a positive number of seconds")
    return value
