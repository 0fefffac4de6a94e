"""The cross-server analysis: resolve every wire to the capability it names, and judge the cell.

``analyse`` is a pure function of the servers' raw scans. A wire's remote end is matched
by normalised endpoint and NodeId to a discovered capability, the NodeId compared as a node
(``canonical_node_id`` through the target server's namespace array: ``ns=2;s=x`` and
``nsu=<uri>;s=x`` are one node), while the ends show it as written; wires listed by both ends
are merged, and wires known from one end only are kept (a provider without a Wiring
endpoint lists nothing, yet its consumers name it). Servers outside the discovered set
are never contacted: a wire to one is reported as foreign.
"""

from __future__ import annotations

from collections.abc import Collection, Iterable
from dataclasses import dataclass, field

from wired.contract import WIRING_TYPE_URI
from wired.model.addressing import canonical_node_id, normalise_endpoint, normalise_node_id
from wired.model.cell import (
    SCHEMA,
    Cell,
    Finding,
    FindingKind,
    ListedWire,
    ReportedBy,
    Summary,
    Wire,
    WireEnd,
)
from wired.model.interpret import Interpreted, Placed, interpret
from wired.model.scan import ServerScan

Key = tuple[str, str]
"""A capability's address: normalised endpoint and canonical NodeId."""


@dataclass(slots=True)
class _Draft:
    consumer: WireEnd
    provider: WireEnd
    consumer_key: Key
    provider_key: Key
    listed_by: set[Key] = field(default_factory=set)
    findings: set[FindingKind] = field(default_factory=set)


def _end(placed: Placed) -> WireEnd:
    return WireEnd(
        endpoint=normalise_endpoint(placed.endpoint),
        node_id=normalise_node_id(placed.capability.node_id),
        capability_id=placed.capability.id,
        discovered=True,
    )


def _side(capability_provided: bool) -> str:
    return "provided" if capability_provided else "required"


