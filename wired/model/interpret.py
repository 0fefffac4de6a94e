"""Reading one server's raw scan: typed capabilities and wires, actor trees, local findings.

Everything that can be judged from one server alone is judged here: properties with a
missing or wrongly typed value (malformed capability or wire), two capabilities with one
Id, a browse cut short at the node limit, a server that could not be reached. What needs
the other servers (where a wire leads) is ``wired.model.analysis``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

from wired.contract import WIRING_TYPE_URI, Dialect, Native, Prototype
from wired.model.addressing import browse_path_text, endpoint_problem, is_node_id
from wired.model.cell import (
    Actor,
    Capability,
    Finding,
    FindingKind,
    ListedWire,
    Server,
    WiringEndpoint,
)
from wired.model.scan import ScannedActor, ScannedCapability, ScannedWire, ServerScan, Value

_INTEGER_TYPES = frozenset(
    {"Byte", "SByte", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64"}
)
WIRING_METHODS = (Native.CLEAR_WIRING, Native.SET_WIRING, Prototype.SET_WIRING)


@dataclass(frozen=True, slots=True)
class Placed:
    """A capability with where it lives: what the cross-server analysis indexes."""

    endpoint: str
    actor_node_id: str
    capability: Capability


@dataclass(slots=True)
class Interpreted:
    """One server's typed model, its capabilities by place, and its local findings."""

    server: Server
    capabilities: list[Placed] = field(default_factory=list)
    findings: list[Finding] = field(default_factory=list)


def _describe(value: Value) -> str:
    if value.node_class != "Variable":
        return f"an {value.node_class} node, not a variable"
    if value.status != "Good":
        return f"unreadable ({value.status})"
    if value.type in ("", "Null") or value.value is None:
        return "empty (Null)"
    return f"a{' array of' if value.array else ''} {value.type}"


class _Reader:
    """Pulls typed fields out of one node's properties, collecting what is wrong."""

    def __init__(self, properties: Mapping[str, Value]) -> None:
        self.properties = properties
        self.problems: list[str] = []

    def text(self, name: str, *, required: bool, allow_empty: bool = False) -> str | None:
        value = self.properties.get(name)
        if value is None:
            if required:
                self.problems.append(f"{name} is missing")
            return None
        if (
            value.node_class == "Variable"
            and value.status == "Good"
            and value.type == "String"
            and not value.array
            and isinstance(value.value, str)
        ):
            if value.value or allow_empty:
                return value.value
            self.problems.append(f"{name} is empty")
            return None
        if value.type == "Null" and value.status == "Good" and allow_empty:
            return ""
        self.problems.append(f"{name} is {_describe(value)}, not a String")
        return None

    def boolean(self, name: str) -> bool | None:
        value = self.properties.get(name)
        if value is None:
            self.problems.append(f"{name} is missing")
            return None
        if value.type == "Boolean" and not value.array and isinstance(value.value, bool):
            return value.value
        self.problems.append(f"{name} is {_describe(value)}, not a Boolean")
        return None

    def count(self, name: str) -> int | None:
        value = self.properties.get(name)
        if value is None:
            return None
        raw = value.value
        if (
            value.type in _INTEGER_TYPES
            and not value.array
            and isinstance(raw, int)
            and not isinstance(raw, bool)
        ):
            if raw >= 1:
                return raw
            self.problems.append(f"{name} is {raw}; it must be at least 1 (absent: unlimited)")
            return None
        self.problems.append(f"{name} is {_describe(value)}, not an unsigned integer")
        return None

    def node_ids(self, name: str) -> tuple[str, ...]:
        value = self.properties.get(name)
        if value is None:
            return ()
        raw = value.value
        if value.type == "NodeId" and value.status == "Good":
            items = raw if isinstance(raw, tuple) else (raw,)
            if all(isinstance(item, str) for item in items):
                return tuple(str(item) for item in items)
        self.problems.append(f"{name} is {_describe(value)}, not a list of NodeIds")
        return ()


def _native(scanned: ScannedCapability, path: str) -> tuple[Capability | None, list[str]]:
    reader = _Reader(scanned.properties)
    capability_id = reader.text(Native.ID, required=True)
    type_uri = reader.text(Native.TYPE, required=True)
    provided = reader.boolean(Native.PROVIDED)
    role = reader.text(Native.ROLE, required=False)
    implemented_by = reader.node_ids(Native.IMPLEMENTED_BY)
    max_wirings = reader.count(Native.MAX_WIRINGS)
    if capability_id is None or type_uri is None or provided is None:
        return None, reader.problems
    capability = Capability(
        id=capability_id,
        type=type_uri,
        provided=provided,
        role=role,
        implemented_by=implemented_by,
        max_wirings=max_wirings,
        dialect=Dialect.NATIVE,
        node_id=scanned.node_id,
        browse_path=path,
    )
    return capability, reader.problems


