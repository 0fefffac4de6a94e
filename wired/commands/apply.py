"""``wired apply SPEC``: show the plan, ask on a terminal, then call the Wiring endpoints.

Before calling it asks a daemon that may govern the same cell (``--daemon-url``) over HTTP
and warns when one does: it would undo what differs from its own spec file. Exit 0 when
the cell matches, 1 when a call failed, some drift no call repairs, a server does not
answer (after doing what it safely can), or the plan was not approved; with ``--dry-run``,
2 when calls would be made.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import sys
import time
import urllib.request
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

from wired.commands.arguments import DEFAULT_DAEMON_URL, command_parser
from wired.commands.connections import connection_settings, discoverer
from wired.commands.plan import load_target, silent_servers
from wired.controller.reconciler import Reconciler, Step
from wired.controller.retries import RetryBook
from wired.model.verdict import judge
from wired.opcua.actuator import Actuator
from wired.opcua.on_demand import OnDemandInformer
from wired.opcua.pool import SessionPool
from wired.opcua.settings import ConnectionSettings
from wired.render.plan_text import plan_text
from wired.spec import parse_duration
from wired.spec.schema import WiringSpec

EXIT_OK, EXIT_ERROR, EXIT_CHANGES = 0, 1, 2
QUESTION = (
    "Do you want to perform these actions?\n"
    "  Only 'yes' will be accepted to approve.\n\n"
    "  Enter a value: "
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``wired apply``."""
    parser.add_argument("spec", type=Path)
    parser.add_argument(
        "--dry-run", action="store_true", help="call nothing; say what would be called"
    )
    parser.add_argument(
        "--yes",
        "--auto-approve",
        dest="yes",
        action="store_true",
        help="do not ask before calling (without a terminal, apply never asks)",
    )
    parser.add_argument(
        "--daemon-url",
        default=DEFAULT_DAEMON_URL,
        help="where a daemon that may govern the same cell answers (default: %(default)s)",
    )


def main(argv: Sequence[str]) -> int:
    """Run ``wired apply`` with ``argv`` (without the command name); the exit code."""
    args = command_parser("apply", add_arguments).parse_args(argv)
    approval = Approval(yes=args.yes, interactive=sys.stdin.isatty(), daemon_url=args.daemon_url)
    return asyncio.run(apply_once(args.spec, dry_run=args.dry_run, approval=approval))


@dataclass(frozen=True, slots=True)
class Approval:
    """How ``apply`` gets its go-ahead: asked on a terminal, or given up front."""

    yes: bool = False
    """``--yes``/``--auto-approve``: do not ask."""
    interactive: bool = False
    """stdin is a terminal: ask (unless ``yes``)."""
    answer: Callable[[str], str] = input
    daemon_url: str = DEFAULT_DAEMON_URL


def governing_daemon(url: str, name: str, *, timeout: float = 1.0) -> str | None:
    """A sentence about the daemon at ``url`` if it governs the spec named ``name``."""
    try:
        with urllib.request.urlopen(f"{url.rstrip('/')}/status", timeout=timeout) as response:
            document = json.loads(response.read())
    except (OSError, ValueError):
        return None
    if not isinstance(document, dict) or document.get("metadata", {}).get("name") != name:
        return None
    return (
        f"A wired daemon at {url} governs this cell ({name}, generation"
        f" {document.get('observedGeneration')}): it reconciles to its own spec file and"
        " will undo what differs from it."
    )