class _Analysis:
    def __init__(self, scans: Iterable[ServerScan], compatible: Collection[tuple[str, str]]):
        self.compatible = {(a, b) for a, b in compatible} | {(b, a) for a, b in compatible}
        self.servers: dict[str, Interpreted] = {}
        self.node_ids: dict[str, frozenset[str]] = {}
        self.truncated: dict[str, bool] = {}
        self.namespaces: dict[str, tuple[str, ...]] = {}
        for scan in scans:
            endpoint = normalise_endpoint(scan.endpoint)
            if endpoint in self.servers:
                continue  # the same server named twice is asked once
            self.servers[endpoint] = interpret(scan)
            self.namespaces[endpoint] = scan.namespaces
            self.node_ids[endpoint] = frozenset(
                canonical_node_id(n, scan.namespaces) for n in scan.node_ids
            )
            self.truncated[endpoint] = scan.truncated
        self.index: dict[Key, Placed] = {}
        for interpreted in self.servers.values():
            for placed in interpreted.capabilities:
                self.index.setdefault(self._key(placed.endpoint, placed.capability.node_id), placed)
        self.findings: list[Finding] = [f for i in self.servers.values() for f in i.findings]
        self.drafts: dict[tuple[Key, Key], _Draft] = {}

    def _key(self, endpoint: str, node_id: str) -> Key:
        """The address of ``node_id`` on ``endpoint``, its NodeId read through that server's
        namespace array (a server not discovered has none: the text is compared)."""
        where = normalise_endpoint(endpoint)
        return (where, canonical_node_id(node_id, self.namespaces.get(where, ())))

    # ------------------------------------------------------------------ findings

    def _report(
        self,
        kind: FindingKind,
        reason: str,
        placed: Placed,
        message: str,
        *,
        node_id: str | None = None,
        remote: WireEnd | None = None,
    ) -> None:
        self.findings.append(
            Finding(
                kind=kind,
                reason=reason,
                server=placed.endpoint,
                browse_path=placed.capability.browse_path,
                capability_id=placed.capability.id,
                node_id=node_id or placed.capability.node_id,
                message=message,
                remote=remote,
            )
        )

    # ------------------------------------------------------------------ resolution

    def _draft(
        self, reporter: Placed, remote: WireEnd, remote_key: Key, remote_provided: bool | None
    ) -> _Draft:
        local = _end(reporter)
        local_key = self._key(reporter.endpoint, reporter.capability.node_id)
        provided = reporter.capability.provided
        if remote_provided is not None and remote_provided == provided:
            key = (min(local_key, remote_key), max(local_key, remote_key))
            pair, keys = (local, remote), (local_key, remote_key)
        elif provided:
            key = keys = (remote_key, local_key)
            pair = (remote, local)
        else:
            key = keys = (local_key, remote_key)
            pair = (local, remote)
        draft = self.drafts.setdefault(
            key, _Draft(pair[0], pair[1], consumer_key=keys[0], provider_key=keys[1])
        )
        draft.listed_by.add(local_key)
        return draft

    def resolve(self, reporter: Placed, wire: ListedWire) -> None:
        capability = reporter.capability
        endpoint = normalise_endpoint(wire.remote_endpoint)
        node_id = normalise_node_id(wire.remote_node_id)
        key = self._key(endpoint, wire.remote_node_id)
        claimed = WireEnd(
            endpoint=endpoint,
            node_id=node_id,
            capability_id=wire.remote_capability_id,
            discovered=False,
        )
        says = f"{capability.id} is wired to {wire.remote_capability_id} at {node_id} on {endpoint}"
        target_server = self.servers.get(endpoint)
        target = self.index.get(key)
        if target_server is None:
            self._draft(reporter, claimed, key, None).findings.add(FindingKind.FOREIGN_WIRE)
            self._report(
                FindingKind.FOREIGN_WIRE,
                "EndpointNotDiscovered",
                reporter,
                f"{says}, a server that is not among those being discovered; wired did not"
                " contact it. Add that server to the list, or clear the wire if it is stale.",
                node_id=wire.node_id,
                remote=claimed,
            )
            return
        if target is None:
            if not target_server.server.reachable:
                reason, why = "RemoteUnreachable", "but that server could not be reached"
            elif key[1] in self.node_ids[endpoint]:
                reason, why = "NotACapability", "but that node is not a capability"
            else:
                reason = "RemoteNodeMissing"
                why = "but that server has no such node"
                if self.truncated[endpoint]:
                    why += " in the part browsed before the node limit"
            self._draft(reporter, claimed, key, None).findings.add(FindingKind.DANGLING_WIRE)
            self._report(
                FindingKind.DANGLING_WIRE,
                reason,
                reporter,
                f"{says}, {why}. The wire leads nowhere; rewire or clear it.",
                node_id=wire.node_id,
                remote=claimed,
            )
            return
        remote = _end(target)
        draft = self._draft(reporter, remote, key, target.capability.provided)
        if target.capability.id != wire.remote_capability_id:
            draft.findings.add(FindingKind.DANGLING_WIRE)
            self._report(
                FindingKind.DANGLING_WIRE,
                "IdDiffers",
                reporter,
                f"{says}, but that node is capability {target.capability.id!r}, not"
                f" {wire.remote_capability_id!r}. The wire names the wrong capability.",
                node_id=wire.node_id,
                remote=remote,
            )

    # ------------------------------------------------------------------ judging wires

    def judge(self) -> None:
        for draft in self.drafts.values():
            consumer = self.index.get(draft.consumer_key)
            provider = self.index.get(draft.provider_key)
            if consumer is None or provider is None:
                continue
            reporter = consumer if draft.consumer_key in draft.listed_by else provider
            c, p = consumer.capability, provider.capability
            if c.provided == p.provided:
                draft.findings.add(FindingKind.WRONG_DIRECTION)
                self._report(
                    FindingKind.WRONG_DIRECTION,
                    "SameDirection",
                    reporter,
                    f"{c.id} and {p.id} are both {_side(c.provided)}: a wire must join a"
                    " required capability to a provided one.",
                    remote=_end(provider if reporter is consumer else consumer),
                )
                continue
            if c.type != p.type and (c.type, p.type) not in self.compatible:
                draft.findings.add(FindingKind.TYPE_MISMATCH)
                self._report(
                    FindingKind.TYPE_MISMATCH,
                    "IncompatibleTypes",
                    consumer,
                    f"{c.id} requires {c.type} but is wired to {p.id}, which provides {p.type}.",
                    remote=_end(provider),
                )
            if len(draft.listed_by) == 1:
                silent = provider if reporter is consumer else consumer
                if silent.capability.lists_wires:
                    draft.findings.add(FindingKind.SIDES_DISAGREE)
                    self._report(
                        FindingKind.SIDES_DISAGREE,
                        "ProviderSilent" if silent is provider else "ConsumerSilent",
                        reporter,
                        f"{reporter.capability.id} on {reporter.endpoint} lists a wire to"
                        f" {silent.capability.id} on {silent.endpoint}, but"
                        f" {silent.capability.id} does not list it back. The two ends"
                        " disagree; set the wire again or clear it.",
                        remote=_end(silent),
                    )

    def judge_capabilities(self) -> None:
        consumers_of: dict[Key, list[_Draft]] = {}
        wired: set[Key] = set()
        for draft in self.drafts.values():
            if FindingKind.WRONG_DIRECTION in draft.findings:
                continue
            consumers_of.setdefault(draft.provider_key, []).append(draft)
            wired.add(draft.consumer_key)
        for key, placed in self.index.items():
            capability = placed.capability
            if capability.provided and capability.max_wirings is not None:
                drafts = consumers_of.get(key, [])
                if len(drafts) > capability.max_wirings:
                    names = ", ".join(
                        f"{d.consumer.capability_id} on {d.consumer.endpoint}" for d in drafts
                    )
                    for draft in drafts:
                        draft.findings.add(FindingKind.OVER_MAX_WIRINGS)
                    self._report(
                        FindingKind.OVER_MAX_WIRINGS,
                        "TooManyConsumers",
                        placed,
                        f"{capability.id} serves at most {capability.max_wirings} consumer(s),"
                        f" but {len(drafts)} are wired to it: {names}.",
                    )
            if (
                not capability.provided
                and capability.type != WIRING_TYPE_URI
                and key not in wired
                and not capability.wires
            ):
                self._report(
                    FindingKind.UNWIRED_REQUIRED,
                    "NoWire",
                    placed,
                    f"{capability.id} ({capability.type}) on {placed.endpoint} is required but"
                    " not wired to any provider.",
                )

    # ------------------------------------------------------------------ result

    def cell(self) -> Cell:
        wires = []
        for draft in self.drafts.values():
            consumer_key, provider_key = draft.consumer_key, draft.provider_key
            if consumer_key in draft.listed_by and provider_key in draft.listed_by:
                reported = ReportedBy.BOTH
            elif consumer_key in draft.listed_by:
                consumer = self.index.get(consumer_key)
                required = consumer is None or not consumer.capability.provided
                reported = ReportedBy.REQUIRING if required else ReportedBy.PROVIDING
            else:
                reported = ReportedBy.PROVIDING
            wires.append(
                Wire(
                    consumer=draft.consumer,
                    provider=draft.provider,
                    reported_by=reported,
                    findings=tuple(sorted(draft.findings)),
                )
            )
        wires.sort(
            key=lambda w: (
                w.consumer.endpoint,
                w.consumer.node_id,
                w.provider.endpoint,
                w.provider.node_id,
            )
        )
        findings = sorted(
            self.findings,
            key=lambda f: (f.server, f.browse_path or "", f.kind, f.node_id or "", f.message),
        )
        servers = tuple(i.server for i in self.servers.values())
        summary = Summary(
            servers=len(servers),
            reachable=sum(1 for s in servers if s.reachable),
            actors=sum(1 for s in servers for _ in s.all_actors()),
            capabilities=len(self.index),
            wires=len(wires),
            findings=len(findings),
        )
        return Cell(
            schema=SCHEMA,
            servers=servers,
            wires=tuple(wires),
            findings=tuple(findings),
            summary=summary,
        )


def analyse(
    scans: Iterable[ServerScan], *, compatible_types: Collection[tuple[str, str]] = ()
) -> Cell:
    """The discovered cell from the raw scans of its servers: resolved wires and findings.

    ``compatible_types``: pairs of distinct type URIs that may be wired to each other (equal
    URIs always may); discovery itself knows no capability definitions.
    """
    analysis = _Analysis(scans, compatible_types)
    for interpreted in analysis.servers.values():
        for placed in interpreted.capabilities:
            for wire in placed.capability.wires:
                analysis.resolve(placed, wire)
    analysis.judge()
    analysis.judge_capabilities()
    return analysis.cell()
