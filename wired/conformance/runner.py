"""One conformance run: scan the server, judge the read side, rewire it if allowed, restore.

``run_conformance(endpoint, options)`` opens the kit's probe, scans the server and its
``--remote`` counterparts, judges the read cases, and with ``write`` starts the reference
server, runs the write cases and finally puts back the wires each touched capability
had, checking that they are listed again. Without ``write`` every write case is skipped
with the reason. Bounded: every request has the probe's timeout, every wait its limit.
"""

from __future__ import annotations

import asyncio
import contextlib
import socket
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

from wired.actor.definitions import CapabilityDefinition, published_definitions
from wired.actor.signatures import checks_signature
from wired.conformance.answers import WireValues, show, values_of
from wired.conformance.catalogue import Cases, Report, Result, Side, ordered, skipped
from wired.conformance.read_side import implemented_targets, judge_read_side
from wired.conformance.reference import reference_server
from wired.conformance.rig import Restart, Rig
from wired.conformance.subjects import (
    Member,
    Remote,
    Target,
    Targets,
    choose_targets,
    plan_reference,
)
from wired.conformance.write_side import RESTART_WAIT, WriteRun, run_write_side
from wired.contract import WIRING_TYPE_URI
from wired.model import Cell, ServerScan, analyse
from wired.opcua.conformance_probe import ConformanceProbe, probe
from wired.opcua.errors import describe
from wired.opcua.settings import ConnectionSettings, DiscoveryOptions


@dataclass(frozen=True, slots=True)
class RunOptions:
    """How the kit runs. Times in seconds."""

    write: bool = False
    """Run the write cases (they rewire the server, then restore it)."""
    remotes: Sequence[str] = ()
    """Servers with counterparts the server under test should accept."""
    restart: Restart | None = None
    """Restarts the server under test (``--restart-cmd``); None skips the restart case."""
    restart_wait: float = RESTART_WAIT
    reference_host: str = "127.0.0.1"
    """Where the reference server listens; the server under test must reach it there."""
    timeout: float = 10.0
    """Per request of the kit's own sessions."""
    settings: Mapping[str, ConnectionSettings] = field(default_factory=dict)
    """Security and user per endpoint (default: anonymous, unsecured)."""


async def run_conformance(endpoint: str, options: RunOptions | None = None) -> Report:
    """The conformance report of the server at ``endpoint``."""
    options = options or RunOptions()
    loop = asyncio.get_running_loop()
    started = loop.time()
    discovery = DiscoveryOptions(timeout=options.timeout)
    settings = options.settings.get(endpoint, ConnectionSettings())
    try:
        async with probe(endpoint, settings=settings, options=discovery) as own:
            report = await _run(own, endpoint, options, discovery)
    except Exception as exc:  # the server could not be tested at all
        return Report(
            endpoint=endpoint,
            results=(),
            write=options.write,
            reachable=False,
            error=describe(exc, timeout=options.timeout),
            remotes=tuple(options.remotes),
            seconds=loop.time() - started,
        )
    return Report(
        endpoint=report.endpoint,
        results=report.results,
        write=report.write,
        remotes=report.remotes,
        restored=report.restored,
        restore_note=report.restore_note,
        notes=report.notes,
        seconds=loop.time() - started,
    )


@dataclass(frozen=True, slots=True)
class _Remote:
    scan: ServerScan
    cell: Cell
    members: dict[str, tuple[Member, ...]]


async def _scan_remote(endpoint: str, options: RunOptions, discovery: DiscoveryOptions) -> _Remote:
    settings = options.settings.get(endpoint, ConnectionSettings())
    async with probe(endpoint, settings=settings, options=discovery, events=False) as remote:
        scan = await remote.scan()
        cell = analyse([scan])
        return _Remote(scan, cell, await _members(remote, cell))


async def _members(client: ConformanceProbe, cell: Cell) -> dict[str, tuple[Member, ...]]:
    """Members of each provided type as its ImplementedBy shows them, by type URI."""
    found: dict[str, tuple[Member, ...]] = {}
    for _, _, capability in cell.capabilities():
        if (
            not capability.provided
            or not capability.implemented_by
            or capability.type == WIRING_TYPE_URI
            or capability.type in found
        ):
            continue
        facts = await client.describe(list(capability.implemented_by))
        members = tuple(
            Member(f.browse_name, f.node_class)
            for f in facts.values()
            if f.browse_name is not None and f.node_class is not None
        )
        if members:
            found[capability.type] = members
    return found