async def apply_once(
    path: Path,
    *,
    dry_run: bool = False,
    passes: int = 5,
    approval: Approval | None = None,
    out: TextIO | None = None,
) -> int:
    """``wired apply``: show the plan, ask on a terminal, then call pass after pass.

    Exit 0 when the cell matches, 1 when a call failed, some drift no call repairs or a
    server does not answer (after doing what it safely can), or the plan was not approved.
    """
    out = out or sys.stdout
    approval = approval or Approval()
    target = await load_target(path, out)
    if target is None:
        return EXIT_ERROR
    spec = target.placement.spec

    def show(step: Step) -> None:
        if step.hold is not None and step.hold.reason == "DryRun":
            return
        if step.outcome is not None:
            verdict = (
                "ok"
                if step.outcome.ok
                else f"FAILED {step.outcome.status} {step.outcome.message}".rstrip()
            )
        else:
            verdict = f"skipped: {step.hold.reason if step.hold else ''}"
        print(f"  {step.action.describe()} ... {verdict}", file=out, flush=True)

    informer = _on_demand_informer(spec, on_change=lambda name: None)
    informer.unplaced = target.placement.unplaced
    reconciler = Reconciler(
        observer=informer, effector=informer, queue=RetryBook(clock=time.monotonic), on_step=show
    )
    failed = False
    try:
        report = await reconciler.reconcile(target.desired, dry_run=True)
        first = judge(target.desired, report.actual, report.plan)
        silent = silent_servers(report.cell, target.desired, unplaced=target.placement.unplaced)
        servers = len(report.cell.servers)
        title = f"wired apply: {target.name} ({servers} servers, {len(silent)} unreachable)"
        print(plan_text(report.plan, title=title, verdict=first, silent=silent), file=out)
        if not report.plan.actions:
            return first.exit_code(detailed=False)
        if dry_run:
            print(f"Dry run: {len(report.plan.actions)} call(s) would be made; none was.", file=out)
            return EXIT_ERROR if first.blocked else EXIT_CHANGES
        if not _approved(approval, target.name, out):
            print("Apply cancelled.", file=out)
            return EXIT_ERROR
        print("", file=out)
        for _ in range(passes):
            report = await reconciler.reconcile(target.desired)
            if not report.steps:
                break
            failed = bool(report.failed)
            if failed:
                break
    finally:
        await informer.close()
    last = judge(target.desired, report.actual, report.plan)
    silent = silent_servers(report.cell, target.desired, unplaced=target.placement.unplaced)
    for server in silent:
        print(f"  ! {server.name} at {server.endpoint}: {server.cause}", file=out)
    for drift in last.unrepairable:
        print(f"  ! {drift.ref}: {drift.kind}: {drift.message}", file=out)
    if failed:
        print("Apply failed: a call failed.", file=out)
        return EXIT_ERROR
    if last.blocked:
        print(f"Apply incomplete. {last.summary()}", file=out)
        return EXIT_ERROR
    print("Apply complete. The cell matches the spec.", file=out)
    return EXIT_OK


def _approved(approval: Approval, name: str, out: TextIO) -> bool:
    """Say who else governs the cell; ask on a terminal unless told yes up front."""
    daemon = governing_daemon(approval.daemon_url, name)
    if daemon is not None:
        print(f"\nWarning: {daemon}", file=out)
    if approval.yes or not approval.interactive:
        return True
    out.flush()
    try:
        answer = approval.answer("\n" + QUESTION)
    except EOFError:
        return False
    return answer.strip() == "yes"


OnChange = Callable[[str], None]


def _on_demand_informer(
    spec: WiringSpec, *, on_change: OnChange, subscribe: bool = True, client_name: str = "wired"
) -> OnDemandInformer:
    """The cell as one pass of apply sees and changes it: sessions, discovery, calls."""
    settings = {name: connection_settings(s) for name, s in spec.servers.items()}
    timeouts = {name: parse_duration(s.timeout) for name, s in spec.servers.items()}
    pool = SessionPool(
        settings=lambda name: settings.get(name, ConnectionSettings()),
        timeout=lambda name: timeouts.get(name, 5.0),
        on_change=on_change,
        subscribe=subscribe,
        client_name=client_name,
    )
    return OnDemandInformer(pool=pool, discoverer=discoverer(spec), actuator=Actuator())
