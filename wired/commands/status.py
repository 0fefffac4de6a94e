"""``wired status [--url URL] [--json]``: ask a running daemon; 0 Ready, 2 not, 1 unreachable."""

from __future__ import annotations

import argparse
import json
import sys
import urllib.request
from collections.abc import Sequence
from typing import Any, TextIO

from wired.commands.arguments import DEFAULT_DAEMON_URL, command_parser
from wired.render.status_text import no_daemon, status_text

EXIT_OK, EXIT_ERROR, EXIT_NOT_READY = 0, 1, 2


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``wired status``."""
    parser.add_argument(
        "--url",
        default=DEFAULT_DAEMON_URL,
        help="where the daemon answers (default: %(default)s)",
    )
    parser.add_argument("--json", action="store_true", help="print the status document as JSON")


def main(argv: Sequence[str]) -> int:
    """Run ``wired status`` with ``argv`` (without the command name); the exit code."""
    args = command_parser("status", add_arguments).parse_args(argv)
    return status_command(args.url, as_json=args.json)


def status_command(url: str, *, as_json: bool = False, out: TextIO | None = None) -> int:
    """``wired status``: ask a running daemon; 0 when Ready, 2 when not, 1 if unreachable."""
    out = out or sys.stdout
    try:
        with urllib.request.urlopen(f"{url.rstrip('/')}/status", timeout=5) as response:
            document: dict[str, Any] = json.loads(response.read())
    except (OSError, ValueError) as exc:
        reason = getattr(exc, "reason", None) or exc
        if isinstance(reason, OSError) and reason.strerror:
            reason = reason.strerror.lower()
        print(no_daemon(url, str(reason)), file=out)
        return EXIT_ERROR
    print(
        json.dumps(document, indent=2, sort_keys=True) if as_json else status_text(document),
        file=out,
    )
    ready = any(
        c.get("type") == "Ready" and c.get("status") == "True"
        for c in document.get("conditions", [])
    )
    return EXIT_OK if ready else EXIT_NOT_READY
