"""``wired certs DIR --names a,b,c``: make a test PKI for a (simulated) cell.

Parsing and the work are one function, ``certs_main`` (``main``), so the CLI only
dispatches to it. The equivalent openssl commands are in docs/security.md.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from wired.actor.pki import create_pki
from wired.commands.arguments import command_parser


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """What ``wired certs`` does and its options."""
    parser.description = (
        "make a CA, an application certificate per name, a client certificate "
        "and a trust list (for tests and labs, not for a plant)"
    )
    parser.add_argument("dir", type=Path, help="where to write (an existing CA there is reused)")
    parser.add_argument(
        "--names", required=True, help="comma-separated application names, e.g. plotter1,robot"
    )
    parser.add_argument(
        "--client",
        default="daemon",
        help="name of the daemon's client certificate (default: %(default)s)",
    )
    parser.add_argument(
        "--days", type=int, default=365, help="validity in days (default: %(default)s)"
    )
    parser.add_argument(
        "--host", action="append", default=None, help="DNS name in every certificate (localhost)"
    )
    parser.add_argument(
        "--ip", action="append", default=None, help="IP address in every certificate (127.0.0.1)"
    )


def parser() -> argparse.ArgumentParser:
    """The argument parser of ``wired certs``."""
    return command_parser("certs", add_arguments)


def main(argv: Sequence[str]) -> int:
    """Run ``wired certs`` with ``argv`` (without the command name); the exit code."""
    return certs_main(list(argv))


def certs_main(argv: list[str]) -> int:
    """Run ``wired certs`` with ``argv`` (without the command name); the exit code."""
    args = parser().parse_args(argv)
    names = [name.strip() for name in args.names.split(",") if name.strip()]
    if not names or args.days < 1:
        print("wired certs: give at least one name and a positive --days", file=sys.stderr)
        return 1
    if args.client in names:
        print(f"wired certs: {args.client!r} is both a name and the client", file=sys.stderr)
        return 1
    pki = create_pki(
        args.dir,
        names,
        client=args.client,
        hosts=args.host or ["localhost"],
        addresses=args.ip or ["127.0.0.1"],
        days=args.days,
    )
    print(f"CA          {pki.ca_certificate}")
    print(f"trust list  {pki.trust_dir}/")
    for name in [*names, args.client]:
        identity = pki.identity(name)
        print(f"{name:<11} {identity.certificate}  {identity.private_key}  {identity.uri}")
    return 0