async def _run(
    own: ConformanceProbe, endpoint: str, options: RunOptions, discovery: DiscoveryOptions
) -> Report:
    scan = await own.scan()
    remotes: dict[str, _Remote] = {}
    notes: list[str] = []
    for remote in options.remotes:
        try:
            remotes[remote] = await _scan_remote(remote, options, discovery)
        except Exception as exc:  # a missing counterpart is a note; its cases say the rest
            notes.append(f"--remote {remote} could not be read: {describe(exc)}")
    unbrowsed = [n for n in implemented_targets(scan) if n not in scan.node_ids]
    facts = await own.describe(unbrowsed) if unbrowsed else {}
    existing = [n for n, f in facts.items() if f.browse_name is not None]
    results: list[Result] = judge_read_side(
        scan, remotes={k: v.scan for k, v in remotes.items()}, existing=existing
    )
    restored: bool | None = None
    restore_note = ""
    if not options.write:
        results += [
            skipped(c, "read-only run: pass --write to rewire the server (it is restored after)")
            for c in Cases.all()
            if c.side is Side.WRITE
        ]
    else:
        cell = analyse([scan])
        members: dict[str, tuple[Member, ...]] = {
            d.type_uri: published_members(d) for d in published_definitions() if d.members
        }
        for remote_run in remotes.values():
            for kind, found in remote_run.members.items():
                members.setdefault(kind, found)
        for kind, found in (await _members(own, cell)).items():
            members.setdefault(kind, found)
        write_results, restored, restore_note = await _write_side(
            own, cell, remotes, members, options
        )
        results += write_results
    return Report(
        endpoint=endpoint,
        results=ordered(results),
        write=options.write,
        remotes=tuple(options.remotes),
        restored=restored,
        restore_note=restore_note,
        notes=tuple(notes),
    )


def published_members(definition: CapabilityDefinition) -> tuple[Member, ...]:
    """The members of a published definition as the reference server exposes them (IM-43)."""
    return tuple(
        Member(
            m.browse_name,
            m.kind.value,
            m.data_type,
            tuple((a.name, a.data_type) for a in m.inputs),
            tuple((a.name, a.data_type) for a in m.outputs),
            checks_signature(m),
        )
        for m in definition.members
    )


def _remote_pool(targets: Targets, remotes: Mapping[str, _Remote]) -> dict[str, list[Remote]]:
    pool: dict[str, list[Remote]] = {}
    for target in targets.all():
        wanted = pool.setdefault(target.capability.node_id, [])
        for endpoint, remote in remotes.items():
            for _, _, capability in remote.cell.capabilities():
                if (
                    capability.type == target.capability.type
                    and capability.provided != target.capability.provided
                ):
                    wanted.append(
                        Remote(capability.id, endpoint, capability.node_id, capability.role or "")
                    )
    return pool


def _free_endpoint(host: str) -> str:
    """An opc.tcp endpoint on ``host`` where nobody listens (a port just released)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe_socket:
        probe_socket.bind((host, 0))
        port = probe_socket.getsockname()[1]
    return f"opc.tcp://{host}:{port}"


async def _write_side(
    own: ConformanceProbe,
    cell: Cell,
    remotes: Mapping[str, _Remote],
    members: Mapping[str, tuple[Member, ...]],
    options: RunOptions,
) -> tuple[list[Result], bool | None, str]:
    [server] = cell.servers
    targets = choose_targets(server)
    original = {
        t.capability.node_id: tuple(values_of(w) for w in t.capability.wires) for t in targets.all()
    }
    plan = plan_reference(targets.all(), members)
    async with reference_server(plan, host=options.reference_host) as reference:
        rig = Rig(own)
        run = WriteRun(
            rig=rig,
            targets=targets,
            reference=reference,
            counterparts=dict(plan.counterparts),
            remote_pool=_remote_pool(targets, remotes),
            unreachable=_free_endpoint(options.reference_host),
            restart=options.restart,
            restart_wait=options.restart_wait,
        )
        try:
            results = await run_write_side(run)
        finally:
            restored, note = await _restore(rig, original)
    return results, restored, note


async def _restore(
    rig: Rig, original: Mapping[str, tuple[WireValues, ...]]
) -> tuple[bool | None, str]:
    """Put back the wires each touched capability had; whether they are listed again."""
    if not rig.touched:
        return None, ""
    rig.case_id = "restore"
    problems = []
    for node_id, target in rig.touched.items():
        wanted = original.get(node_id, ())
        try:
            listed = await _put_back(rig, target, wanted)
        except Exception as exc:  # said in the report: the operator must look at it
            problems.append(f"{target.name}: {type(exc).__name__}: {exc}")
            continue
        if sorted(listed) != sorted(wanted):
            problems.append(f"{target.name} lists {show(listed)}, had {show(wanted)}")
    if problems:
        return False, "; ".join(problems)
    return True, f"{len(rig.touched)} capabilities as found"


async def _put_back(
    rig: Rig, target: Target, wanted: tuple[WireValues, ...]
) -> tuple[WireValues, ...]:
    listed = await rig.listed(target)
    if sorted(listed) == sorted(wanted):
        return listed
    listed = await rig.reset(target)
    for capability_id, endpoint, node_id, role in wanted:
        with contextlib.suppress(Exception):
            _, listed = await rig.set(target, Remote(capability_id, endpoint, node_id, role))
    return await rig.listed(target)