def _prototype(scanned: ScannedCapability, path: str) -> tuple[Capability | None, list[str]]:
    reader = _Reader(scanned.properties)
    capability_id = reader.text(Prototype.ID, required=True)
    type_uri = reader.text(Prototype.TYPE, required=True)
    direction = reader.text(Prototype.ROLE, required=True)
    if direction is not None and direction not in (
        Prototype.ROLE_PROVIDED,
        Prototype.ROLE_REQUIRED,
    ):
        reader.problems.append(
            f"ROLE is {direction!r}; it must be {Prototype.ROLE_REQUIRED!r}"
            f" or {Prototype.ROLE_PROVIDED!r}"
        )
        direction = None
    if capability_id is None or type_uri is None or direction is None:
        return None, reader.problems
    capability = Capability(
        id=capability_id,
        type=type_uri,
        provided=direction == Prototype.ROLE_PROVIDED,
        dialect=Dialect.PROTOTYPE,
        node_id=scanned.node_id,
        browse_path=path,
    )
    return capability, reader.problems


def _wire(scanned: ScannedWire, dialect: Dialect) -> tuple[ListedWire | None, list[str]]:
    """The listed wire, or None when there is none (prototype: empty strings) or it is bad."""
    names = (
        (Native.REMOTE_CAPABILITY_ID, Native.REMOTE_ENDPOINT, Native.REMOTE_NODE_ID)
        if dialect is Dialect.NATIVE
        else (Prototype.REMOTE_CAPABILITY_ID, Prototype.REMOTE_ENDPOINT, Prototype.REMOTE_NODE_ID)
    )
    role_name = Native.REMOTE_ROLE if dialect is Dialect.NATIVE else Prototype.REMOTE_ROLE
    reader = _Reader(scanned.properties)
    prototype = dialect is Dialect.PROTOTYPE
    capability_id, endpoint, node_id = (
        reader.text(name, required=True, allow_empty=prototype) for name in names
    )
    role = reader.text(role_name, required=False, allow_empty=True) or ""
    if reader.problems:
        return None, reader.problems
    assert capability_id is not None
    assert endpoint is not None
    assert node_id is not None
    if prototype and not endpoint:
        return None, []  # the prototype's way of saying "unwired"
    problems = []
    endpoint_issue = endpoint_problem(endpoint)
    if endpoint_issue:
        problems.append(f"{names[1]} {endpoint!r} is not usable: {endpoint_issue}")
    if not is_node_id(node_id):
        problems.append(f"{names[2]} {node_id!r} is not a NodeId")
    if not capability_id:
        problems.append(f"{names[0]} is empty")
    if problems:
        return None, problems
    wire = ListedWire(
        remote_capability_id=capability_id,
        remote_endpoint=endpoint,
        remote_node_id=node_id,
        remote_role=role,
        node_id=scanned.node_id,
        browse_path=browse_path_text(scanned.browse_path),
    )
    return wire, []


def _raw_id(scanned: ScannedCapability) -> str | None:
    """The Id of a capability too malformed to use, when it at least has a String Id."""
    name = Native.ID if scanned.dialect is Dialect.NATIVE else Prototype.ID
    value = scanned.properties.get(name)
    if value is not None and value.type == "String" and isinstance(value.value, str):
        return value.value or None
    return None


def _wiring_endpoint(actor: ScannedActor, capabilities: list[Capability]) -> WiringEndpoint | None:
    methods = set(actor.methods) & {Prototype.SET_WIRING}
    wiring_id = None
    for capability in capabilities:
        if capability.type == WIRING_TYPE_URI and capability.provided:
            wiring_id = capability.id
    if wiring_id is None and not methods:
        return None
    return WiringEndpoint(capability_id=wiring_id, methods=tuple(sorted(methods)))


