"""``wired conformance ENDPOINT...``: run the conformance kit on each server, print the report.

``wired conformance ENDPOINT... [--remote ENDPOINT ...] [--write] [--restart-cmd CMD]
[--json] [--junit FILE]``. Read cases always run; write cases only with ``--write`` (the
server is rewired, then its wires are put back). ``--restart-cmd`` is run by the shell in
the middle of the write cases; it must return once the server is restarting or back.

Exit codes: 0 no case failed; 2 a case failed; 3 a server could not be reached; 4 a
server's wires could not be put back as they were (look at it); 1 bad arguments.
"""

from __future__ import annotations

import argparse
import asyncio
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TextIO

from wired.commands.arguments import Parser, UsageError, command_parser
from wired.conformance import Report, Restart, RunOptions, run_conformance
from wired.render.conformance_report import render_json, render_junit, render_table

EXIT_OK = 0
EXIT_ERROR = 1
EXIT_FAILED = 2
EXIT_UNREACHABLE = 3
EXIT_NOT_RESTORED = 4


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """What ``wired conformance`` does and its options."""
    parser.description = (
        "Check that an OPC UA server implements the wiring model"
        " (docs/conformance.md lists every case)."
    )
    parser.epilog = (
        "Exit codes: 0 conformant, 2 a case failed, 3 unreachable, 4 not restored, 1 error."
    )
    parser.add_argument("endpoints", nargs="+", metavar="ENDPOINT", help="opc.tcp://host:port")
    parser.add_argument(
        "--remote",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="a server with counterparts the server under test should accept"
        " (repeatable; default: none)",
    )
    parser.add_argument(
        "--write", action="store_true", help="run the write cases (rewires, then restores)"
    )
    parser.add_argument(
        "--restart-cmd", metavar="CMD", help="shell command that restarts the server under test"
    )
    parser.add_argument(
        "--restart-wait",
        type=float,
        default=60.0,
        metavar="S",
        help="seconds to wait for the server after --restart-cmd (default: %(default)s)",
    )
    parser.add_argument(
        "--reference-host",
        default="127.0.0.1",
        metavar="HOST",
        help="address of the kit's reference server, as the server under test reaches it"
        " (default: %(default)s)",
    )
    parser.add_argument(
        "--timeout",
        type=float,
        default=10.0,
        metavar="S",
        help="seconds per request (default: %(default)s)",
    )
    parser.add_argument("--json", action="store_true", help="print the JSON document")
    parser.add_argument("--junit", metavar="FILE", help="also write JUnit XML here")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``wired conformance``."""
    return command_parser("conformance", add_arguments, parser_class=Parser)


def main(argv: Sequence[str]) -> int:
    """Run ``wired conformance`` with ``argv`` (without the command name); the exit code."""
    return conformance_main(list(argv))


def restart_command(command: str, *, wait: float) -> Restart:
    """An async restart hook running ``command`` in the shell (bounded by ``wait``)."""

    async def restart() -> None:
        process = await asyncio.create_subprocess_shell(command)
        try:
            async with asyncio.timeout(wait):
                await process.wait()
        except TimeoutError:
            process.kill()
            await process.wait()

    return restart


async def run_all(endpoints: list[str], options: RunOptions) -> list[Report]:
    """One report per endpoint, one server after the other (they are rewired)."""
    return [await run_conformance(endpoint, options) for endpoint in endpoints]


def exit_code(reports: list[Report]) -> int:
    """The command's exit code for ``reports``."""
    if any(not r.reachable for r in reports):
        return EXIT_UNREACHABLE
    if any(r.restored is False for r in reports):
        return EXIT_NOT_RESTORED
    if any(r.failures for r in reports):
        return EXIT_FAILED
    return EXIT_OK


def conformance_main(
    argv: list[str], *, stdout: TextIO | None = None, stderr: TextIO | None = None
) -> int:
    """Run ``wired conformance`` with ``argv`` (without the program name); the exit code."""
    out, err = stdout or sys.stdout, stderr or sys.stderr
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if args.timeout <= 0 or args.restart_wait <= 0:
            raise UsageError("--timeout and --restart-wait must be positive")
        if args.restart_cmd and not args.write:
            raise UsageError("--restart-cmd needs --write")
    except UsageError as exc:
        print(f"{parser.prog}: error: {exc}", file=err)
        return EXIT_ERROR
    except SystemExit as exc:  # --help
        return exc.code if isinstance(exc.code, int) else EXIT_OK
    options = RunOptions(
        write=args.write,
        remotes=tuple(args.remote),
        restart=restart_command(args.restart_cmd, wait=args.restart_wait)
        if args.restart_cmd
        else None,
        restart_wait=args.restart_wait,
        reference_host=args.reference_host,
        timeout=args.timeout,
    )
    reports = asyncio.run(run_all(list(args.endpoints), options))
    out.write(render_json(reports) if args.json else render_table(reports))
    if args.junit:
        try:
            Path(args.junit).write_text(render_junit(reports), encoding="utf-8")
        except OSError as exc:
            print(f"{parser.prog}: cannot write {args.junit}: {exc.strerror or exc}", file=err)
            return EXIT_ERROR
    return exit_code(reports)
