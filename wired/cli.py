"""The ``wired`` command line: one argparse tree of the commands, and the dispatch to them.

wired validate SPEC                 check a spec file (exit 0 valid, 1 errors)
wired plan SPEC [--json] [--detailed-exitcode]
wired apply SPEC [--dry-run] [--yes] [--daemon-url URL]
wired run SPEC [--port N] [--host H] [--allowed-host NAME]... [--dry-run] [--state-dir DIR]
              [--allow-edit [--edit-token-file F]]
              [--ha-etcd URL[,URL...] [--ha-id NAME] [--ha-lease 5s]]
wired status [--url URL] [--json]
wired discover ENDPOINT... | --spec SPEC
wired export ENDPOINT... [--spec SPEC] [-o FILE]   a spec of the wiring as it is
wired conformance ENDPOINT... [--remote E] [--write] [--restart-cmd CMD] [--json] [--junit F]
wired types list | show URI|FILE... | validate FILE...   capability types, for vendors
wired sim [TOPOLOGY]                the simulated production cell
wired certs DIR --names a,b,c       a test PKI
wired demo                          the embedded default: cell + daemon, end to end

Each command is ``wired.commands.<name>``: it declares its options (the tree shows them)
and its ``main(argv)`` parses them and owns every exit code, usage errors included
(argparse's 2 for most; 1 for discover, export and conformance, whose 2 means findings).
The command's module is imported only when it runs, so one command does not load the
others' dependencies.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence
from types import ModuleType

from wired import __version__
from wired.commands import COMMANDS


def command(name: str) -> ModuleType:
    """The module of command ``name`` (``wired.commands.<name>``)."""
    return importlib.import_module(f"wired.commands.{name}")


def parser(*, options: bool = True) -> argparse.ArgumentParser:
    """The argument parser of ``wired`` and every command (tested on its own).

    ``options=False``: the commands by name and summary only, without importing them
    (enough for ``wired --help``, ``--version`` and an unknown command, and quick).
    """
    top = argparse.ArgumentParser(
        prog="wired", description="Keeps the wiring of a production cell right."
    )
    top.add_argument("--version", action="version", version=f"wired {__version__}")
    commands = top.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, summary in COMMANDS.items():
        sub = commands.add_parser(name, help=summary)
        if options:
            command(name).add_arguments(sub)
    return top


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command; return its exit code."""
    args = list(sys.argv[1:] if argv is None else argv)
    if args and args[0] in COMMANDS:
        exit_code: int = command(args[0]).main(args[1:])
        return exit_code
    parser(options=False).parse_args(args)  # no command: --help, --version or a usage error
    raise AssertionError(f"argparse let through {args}")


if __name__ == "__main__":
    sys.exit(main())