def interpret(scan: ServerScan) -> Interpreted:
    """The typed model of one server, and what is wrong on it alone."""
    if scan.error is not None:
        server = Server(endpoint=scan.endpoint, reachable=False, error=scan.error)
        finding = Finding(
            kind=FindingKind.SERVER_UNREACHABLE,
            reason="Unreachable",
            server=scan.endpoint,
            message=f"Server {scan.endpoint} could not be read: {scan.error}. Its actors,"
            " capabilities and wires are unknown.",
        )
        return Interpreted(server=server, findings=[finding])
    result = Interpreted(server=Server(endpoint=scan.endpoint, reachable=True))
    by_actor: dict[str, list[Capability]] = {actor.node_id: [] for actor in scan.actors}
    methods_of: dict[str, tuple[str, ...]] = {}
    for scanned in scan.capabilities:
        path = browse_path_text(scanned.browse_path)
        read = _native if scanned.dialect is Dialect.NATIVE else _prototype
        capability, problems = read(scanned, path)
        if problems:
            result.findings.append(
                Finding(
                    kind=FindingKind.MALFORMED_CAPABILITY,
                    reason="BadProperties" if capability else "NotUsable",
                    server=scan.endpoint,
                    browse_path=path,
                    capability_id=capability.id if capability else _raw_id(scanned),
                    node_id=scanned.node_id,
                    message=f"The capability at {path} is malformed: {'; '.join(problems)}."
                    + ("" if capability else " It is left out of the cell."),
                )
            )
        if capability is None:
            continue
        wires: list[ListedWire] = []
        for scanned_wire in scanned.wires:
            wire, wire_problems = _wire(scanned_wire, scanned.dialect)
            if wire is not None:
                wires.append(wire)
            elif wire_problems:
                wire_path = browse_path_text(scanned_wire.browse_path)
                result.findings.append(
                    Finding(
                        kind=FindingKind.MALFORMED_WIRE,
                        reason="BadProperties",
                        server=scan.endpoint,
                        browse_path=path,
                        capability_id=capability.id,
                        node_id=scanned_wire.node_id,
                        message=f"A wire of {capability.id} ({wire_path}) is unusable:"
                        f" {'; '.join(wire_problems)}.",
                    )
                )
        capability = capability.model_copy(update={"wires": tuple(wires)})
        methods_of[scanned.node_id] = scanned.methods
        by_actor.setdefault(scanned.actor_node_id, []).append(capability)
    actors: dict[str, Actor] = {}
    scanned_by_node = {s.node_id: s for s in scan.capabilities}
    for scanned_actor in scan.actors:
        capabilities = by_actor.get(scanned_actor.node_id, [])
        endpoint = _wiring_endpoint(scanned_actor, capabilities)
        if endpoint is not None and endpoint.capability_id is not None:
            wiring_node = next(c.node_id for c in capabilities if c.id == endpoint.capability_id)
            native = set(methods_of.get(wiring_node, ())) & {
                Native.SET_WIRING,
                Native.CLEAR_WIRING,
            }
            endpoint = endpoint.model_copy(
                update={"methods": tuple(sorted({*endpoint.methods, *native}))}
            )
        reporting = endpoint is not None and bool(endpoint.methods)
        placed = []
        for capability in capabilities:
            lists = scanned_by_node[capability.node_id].lists_wires and (
                reporting or bool(capability.wires)
            )
            placed.append(capability.model_copy(update={"lists_wires": lists}))
        result.capabilities.extend(Placed(scan.endpoint, scanned_actor.node_id, c) for c in placed)
        actors[scanned_actor.node_id] = Actor(
            node_id=scanned_actor.node_id,
            browse_path=browse_path_text(scanned_actor.browse_path),
            display_name=scanned_actor.display_name,
            capabilities=tuple(sorted(placed, key=lambda c: c.browse_path)),
            wiring=endpoint,
        )
    result.findings.extend(_duplicates(scan.endpoint, result.capabilities))
    if scan.truncated:
        result.findings.append(
            Finding(
                kind=FindingKind.NODE_LIMIT_REACHED,
                reason="MaxNodes",
                server=scan.endpoint,
                message=f"Browsing {scan.endpoint} stopped after {scan.nodes_browsed} nodes (the"
                f" limit is {scan.max_nodes}); capabilities further down are not shown. Raise"
                " the node limit if the server really is this large.",
            )
        )
    roots = _tree(scan.actors, actors)
    result.server = result.server.model_copy(
        update={
            "actors": roots,
            "nodes_browsed": scan.nodes_browsed,
            "truncated": scan.truncated,
            "requests": scan.requests,
            "namespaces": scan.namespaces,
            "application_uri": scan.application_uri,
        }
    )
    return result


def _tree(scanned: tuple[ScannedActor, ...], actors: Mapping[str, Actor]) -> tuple[Actor, ...]:
    """Root actors with their child actors nested by the nearest actor ancestor."""
    parent_of: dict[str, str | None] = {}
    for actor in scanned:
        parent_of[actor.node_id] = next(
            (node for node in reversed(actor.ancestors) if node in actors), None
        )

    def build(node_id: str) -> Actor:
        children = sorted(
            (child for child, parent in parent_of.items() if parent == node_id),
            key=lambda child: actors[child].browse_path,
        )
        return actors[node_id].model_copy(update={"children": tuple(build(c) for c in children)})

    roots = sorted(
        (node for node, parent in parent_of.items() if parent is None),
        key=lambda node: actors[node].browse_path,
    )
    return tuple(build(root) for root in roots)


def _duplicates(endpoint: str, placed: list[Placed]) -> list[Finding]:
    groups: dict[str, list[Capability]] = {}
    for item in placed:
        groups.setdefault(item.capability.id, []).append(item.capability)
    findings = []
    for capability_id, group in groups.items():
        if len(group) < 2:
            continue
        paths = ", ".join(c.browse_path for c in group)
        for capability in group:
            findings.append(
                Finding(
                    kind=FindingKind.DUPLICATE_CAPABILITY_ID,
                    reason="DuplicateId",
                    server=endpoint,
                    browse_path=capability.browse_path,
                    capability_id=capability_id,
                    node_id=capability.node_id,
                    message=f"{len(group)} capabilities on {endpoint} share the Id"
                    f" {capability_id!r} ({paths}); an Id must be unique on its server, or"
                    " wires cannot tell them apart.",
                )
            )
    return findings
