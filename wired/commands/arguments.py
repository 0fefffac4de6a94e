"""The commands' argument parsers: one built from each command's own declaration.

A command module declares its options in ``add_arguments(parser)``; ``wired.cli`` attaches
them to its tree (``wired --help``), and the command parses its own arguments with
``command_parser`` (``wired CMD --help``), so both show the same options.

argparse exits 2 on a usage error, which some commands (discover, export, conformance)
give another meaning (findings, a failed case); their parser is ``Parser``, which raises
``UsageError`` instead, and the command exits 1 with the message.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from typing import NoReturn

from wired.opcua.settings import DiscoveryOptions

_DEFAULTS = DiscoveryOptions()

DEFAULT_PORT = 9464
"""The daemon's port of /metrics, /status, /healthz and the page (``wired run --port``)."""
DEFAULT_DAEMON_URL = f"http://127.0.0.1:{DEFAULT_PORT}"
"""Where ``wired status`` and ``wired apply`` look for a running daemon by default."""

AddArguments = Callable[[argparse.ArgumentParser], None]
"""A command's declaration of its options (and description) on a parser."""


class UsageError(Exception):
    """Bad arguments (the command exits 1 with this message)."""


class Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` that raises ``UsageError`` instead of exiting 2."""

    def error(self, message: str) -> NoReturn:
        """Raise instead of printing the usage and exiting 2."""
        raise UsageError(message)


def command_parser(
    name: str,
    add_arguments: AddArguments,
    *,
    parser_class: type[argparse.ArgumentParser] = argparse.ArgumentParser,
) -> argparse.ArgumentParser:
    """The parser of ``wired NAME`` on its own, with the options ``add_arguments`` declares."""
    parser = parser_class(prog=f"wired {name}")
    add_arguments(parser)
    return parser


def add_discovery_limits(parser: argparse.ArgumentParser) -> None:
    """``--timeout`` and ``--max-nodes``: the bounds of discovering one server."""
    parser.add_argument(
        "--timeout",
        type=float,
        default=_DEFAULTS.timeout,
        metavar="S",
        help="seconds per server for connecting, browsing and reading (default: %(default)s)",
    )
    parser.add_argument(
        "--max-nodes",
        type=int,
        default=_DEFAULTS.max_nodes,
        metavar="N",
        help="nodes browsed per server at most (default: %(default)s)",
    )
