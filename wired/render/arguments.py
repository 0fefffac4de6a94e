"""The argument parser of the commands that own their exit codes (discover, export, conformance).

argparse exits 2 on a usage error, which these commands give another meaning (findings, a
failed case); their parser raises ``UsageError`` instead, and the command exits 1 with the
message.
"""

from __future__ import annotations

import argparse
from typing import NoReturn


class UsageError(Exception):
    """Bad arguments (the command exits 1 with this message)."""


class Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` that raises ``UsageError`` instead of exiting 2."""

    def error(self, message: str) -> NoReturn:
        """Raise instead of printing the usage and exiting 2."""
        raise UsageError(message)
