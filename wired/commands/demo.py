"""``wired demo`` (``make demo``): the simulated lab cell and the daemon, end to end.

1. The cell starts with no wires (fixed ports 4840-4847): nothing is produced.
2. ``wired run`` starts on a copy of ``config/factory-in-a-box.yaml``: it discovers the cell,
   wires every turntable side, and pallets flow from the input station through the
   plotters to the output station.
3. The spec file is edited while production runs: plotter2 is taken out of service (its
   wire removed). The daemon unwires it live: the path to plotter2 stops (a missing wire
   stops production there), while the other plotters go on.
4. The wire is put back in the file: the daemon rewires it and plotter2 produces again.
5. plotter2 is replaced by a new plotter5 (port 4848) at the same side, and the spec is
   edited to name it: the daemon wires plotter5 and it produces (``wired sim scenario`` runs
   this and the paper's other moments of change).
A summary follows and the demo exits (``--keep-running`` leaves cell and daemon up).
The daemon's live wiring page (``http://127.0.0.1:PORT/#token=...``, port 9464 when free)
is printed at its start, one click away with the edit token of this run (wiring by pick
writes the demo's copy of the spec), and is up for as long as the demo runs. When the cell
cannot start (a port of 4840-4848 in use), one line says so and it exits 1. ``--scenario
NAME`` runs one of the paper's moments of change instead, as ``wired sim scenario NAME``
does (its own cell on ephemeral ports).
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import logging
import os
import secrets
import shutil
import sys
import tempfile
import time
import urllib.request
from collections.abc import Sequence
from pathlib import Path
from typing import TextIO

from wired.commands.arguments import command_parser
from wired.sim.cell import SimulatedCell, start_cell
from wired.sim.cli import cannot_listen
from wired.sim.processes import free_port, stop_process

SPEC = Path(__file__).resolve().parents[2] / "config" / "factory-in-a-box.yaml"
PLOTTER2_WIRE = "  - {required: turntable1/SOUTH_CLIENT, provided: plotter2/SyncServer}\n"
PLOTTER2_SERVER = 'plotter2:   {endpoint: "opc.tcp://127.0.0.1:4843"}'
PLOTTER5_SERVER = 'plotter5:   {endpoint: "opc.tcp://127.0.0.1:4848"}'


PAGE_PORT = 9464
"""The daemon's usual port (README): the demo's page is there unless something else is."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``wired demo``."""
    parser.add_argument("--keep-running", action="store_true", help="do not exit after the demo")
    parser.add_argument(
        "--scenario",
        metavar="NAME",
        help="run one moment of change instead, as `wired sim scenario NAME` does:"
        " replace-plotter, add-turntable, move-plotter, variant-change or maintenance",
    )


def main(argv: Sequence[str]) -> int:
    """Run ``wired demo`` with ``argv`` (without the command name); the exit code."""
    args = command_parser("demo", add_arguments).parse_args(argv)
    return asyncio.run(run_demo(keep_running=args.keep_running, scenario=args.scenario))


