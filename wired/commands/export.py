"""``wired export ENDPOINT... [--spec SPEC] [-o FILE]``: a spec of the cell's wiring as it is.

``wired export ENDPOINT... [--spec SPEC] [-o FILE] [--name NAME]``. With ``--spec`` the
spec's servers are discovered too, and its names, server settings, capability overrides and
compatibility are kept. The text is checked by the spec loader before it is written; with
``-o`` it replaces FILE atomically. A summary goes to stderr, so stdout can be redirected.

Exit codes: 0 written; 3 a server did not answer (nothing is written: a spec missing a
server would adopt the rest without it); 1 the command failed (bad arguments, a rejected
``--spec``, discovery cut short by the node limit, a file that cannot be written).
``main`` is the command with the spec hook of ``wired.commands.connections``.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import re
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TextIO

from wired.commands import connections
from wired.commands.arguments import Parser, UsageError, add_discovery_limits, command_parser
from wired.commands.connections import SpecSettings
from wired.durable import write_durably
from wired.model.cell import Cell
from wired.opcua.discovery import discover
from wired.opcua.settings import ConnectionSettings, DiscoveryOptions
from wired.render.spec_export import render_spec_export
from wired.spec import SpecRejected, WiringSpec, load_spec, load_spec_bytes
from wired.spec.document import MAX_BYTES

EXIT_OK = 0
EXIT_ERROR = 1
EXIT_UNREACHABLE = 3
DEFAULT_NAME = "cell"
_DEFAULTS = DiscoveryOptions()
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """What ``wired export`` does and its options."""
    parser.description = (
        "Discover a running cell and write a spec of its wiring as it is"
        " (prune off; unwired required capabilities listed with compatible providers)."
    )
    parser.epilog = "Exit codes: 0 written, 3 a server unreachable (nothing written), 1 error."
    parser.add_argument("endpoints", nargs="*", metavar="ENDPOINT", help="opc.tcp://host:port")
    parser.add_argument(
        "--spec", metavar="SPEC", help="also the servers of SPEC, keeping its names and settings"
    )
    parser.add_argument(
        "--lds",
        action="append",
        default=[],
        metavar="URL",
        help="every server registered with this OPC UA discovery server, written by its"
        " applicationUri (found through URL at run time, not by its endpoint; repeatable;"
        " default: none)",
    )
    parser.add_argument("-o", "--output", metavar="FILE", help="write here (default: stdout)")
    parser.add_argument("--name", metavar="NAME", help="metadata.name (default: SPEC's, or cell)")
    add_discovery_limits(parser)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``wired export``."""
    return command_parser("export", add_arguments, parser_class=Parser)


def main(argv: Sequence[str]) -> int:
    """Run ``wired export`` with ``argv`` (without the command name); the exit code."""
    return export_main(list(argv), spec_settings=connections.spec_settings)


