"""``wired discover ENDPOINT... | --spec SPEC``: discover a cell, print it, choose the exit code.

Every output names the servers (``Server.name``, ``wired.render.names``): with ``--spec``
by the spec's names, else by the names ``wired export`` makes, else (a server that did
not answer) by host:port. The tree and the JSON document also list each required
capability that lists no wire with the providers it could use
(``wired.render.cell_advice``), under the same names and, with ``--spec``, with its
declared compatibility.

Exit codes: 0 nothing is wrong; 2 the cell has findings; 3 at least one server could not
be reached (it wins over 2); 1 the command itself failed (bad arguments, Graphviz
missing for ``--format svg``). ``main`` is the command with the spec hooks of
``wired.commands.connections``; ``discover_main`` takes them as parameters.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import sys
from collections.abc import Callable, Sequence
from typing import TextIO

from wired.commands import connections
from wired.commands.arguments import Parser, UsageError, add_discovery_limits, command_parser
from wired.commands.connections import SpecSettings
from wired.model.cell import Cell, CompatibleProviders, FindingKind
from wired.opcua.discovery import discover
from wired.opcua.settings import ConnectionSettings, DiscoveryOptions
from wired.render.cell_advice import compatible_providers
from wired.render.dot import render_dot
from wired.render.json_document import render_json
from wired.render.mermaid import render_mermaid
from wired.render.names import name_servers
from wired.render.svg import GraphvizError, render_svg
from wired.render.tree import render_tree
from wired.spec import SpecRejected
from wired.spec.schema import WiringSpec

EXIT_OK = 0
EXIT_ERROR = 1
EXIT_FINDINGS = 2
EXIT_UNREACHABLE = 3
_DEFAULTS = DiscoveryOptions()
FORMATS = ("tree", "json", "dot", "mermaid", "svg")

SpecEndpoints = Callable[[str], Sequence[str]]
"""Hook for ``--spec SPEC``: the endpoints of the servers a desired-state spec lists."""
SpecDocument = Callable[[str], WiringSpec]
"""Hook for ``--spec SPEC``: the spec itself, for its server names and compatibility."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """What ``wired discover`` does and its options."""
    parser.description = (
        "Recover the actors, capabilities and wires of a cell from its OPC UA"
        " servers, and say what is wrong."
    )
    parser.epilog = "Exit codes: 0 nothing wrong, 2 findings, 3 a server unreachable, 1 error."
    parser.add_argument("endpoints", nargs="*", metavar="ENDPOINT", help="opc.tcp://host:port")
    parser.add_argument("--spec", metavar="SPEC", help="discover the servers a spec lists")
    parser.add_argument(
        "--lds",
        action="append",
        default=[],
        metavar="URL",
        help="also every server registered with this OPC UA discovery server (repeatable;"
        " default: none)",
    )
    parser.add_argument("--json", action="store_true", help="same as --format json")
    parser.add_argument("--format", choices=FORMATS, default=None, help="output (default: tree)")
    add_discovery_limits(parser)
    parser.add_argument(
        "--concurrency",
        type=int,
        default=_DEFAULTS.concurrency,
        metavar="N",
        help="servers scanned at once (default: %(default)s)",
    )


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``wired discover``."""
    return command_parser("discover", add_arguments, parser_class=Parser)


def spec_endpoints(path: str) -> list[str]:
    """The endpoints a spec lists (for ``wired discover --spec``); SpecRejected if invalid."""
    return connections.reachable_endpoints(connections.placed_spec(path))


def spec_document(path: str) -> WiringSpec:
    """The spec itself, placed (for ``wired discover --spec``: its names and compatibility)."""
    return connections.placed_spec(path)


def main(argv: Sequence[str]) -> int:
    """Run ``wired discover`` with ``argv`` (without the command name); the exit code.

    A ``--spec`` that does not validate is printed with its errors, and exits 1.
    """
    try:
        return discover_main(
            list(argv),
            spec_endpoints=spec_endpoints,
            spec_settings=connections.spec_settings,
            spec_document=spec_document,
        )
    except SpecRejected as rejection:
        print(rejection)
        return EXIT_ERROR


