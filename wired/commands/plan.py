"""``wired plan SPEC``: discover the cell, plan, and print what apply would do and why.

Exit 0 when the cell matches (without ``--detailed-exitcode``: when nothing blocks), 2 with
``--detailed-exitcode`` when the calls would make it match, 1 when some drift no call
repairs, a name of the spec does not resolve, or a server does not answer. ``Target`` and
``silent_servers`` are shared with ``wired apply``, which shows this plan first.
"""

from __future__ import annotations

import argparse
import asyncio
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

from wired.commands.arguments import command_parser
from wired.commands.connections import discoverer, placed, reachable_endpoints
from wired.ha.etcd import EtcdUnavailable
from wired.ha.spec import compare_with_cell
from wired.model.actual import actual_from_cell
from wired.model.addressing import normalise_endpoint
from wired.model.advice import advise
from wired.model.cell import Cell
from wired.model.desired import Desired
from wired.model.plan import plan
from wired.model.verdict import judge
from wired.render.plan_text import Silent, plan_json, plan_text
from wired.spec import LoadedSpec, SpecRejected, load_spec
from wired.spec.desired import desired_from_spec
from wired.spec.placement import Placement

EXIT_OK, EXIT_ERROR, EXIT_CHANGES = 0, 1, 2


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``wired plan``."""
    parser.add_argument("spec", type=Path)
    parser.add_argument("--json", action="store_true", help="print the plan as JSON")
    parser.add_argument(
        "--detailed-exitcode", action="store_true", help="exit 0 no changes, 1 error, 2 changes"
    )
    parser.add_argument(
        "--ha-etcd",
        metavar="URL[,URL...]",
        default=None,
        help="also show how the file differs from the cell's spec in etcd (active/standby)",
    )


def main(argv: Sequence[str]) -> int:
    """Run ``wired plan`` with ``argv`` (without the command name); the exit code."""
    args = command_parser("plan", add_arguments).parse_args(argv)
    etcd = [u.strip() for u in (args.ha_etcd or "").split(",") if u.strip()]
    return asyncio.run(
        plan_once(
            args.spec,
            as_json=args.json,
            detailed_exitcode=args.detailed_exitcode,
            cell_spec_from=tuple(etcd),
        )
    )


@dataclass(frozen=True, slots=True)
class Target:
    """A loaded spec in the terms the commands need: placed, and as the planner's Desired."""

    loaded: LoadedSpec
    desired: Desired
    placement: Placement

    @property
    def name(self) -> str:
        return self.loaded.spec.metadata.name


async def load_target(path: Path, out: TextIO) -> Target | None:
    """The spec at ``path`` as a ``Target``, its servers named by identity placed by asking
    its discovery servers; None, with its errors on ``out``, if rejected."""
    try:
        loaded = load_spec(path)
    except SpecRejected as rejection:
        print(rejection, file=out)
        return None
    placement = await placed(loaded.spec)
    origins = [loaded.wire_origin(i) for i in range(len(loaded.spec.wires))]
    return Target(loaded, desired_from_spec(placement.spec, origins=origins), placement)


def silent_servers(
    cell: Cell, desired: Desired, *, unplaced: Mapping[str, str] | None = None
) -> list[Silent]:
    """The spec's servers, not suspended, that did not answer, with discovery's cause
    (``unplaced``: the servers the discovery servers place nowhere, and why)."""
    silent = [
        Silent(name, desired.endpoints[name], cause)
        for name, cause in (unplaced or {}).items()
        if name not in desired.suspended_servers
    ]
    seen = {s.name for s in silent}
    for server in cell.servers:
        name = desired.server_of(normalise_endpoint(server.endpoint))
        if name is None or server.reachable or name in desired.suspended_servers or name in seen:
            continue
        seen.add(name)
        silent.append(Silent(name, server.endpoint, server.error or "did not answer"))
    for name, endpoint in desired.endpoints.items():
        if name in seen or name in desired.suspended_servers:
            continue
        if not any(normalise_endpoint(s.endpoint) == endpoint for s in cell.servers):
            silent.append(Silent(name, endpoint, "not discovered"))
    return sorted(silent, key=lambda s: s.name)


async def plan_once(
    path: Path,
    *,
    as_json: bool = False,
    detailed_exitcode: bool = False,
    cell_spec_from: tuple[str, ...] = (),
    out: TextIO | None = None,
) -> int:
    """``wired plan``: discover, plan, print the verdict.

    Exit 0 when the cell matches (without ``--detailed-exitcode``: when nothing blocks),
    2 with ``--detailed-exitcode`` when the calls would make it match, 1 when some drift no
    call repairs, a name of the spec does not resolve, or a server does not answer.
    ``cell_spec_from``: etcd endpoints (``--ha-etcd``): the file is first compared with the
    cell's spec there (what active/standby members follow), and the difference shown.
    """
    out = out or sys.stdout
    target = await load_target(path, out)
    if target is None:
        return EXIT_ERROR
    if cell_spec_from:
        try:
            compared = await compare_with_cell(
                cell_spec_from, name=target.loaded.spec.metadata.name, loaded=target.loaded
            )
        except EtcdUnavailable as exc:
            print(f"wired plan: etcd does not answer: {exc}", file=out)
            return EXIT_ERROR
        print(compared, file=out if not as_json else sys.stderr)
    cell = await discoverer(target.placement.spec).discover(
        reachable_endpoints(target.placement.spec)
    )
    actual = actual_from_cell(cell, target.desired)
    the_plan = plan(target.desired, actual)
    verdict = judge(target.desired, actual, the_plan)
    silent = silent_servers(cell, target.desired, unplaced=target.placement.unplaced)
    advice = advise(target.desired, actual, the_plan)
    code = verdict.exit_code(detailed=detailed_exitcode)
    if as_json:
        text = plan_json(
            the_plan,
            name=target.name,
            generation=1,
            verdict=verdict,
            silent=silent,
            exit_code=code,
            advice=advice,
        )
        print(text, file=out)
    else:
        title = (
            f"wired plan: {target.name} ({len(cell.servers)} servers, {len(silent)} unreachable)"
        )
        text = plan_text(the_plan, title=title, verdict=verdict, silent=silent, advice=advice)
        print(text, file=out)
    return code