def export_main(
    argv: list[str],
    *,
    spec_settings: SpecSettings | None = None,
    stdout: TextIO | None = None,
    stderr: TextIO | None = None,
) -> int:
    """Run ``wired export`` with ``argv`` (without the program name); the exit code."""
    out, err = stdout or sys.stdout, stderr or sys.stderr
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if args.timeout <= 0 or args.max_nodes < 1:
            raise UsageError("--timeout and --max-nodes must be positive")
        base = connections.placed_spec(args.spec) if args.spec is not None else None
        endpoints = list(args.endpoints)
        settings: dict[str, ConnectionSettings] = {}
        if base is not None:
            endpoints += [server.located for server in base.servers.values()]
            if spec_settings is not None:
                settings.update(spec_settings(args.spec))
        registered = (
            connections.registered_endpoints(args.lds, timeout=args.timeout) if args.lds else {}
        )
        endpoints += list(registered)
        discovery, by_identity = list(args.lds), list(registered)
        if base is not None and base.discovery is not None:
            discovery += [u for u in base.discovery.servers if u not in discovery]
            as_written = load_spec(Path(args.spec)).spec
            by_identity += [
                base.servers[n].located for n, s in as_written.servers.items() if s.endpoint is None
            ]
        if not endpoints and args.lds:
            raise UsageError(f"no server is registered with {', '.join(args.lds)}")
        if not endpoints:
            raise UsageError("name at least one ENDPOINT (or --spec SPEC, or --lds URL)")
        name = args.name or (base.metadata.name if base else DEFAULT_NAME)
        if not _NAME.fullmatch(name):
            raise UsageError(f"--name {name!r} is not a valid name (letters, digits, _ . -)")
    except UsageError as exc:
        print(f"{parser.prog}: error: {exc}", file=err)
        return EXIT_ERROR
    except SpecRejected as rejection:
        print(rejection, file=err)
        return EXIT_ERROR
    except connections.DiscoveryServerSilent as exc:
        print(f"{parser.prog}: {exc}", file=err)
        return EXIT_ERROR
    except SystemExit as exc:  # --help
        return exc.code if isinstance(exc.code, int) else EXIT_OK
    options = DiscoveryOptions(timeout=args.timeout, max_nodes=args.max_nodes)
    compatible = [
        (c.type, o) for c in (base.compatibility if base else ()) for o in c.compatible_with
    ]
    cell = asyncio.run(
        discover(endpoints, options=options, settings=settings, compatible_types=compatible)
    )
    refused = _refusal(cell, parser.prog, err)
    if refused is not None:
        return refused
    checked = _checked_text(
        cell,
        name=name,
        base=base,
        found=(discovery, by_identity),
        names=registered,
        prog=parser.prog,
        err=err,
    )
    if checked is None:
        return EXIT_ERROR
    text, spec = checked
    try:
        _write(text, args.output, out)
    except OSError as exc:
        print(f"{parser.prog}: cannot write {args.output}: {exc.strerror or exc}", file=err)
        return EXIT_ERROR
    print(
        f"{parser.prog}: {_count(len(spec.servers), 'server')} and"
        f" {_count(len(spec.wires), 'wire')} written to {args.output or 'stdout'};"
        " review the comments, then `wired plan` it",
        file=err,
    )
    return EXIT_OK


def _refusal(cell: Cell, prog: str, err: TextIO) -> int | None:
    """Why no spec may be written from ``cell`` (said on ``err``), as an exit code; or None."""
    down = [s for s in cell.servers if not s.reachable]
    for server in down:
        print(f"{prog}: {server.endpoint} did not answer: {server.error or 'no reason'}", file=err)
    if down:
        print(f"{prog}: no spec written: every server must answer to be adopted", file=err)
        return EXIT_UNREACHABLE
    cut = [s for s in cell.servers if s.truncated]
    for server in cut:
        print(
            f"{prog}: discovery of {server.endpoint} stopped after {server.nodes_browsed} nodes:"
            " raise --max-nodes",
            file=err,
        )
    return EXIT_ERROR if cut else None


def _checked_text(
    cell: Cell,
    *,
    name: str,
    base: WiringSpec | None,
    found: tuple[list[str], list[str]],
    names: Mapping[str, str],
    prog: str,
    err: TextIO,
) -> tuple[str, WiringSpec] | None:
    """The spec text, loaded back to prove it valid; without hints if too big with them.
    ``found``: the discovery servers, and the endpoints of the servers written by identity;
    ``names``: endpoint to the name a server registered with a discovery server."""
    discovery, by_identity = found
    text = render_spec_export(
        cell, name=name, base=base, discovery=discovery, by_identity=by_identity, names=names
    )
    if len(text.encode()) > MAX_BYTES:
        print(f"{prog}: too big with hints for unwired capabilities; written without", file=err)
        text = render_spec_export(
            cell,
            name=name,
            base=base,
            hints=False,
            discovery=discovery,
            by_identity=by_identity,
            names=names,
        )
    try:
        loaded = load_spec_bytes(text.encode(), source="<wired export>")
    except SpecRejected as rejection:  # a bug of the export, or a spec that cannot hold it
        print(f"{prog}: the spec of this cell would not be valid:\n{rejection}", file=err)
        return None
    return text, loaded.spec


def _write(text: str, output: str | None, out: TextIO) -> None:
    if output is None or output == "-":
        out.write(text)
        out.flush()
        return
    # The umask's mode (0644 as a rule), as a file written by the shell would have.
    umask = os.umask(0)
    os.umask(umask)
    write_durably(Path(output), text.encode("utf-8"), mode=0o666 & ~umask)


def _count(number: int, word: str) -> str:
    return f"{number} {word}{'' if number == 1 else 's'}"
