"""``wired sim [TOPOLOGY]`` and ``wired sim scenario NAME``: the simulated production cell.

The simulator's program is ``wired.sim.cli`` (also ``python -m wired.sim``, in images
without the daemon): the simulator stands on the SDK alone and may not import the
daemon's commands, so this module lends its options to ``wired``'s tree and runs it.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from wired.sim import cli as simulator


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """What ``wired sim`` does and its options."""
    simulator.add_arguments(parser)


def main(argv: Sequence[str]) -> int:
    """Run ``wired sim`` with ``argv`` (without the command name); the exit code."""
    return simulator.main(list(argv))
