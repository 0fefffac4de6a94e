"""The argument parser of the commands that own their exit codes (discover, export, conformance).

argparse exits 2 on a usage error, which these commands give another meaning (findings, a
failed case); their parser raises ``UsageError`` instead, and the command exits 1 with the
message.
"""

from __future__ import annotations

import argparse
from typing import NoReturn

from wired.opcua.settings import DiscoveryOptions

_DEFAULTS = DiscoveryOptions()


class UsageError(Exception):
    """Bad arguments (the command exits 1 with this message)."""


class Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` that raises ``UsageError`` instead of exiting 2."""

    def error(self, message: str) -> NoReturn:
        """Raise instead of printing the usage and exiting 2."""
        raise UsageError(message)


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