def exit_code(cell: Cell) -> int:
    """0 when nothing is wrong, 3 when a server was unreachable, else 2 when findings exist."""
    if any(f.kind is FindingKind.SERVER_UNREACHABLE for f in cell.findings):
        return EXIT_UNREACHABLE
    return EXIT_FINDINGS if cell.findings else EXIT_OK


def render(
    cell: Cell,
    fmt: str,
    *,
    colour: bool = False,
    compatible: Sequence[CompatibleProviders] | None = None,
) -> str:
    """The cell in output format ``fmt`` (one of ``FORMATS``); ``compatible`` in tree and JSON."""
    if fmt == "json":
        return render_json(cell, compatible=compatible)
    if fmt == "dot":
        return render_dot(cell)
    if fmt == "mermaid":
        return render_mermaid(cell)
    if fmt == "svg":
        return render_svg(render_dot(cell))
    return render_tree(cell, colour=colour, compatible=compatible)


def _wants_colour(stream: TextIO) -> bool:
    return stream.isatty() and "NO_COLOR" not in os.environ


def discover_main(
    argv: list[str],
    *,
    spec_endpoints: SpecEndpoints | None = None,
    spec_settings: SpecSettings | None = None,
    spec_document: SpecDocument | None = None,
    stdout: TextIO | None = None,
    stderr: TextIO | None = None,
) -> int:
    """Run ``wired discover`` with ``argv`` (without the program name); the exit code."""
    out, err = stdout or sys.stdout, stderr or sys.stderr
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if args.json and args.format not in (None, "json"):
            raise UsageError("--json and --format are exclusive")
        if args.timeout <= 0 or args.concurrency < 1 or args.max_nodes < 1:
            raise UsageError("--timeout, --concurrency and --max-nodes must be positive")
        endpoints = list(args.endpoints)
        settings: dict[str, ConnectionSettings] = {}
        base: WiringSpec | None = None
        if args.spec is not None:
            if spec_endpoints is None:
                raise UsageError("--spec is not available yet: list the endpoints instead")
            endpoints += list(spec_endpoints(args.spec))
            if spec_settings is not None:
                settings.update(spec_settings(args.spec))
            if spec_document is not None:
                base = spec_document(args.spec)
        if args.lds:
            endpoints += list(connections.registered_endpoints(args.lds, timeout=args.timeout))
        if not endpoints and args.lds:
            raise UsageError(f"no server is registered with {', '.join(args.lds)}")
        if not endpoints:
            raise UsageError("name at least one ENDPOINT (or --spec SPEC, or --lds URL)")
    except UsageError as exc:
        print(f"{parser.prog}: error: {exc}", file=err)
        return EXIT_ERROR
    except connections.DiscoveryServerSilent as exc:
        print(f"{parser.prog}: {exc}", file=err)
        return EXIT_ERROR
    except SystemExit as exc:  # --help
        return exc.code if isinstance(exc.code, int) else EXIT_OK
    fmt = "json" if args.json else (args.format or "tree")
    options = DiscoveryOptions(
        timeout=args.timeout, concurrency=args.concurrency, max_nodes=args.max_nodes
    )
    compatible_types = [
        (c.type, other) for c in (base.compatibility if base else ()) for other in c.compatible_with
    ]
    cell = asyncio.run(
        discover(endpoints, options=options, settings=settings, compatible_types=compatible_types)
    )
    known = {server.located: name for name, server in base.servers.items()} if base else {}
    cell = name_servers(cell, known=known)
    advice = compatible_providers(cell, base=base) if fmt in ("tree", "json") else None
    try:
        text = render(cell, fmt, colour=fmt == "tree" and _wants_colour(out), compatible=advice)
    except GraphvizError as exc:
        print(f"{parser.prog}: {exc}", file=err)
        return EXIT_ERROR
    out.write(text)
    out.flush()
    return exit_code(cell)
