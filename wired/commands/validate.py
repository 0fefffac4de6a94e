"""``wired validate SPEC``: check a spec file (exit 0 valid, 1 with its located errors)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TextIO

from wired.commands.arguments import command_parser
from wired.spec import SpecRejected, load_spec

EXIT_OK, EXIT_ERROR = 0, 1


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``wired validate``."""
    parser.add_argument("spec", type=Path)


def main(argv: Sequence[str]) -> int:
    """Run ``wired validate`` with ``argv`` (without the command name); the exit code."""
    args = command_parser("validate", add_arguments).parse_args(argv)
    return validate(args.spec)


def validate(path: Path, *, out: TextIO | None = None) -> int:
    """``wired validate``: 0 when the spec is valid, 1 with its errors."""
    out = out or sys.stdout
    try:
        loaded = load_spec(path)
    except SpecRejected as rejection:
        print(rejection, file=out)
        return EXIT_ERROR
    spec = loaded.spec
    print(f"{path}: valid ({len(spec.servers)} servers, {len(spec.wires)} wires)", file=out)
    return EXIT_OK