async def run_demo(
    *, keep_running: bool = False, scenario: str | None = None, out: TextIO | None = None
) -> int:
    """Run the demo (or one scenario); 0 when every step showed what it should."""
    out = out or sys.stdout
    if scenario is not None:
        return await _run_scenario(scenario, keep_running=keep_running, out=out)
    # The simulated machines' own OPC UA clients (turntable links) say nothing the narration
    # and the sim's incidents do not; a link to the replaced plotter2 would print asyncua's
    # teardown tracebacks. As in `wired sim` and the scenarios.
    logging.getLogger("asyncua").setLevel(logging.CRITICAL)
    say = _Narrator(out)
    workdir = Path(tempfile.mkdtemp(prefix="wired-demo-"))
    spec = workdir / "factory-in-a-box.yaml"
    shutil.copy(SPEC, spec)
    original = spec.read_text()
    if PLOTTER2_WIRE not in original or PLOTTER2_SERVER not in original:
        say(f"{SPEC} no longer has the line the demo edits: {PLOTTER2_WIRE.strip()}")
        return 1
    ok = True
    up = False
    try:
        async with start_cell(ports="fixed", state_dir=workdir / "state") as cell:
            up = True
            say("The simulated cell is up: 8 machines, each its own OPC UA server, and no wires.")
            await asyncio.sleep(2.0)
            say.production(cell, "after 2 s without wires")
            ok &= cell.counters().finished == 0
            port = free_port(PAGE_PORT)
            token = _edit_token(workdir / "edit-token")
            say(f"Starting the daemon: wired run {spec} --port {port} --allow-edit")
            say(
                f"The live wiring page: http://127.0.0.1:{port}/#token={token} (up while the"
                " demo runs; --keep-running keeps it up)"
            )
            daemon = await asyncio.create_subprocess_exec(
                sys.executable,
                "-m",
                "wired.cli",
                "run",
                str(spec),
                "--port",
                str(port),
                "--log-format",
                "console",
                "--allow-edit",
                "--edit-token-file",
                str(workdir / "edit-token"),
                stdin=asyncio.subprocess.DEVNULL,
            )
            try:
                began = time.monotonic()
                flowing = await cell.wait_until(lambda: cell.counters().finished >= 3, within=45)
                say.production(cell, f"{time.monotonic() - began:.1f} s after the daemon started")
                ok &= flowing

                say("Editing the spec: plotter2 goes out of service (its wire leaves the file).")
                spec.write_text(original.replace(PLOTTER2_WIRE, ""))
                unwired = await cell.wait_until(
                    lambda: cell.side("turntable1", "SOUTH").wire is None, within=15
                )
                say(f"turntable1 SOUTH is {'unwired' if unwired else 'STILL WIRED'}.")
                ok &= unwired
                await asyncio.sleep(2.0)  # pallets already on their way to plotter2 finish
                before = cell.counters().finished_per_plotter
                await asyncio.sleep(6.0)
                after = cell.counters().finished_per_plotter
                gained = {p: after[p] - before[p] for p in after}
                say(
                    "in the next 6 s: "
                    + ", ".join(f"{p} +{n}" for p, n in gained.items())
                    + ": the path to plotter2 stopped, the others went on."
                )
                ok &= gained["plotter2"] == 0 and sum(gained.values()) > 0

                say("Editing the spec again: plotter2 is back.")
                spec.write_text(original)
                back = after["plotter2"]
                resumed = await cell.wait_until(
                    lambda: cell.counters().finished_per_plotter["plotter2"] > back, within=45
                )
                say.production(cell, "after the rewiring (plotter2 produces again)")
                ok &= resumed

                say("plotter2 is replaced by a new plotter5 on port 4848; the spec names it.")
                await cell.replace("plotter2", "plotter5", port=4848)
                spec.write_text(
                    original.replace(PLOTTER2_SERVER, PLOTTER5_SERVER).replace(
                        "plotter2/SyncServer", "plotter5/SyncServer"
                    )
                )
                replaced = await cell.wait_until(
                    lambda: cell.counters().finished_per_plotter.get("plotter5", 0) > 0, within=30
                )
                say.production(cell, "after the replacement (plotter5 produces)")
                ok &= replaced
                say.summary(cell, port)
                if keep_running:
                    say(
                        f"Cell and daemon keep running (http://127.0.0.1:{port}/#token={token});"
                        " Ctrl-C stops both."
                    )
                    await asyncio.Event().wait()
            finally:
                await stop_process(daemon)
    except* OSError as errors:
        if up:
            raise
        why = cannot_listen(errors)
        print(f"wired demo: {why} (a wired sim or another demo running?)", file=sys.stderr)
        ok = False
    finally:
        shutil.rmtree(workdir, ignore_errors=True)
    if not up:
        return 1
    say("Demo complete." if ok else "Demo FAILED: a step did not show what it should (see above).")
    return 0 if ok else 1


async def _run_scenario(name: str, *, keep_running: bool, out: TextIO) -> int:
    """``wired demo --scenario NAME``: what ``wired sim scenario NAME`` does."""
    from wired.sim.scenarios import SCENARIOS, run_scenario

    if name not in SCENARIOS:
        print(
            f"wired demo: no scenario {name!r} (one of {', '.join(sorted(SCENARIOS))})",
            file=sys.stderr,
        )
        return 1
    logging.getLogger("asyncua").setLevel(logging.CRITICAL)  # as in the demo itself
    return await run_scenario(name, keep_running=keep_running, out=out)


class _Narrator:
    def __init__(self, out: TextIO) -> None:
        self.out = out
        self.start = time.monotonic()

    def __call__(self, text: str) -> None:
        print(f"\n[demo {time.monotonic() - self.start:5.1f}s] {text}", file=self.out, flush=True)

    def production(self, cell: SimulatedCell, when: str) -> None:
        c = cell.counters()
        per = ", ".join(f"{p} {n}" for p, n in c.finished_per_plotter.items())
        self(
            f"production {when}: {c.finished} finished ({per}), {c.in_flight} in flight,"
            f" conflicts {cell.conflicts}"
        )

    def summary(self, cell: SimulatedCell, port: int) -> None:
        status = _fetch(f"http://127.0.0.1:{port}/metrics")
        calls = sum(
            float(line.rsplit(" ", 1)[1])
            for line in status.splitlines()
            if line.startswith("wired_wiring_calls_total{") and 'result="ok"' in line
        )
        c = cell.counters()
        self(
            f"Summary: {c.finished} pallets finished, {int(calls)} successful wiring calls,"
            f" {cell.conflicts} handover conflicts, {c.rejected} rejected pallets."
        )


def _fetch(url: str) -> str:
    with contextlib.suppress(OSError), urllib.request.urlopen(url, timeout=5) as response:
        return str(response.read().decode())
    return ""


def _edit_token(path: Path) -> str:
    """A new token for this run's edits, in a file only this user reads (the daemon's
    --edit-token-file): the demo prints the page's link with it."""
    token = secrets.token_urlsafe(32)
    descriptor = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(descriptor, "w", encoding="utf-8") as out:
        out.write(token + "\n")
    return token
