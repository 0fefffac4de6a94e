"""Run the conformance kit on the open62541 (o6) gripper inside a network namespace that has
loopback only.

o6 2.2.0's server listens on every interface (0.0.0.0) and has no option to restrict it, and
it cannot tell back a port bound to 0. Started here, in a namespace of its own, the gripper
is reachable on 127.0.0.1 alone, and a fixed port cannot clash with anything (the namespace
is new and empty: no other listener, no TIME_WAIT). Run from the repository's root with the
main venv's interpreter (this process never imports o6, whose Script Mode ends the process
that imported it after ten minutes)::

    unshare --net -- python -m tests.conformance.o6_netns --python O6_PYTHON [--report FILE]

It brings lo up, refuses to go on if any other interface is there, starts
examples/open62541/gripper.py with ``O6_PYTHON`` on ``--port`` (4840), waits for its JSON
ready line, runs ``wired conformance opc.tcp://127.0.0.1:PORT --write --restart-cmd
'kill -USR2 PID' --json`` in this process, writes the kit's JSON report to FILE (stdout
without ``--report``), stops the gripper (SIGTERM, then SIGKILL after ``--stop-wait``) and
exits with the kit's exit code, or DRIVER_FAILED when it could not run the kit. Every step is
bounded in time; diagnostics go to stderr, the gripper's output to ``--log`` (stderr without).
"""

from __future__ import annotations

import argparse
import io
import json
import os
import queue
import socket
import subprocess
import sys
import tempfile
import threading
from pathlib import Path
from typing import IO, Any

from wired.commands.conformance import conformance_main

ROOT = Path(__file__).resolve().parents[2]
GRIPPER = ROOT / "examples/open62541/gripper.py"
TYPES = ROOT / "wired/actor/types"
DRIVER_FAILED = 5
"""Exit code when the kit did not run to its end (the kit's own codes are 0 to 4)."""


class DriverError(Exception):
    """The kit could not be run: what went wrong."""


class KitOverran(DriverError):
    """The kit did not end in time: its thread still runs, so the process must end at once."""


def loopback_only() -> None:
    """Check lo is this network namespace's only interface (touching nothing otherwise),
    then bring it up (a new namespace's lo is down)."""
    names = sorted(name for _index, name in socket.if_nameindex())
    if names != ["lo"]:
        raise DriverError(
            f"interfaces {names}: run me in a network namespace of loopback only"
            " (unshare --net), o6 listens on every interface"
        )
    subprocess.run(["ip", "link", "set", "lo", "up"], check=True, timeout=10)


def _drain(stdout: IO[str], lines: queue.Queue[dict[str, Any] | None], log: IO[str]) -> None:
    """The gripper's stdout: JSON lines to ``lines``, the rest (o6's banner) to ``log``."""
    for raw in stdout:
        text = raw.strip()
        if text.startswith("{"):
            try:
                lines.put(json.loads(text))
                continue
            except json.JSONDecodeError:
                pass
        log.write(raw)
        log.flush()
    lines.put(None)  # it closed its stdout: it has ended


def stop(process: subprocess.Popen[str], wait: float) -> None:
    """SIGTERM, then SIGKILL if it has not ended within ``wait`` seconds."""
    if process.poll() is None:
        process.terminate()
        try:
            process.wait(timeout=wait)
        except subprocess.TimeoutExpired:
            print("o6_netns: the gripper ignored SIGTERM: SIGKILL", file=sys.stderr)
            process.kill()
            process.wait(timeout=wait)


def run_kit(argv: list[str], timeout: float) -> tuple[int, str]:
    """``conformance_main(argv)``: its exit code and its stdout, within ``timeout`` seconds."""
    out = io.StringIO()
    result: list[int] = []

    def kit() -> None:
        result.append(conformance_main(argv, stdout=out))

    thread = threading.Thread(target=kit, name="conformance", daemon=True)
    thread.start()
    thread.join(timeout)
    if thread.is_alive():
        raise KitOverran(f"the kit did not end within {timeout:g} s")
    if not result:
        raise DriverError("the kit raised (its traceback is above)")
    return result[0], out.getvalue()


def drive(args: argparse.Namespace, log: IO[str]) -> tuple[int, str]:
    """The gripper started, the kit run on it, the gripper stopped: the kit's code and JSON."""
    loopback_only()
    with tempfile.TemporaryDirectory(prefix="o6-gripper-") as scratch:
        state = args.state or Path(scratch) / "wires.json"
        return run_gripper_and_kit(args, state, log)


def run_gripper_and_kit(args: argparse.Namespace, state: Path, log: IO[str]) -> tuple[int, str]:
    command = [args.python, str(GRIPPER), "--port", str(args.port), "--state", str(state)]
    process = subprocess.Popen(
        [*command, "--types", str(TYPES)],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=log,
        text=True,
        errors="replace",
    )
    try:
        assert process.stdout is not None
        lines: queue.Queue[dict[str, Any] | None] = queue.Queue()
        reader = threading.Thread(
            target=_drain, args=(process.stdout, lines, log), name="gripper", daemon=True
        )
        reader.start()
        try:
            ready = lines.get(timeout=args.start_wait)
        except queue.Empty:
            raise DriverError(f"the gripper did not start within {args.start_wait:g} s") from None
        if ready is None or "gripper" not in ready:
            raise DriverError(f"the gripper did not start: {ready!r}, exit {process.poll()}")
        print(f"o6_netns: gripper {ready['gripper']}, pid {ready['pid']}", file=sys.stderr)
        restart = f"kill -USR2 {int(ready['pid'])}"
        argv = [str(ready["gripper"]), "--write", "--restart-cmd", restart, "--json"]
        return run_kit(argv, args.kit_wait)
    finally:
        stop(process, args.stop_wait)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--python", required=True, help="an interpreter that has o6")
    parser.add_argument("--port", type=int, default=4840, help="the gripper's port (4840)")
    parser.add_argument("--state", type=Path, help="its JSON file of wires (a temporary one)")
    parser.add_argument("--report", type=Path, help="write the kit's JSON report here")
    parser.add_argument("--log", type=Path, help="append the gripper's output here")
    parser.add_argument("--start-wait", type=float, default=30.0, help="seconds to start (30)")
    parser.add_argument("--kit-wait", type=float, default=60.0, help="seconds for the kit (60)")
    parser.add_argument("--stop-wait", type=float, default=5.0, help="seconds to stop (5)")
    args = parser.parse_args(argv)
    log: IO[str] = open(args.log, "a", encoding="utf-8") if args.log else sys.stderr  # noqa: SIM115
    try:
        code, report = drive(args, log)
    except (DriverError, OSError, subprocess.SubprocessError) as error:
        print(f"o6_netns: {error}", file=sys.stderr, flush=True)
        if isinstance(error, KitOverran):  # no waiting at exit for the kit's threads
            os._exit(DRIVER_FAILED)
        return DRIVER_FAILED
    finally:
        if log is not sys.stderr:
            log.close()
    if args.report:
        args.report.write_text(report, encoding="utf-8")
    else:
        sys.stdout.write(report)
    return code


if __name__ == "__main__":
    sys.exit(main())
