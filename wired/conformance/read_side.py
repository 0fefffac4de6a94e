"""The read-side cases: judge one server's raw scan against the information model.

Each function takes what discovery read (``ServerScan``: every property with its Variant
type) and returns one ``Result``; a failure names the first few offending nodes, what
the rule expects and what was there. Pure: the runner does the reading.
"""

from __future__ import annotations

from collections.abc import Collection, Iterable, Mapping

from wired.conformance.catalogue import Case, Cases, Result, failed, not_applicable, passed
from wired.contract import WIRING_TYPE_URI, Dialect, Native, Prototype
from wired.model.addressing import canonical_node_id, endpoint_problem, is_node_id
from wired.model.addressing import normalise_endpoint as normalise
from wired.model.scan import ScannedCapability, ServerScan, Value

SHOWN = 3
"""Offending nodes named in one failure; the rest are counted."""


def judge_read_side(
    scan: ServerScan,
    *,
    remotes: Mapping[str, ServerScan] = {},
    existing: Collection[str] = (),
) -> list[Result]:
    """Every read case on ``scan``; ``existing``: unbrowsed nodes the runner found to exist."""
    return [
        capability_properties(scan),
        prototype_capability(scan),
        unique_ids(scan),
        max_wirings(scan),
        implemented_by(scan, existing),
        wire_properties(scan),
        wire_targets(scan, remotes),
        wiring_capability(scan),
        wiring_methods(scan),
    ]


def _kind(value: Value | None) -> str:
    if value is None:
        return "missing"
    if value.node_class != "Variable":
        return f"an {value.node_class} node"
    if value.status != "Good":
        return f"unreadable ({value.status})"
    if value.type in ("", "Null"):
        return "empty (Null)"
    return f"{'an array of ' if value.array else 'a '}{value.type}"


def _is(value: Value | None, data_type: str) -> bool:
    return (
        value is not None
        and value.node_class == "Variable"
        and value.status == "Good"
        and value.type == data_type
        and not value.array
        and value.value is not None
    )


def _where(capability: ScannedCapability) -> str:
    return "/".join(capability.browse_path) or capability.node_id


def _verdict(case: Case, expected: str, problems: list[str], checked: int, what: str) -> Result:
    if not checked:
        return not_applicable(case, f"the server has no {what}")
    if not problems:
        return passed(case, f"{checked} {what} checked")
    shown = "; ".join(problems[:SHOWN])
    more = f" (and {len(problems) - SHOWN} more)" if len(problems) > SHOWN else ""
    return failed(case, expected, shown + more)


def _natives(scan: ServerScan) -> list[ScannedCapability]:
    return [c for c in scan.capabilities if c.dialect is Dialect.NATIVE]


def capability_properties(scan: ServerScan) -> Result:
    """Id and Type Strings, Provided Boolean and a Wirings folder on every native capability."""
    problems = []
    natives = _natives(scan)
    for capability in natives:
        props = capability.properties
        wrong = [
            f"{name} is {_kind(props.get(name))}"
            for name, data_type in ((Native.ID, "String"), (Native.TYPE, "String"))
            if not (_is(props.get(name), data_type) and props[name].value)
        ]
        if not _is(props.get(Native.PROVIDED), "Boolean"):
            wrong.append(f"Provided is {_kind(props.get(Native.PROVIDED))}")
        if not capability.lists_wires:
            wrong.append("no Wirings folder")
        if wrong:
            problems.append(f"{_where(capability)}: {', '.join(wrong)}")
    return _verdict(
        Cases.CAPABILITY_PROPERTIES,
        "Id and Type non-empty Strings, Provided a Boolean, a Wirings folder",
        problems,
        len(natives),
        "native capabilities",
    )


def prototype_capability(scan: ServerScan) -> Result:
    """ID, TYPE and ROLE Strings with ROLE Required or Provided, and a WIRING_INFO folder."""
    problems = []
    prototypes = [c for c in scan.capabilities if c.dialect is Dialect.PROTOTYPE]
    for capability in prototypes:
        props = capability.properties
        wrong = [
            f"{name} is {_kind(props.get(name))}"
            for name in (Prototype.ID, Prototype.TYPE, Prototype.ROLE)
            if not (_is(props.get(name), "String") and props[name].value)
        ]
        role = props.get(Prototype.ROLE)
        if not wrong and role is not None and role.value not in _ROLES:
            wrong.append(f"ROLE is {role.value!r}")
        if not capability.lists_wires:
            wrong.append("no WIRING_INFO folder beside CAPABILITIES")
        if wrong:
            problems.append(f"{_where(capability)}: {', '.join(wrong)}")
    return _verdict(
        Cases.PROTOTYPE_CAPABILITY,
        "ID, TYPE, ROLE non-empty Strings, ROLE Required or Provided, a WIRING_INFO folder",
        problems,
        len(prototypes),
        "prototype capabilities",
    )


_ROLES = (Prototype.ROLE_REQUIRED, Prototype.ROLE_PROVIDED)


def _id_of(capability: ScannedCapability) -> str | None:
    name = Native.ID if capability.dialect is Dialect.NATIVE else Prototype.ID
    value = capability.properties.get(name)
    if value is None or not _is(value, "String") or not isinstance(value.value, str):
        return None
    return value.value


def unique_ids(scan: ServerScan) -> Result:
    """No two capabilities of the server share an Id."""
    places: dict[str, list[str]] = {}
    for capability in scan.capabilities:
        capability_id = _id_of(capability)
        if capability_id:
            places.setdefault(capability_id, []).append(_where(capability))
    problems = [
        f"{cid!r} at {' and '.join(where)}" for cid, where in places.items() if len(where) > 1
    ]
    return _verdict(
        Cases.UNIQUE_IDS,
        "each Id once on the server",
        problems,
        len(places),
        "capabilities with an Id",
    )


def max_wirings(scan: ServerScan) -> Result:
    """MaxWirings, where present, is a UInt32 of at least 1 on a provided capability."""
    problems = []
    declared = [c for c in _natives(scan) if Native.MAX_WIRINGS in c.properties]
    for capability in declared:
        value = capability.properties[Native.MAX_WIRINGS]
        provided = capability.properties.get(Native.PROVIDED)
        if not _is(value, "UInt32"):
            problems.append(f"{_where(capability)}: MaxWirings is {_kind(value)}")
        elif not isinstance(value.value, int) or value.value < 1:
            problems.append(f"{_where(capability)}: MaxWirings is {value.value}")
        elif _is(provided, "Boolean") and provided is not None and provided.value is False:
            problems.append(f"{_where(capability)}: MaxWirings on a required capability")
    return _verdict(
        Cases.MAX_WIRINGS,
        "a UInt32 of at least 1, on provided capabilities only",
        problems,
        len(declared),
        "capabilities declaring MaxWirings",
    )


def implemented_by(scan: ServerScan, existing: Collection[str]) -> Result:
    """ImplementedBy, where present, is an array of NodeIds naming nodes of the server."""
    problems = []
    declared = [c for c in _natives(scan) if Native.IMPLEMENTED_BY in c.properties]
    for capability in declared:
        value = capability.properties[Native.IMPLEMENTED_BY]
        if value.type != "NodeId" or not value.array or value.status != "Good":
            problems.append(f"{_where(capability)}: ImplementedBy is {_kind(value)}")
            continue
        items = value.value if isinstance(value.value, tuple) else ()
        missing = [
            str(item)
            for item in items
            if str(item) not in scan.node_ids and str(item) not in existing
        ]
        if missing:
            problems.append(f"{_where(capability)}: no node {', '.join(missing[:SHOWN])}")
    return _verdict(
        Cases.IMPLEMENTED_BY,
        "an array of NodeIds, each a node of this server",
        problems,
        len(declared),
        "capabilities declaring ImplementedBy",
    )


def implemented_targets(scan: ServerScan) -> list[str]:
    """The ImplementedBy NodeIds that the browse did not reach (to be read by the runner)."""
    found: list[str] = []
    for capability in _natives(scan):
        value = capability.properties.get(Native.IMPLEMENTED_BY)
        if value is not None and value.type == "NodeId" and isinstance(value.value, tuple):
            found += [str(v) for v in value.value if is_node_id(str(v))]
    return list(dict.fromkeys(found))


def _wire_problems(capability: ScannedCapability) -> Iterable[str]:
    native = capability.dialect is Dialect.NATIVE
    names = (
        (Native.REMOTE_CAPABILITY_ID, Native.REMOTE_ENDPOINT, Native.REMOTE_NODE_ID)
        if native
        else (Prototype.REMOTE_CAPABILITY_ID, Prototype.REMOTE_ENDPOINT, Prototype.REMOTE_NODE_ID)
    )
    role = Native.REMOTE_ROLE if native else Prototype.REMOTE_ROLE
    for wire in capability.wires:
        props = wire.properties
        where = "/".join(wire.browse_path) or wire.node_id
        if not native and all(_text(props.get(n)) == "" for n in names):
            continue  # an empty WIRING_INFO: unwired
        wrong = [f"{n} is {_kind(props.get(n))}" for n in names if not _is(props.get(n), "String")]
        if role in props and not _is(props[role], "String") and props[role].type != "Null":
            wrong.append(f"{role} is {_kind(props[role])}")
        if not wrong:
            endpoint, node = _text(props[names[1]]), _text(props[names[2]])
            problem = endpoint_problem(endpoint)
            if problem:
                wrong.append(f"{names[1]} {endpoint!r}: {problem}")
            if not is_node_id(node):
                wrong.append(f"{names[2]} {node!r} is not a NodeId")
        if wrong:
            yield f"{where}: {', '.join(wrong)}"


def _text(value: Value | None) -> str:
    return value.value if value is not None and isinstance(value.value, str) else ""


def _listed(scan: ServerScan) -> int:
    count = 0
    for capability in scan.capabilities:
        for wire in capability.wires:
            if capability.dialect is Dialect.NATIVE or any(
                _text(v) for v in wire.properties.values()
            ):
                count += 1
    return count


def wire_properties(scan: ServerScan) -> Result:
    """Each listed wire has the three String properties (and RemoteRole a String)."""
    problems = [p for c in scan.capabilities for p in _wire_problems(c)]
    return _verdict(
        Cases.WIRE_PROPERTIES,
        "RemoteCapabilityId, RemoteEndpoint (opc.tcp://host:port), RemoteNodeId (a NodeId)"
        " as Strings",
        problems,
        _listed(scan),
        "listed wires (run with --write to check the ones the kit sets)",
    )


def wire_targets(scan: ServerScan, remotes: Mapping[str, ServerScan]) -> Result:
    """A wire to this server or to a --remote names a node that exists there."""
    known = {normalise(scan.endpoint): scan, **{normalise(k): v for k, v in remotes.items()}}
    problems = []
    checked = 0
    for capability in scan.capabilities:
        native = capability.dialect is Dialect.NATIVE
        names = (
            (Native.REMOTE_ENDPOINT, Native.REMOTE_NODE_ID)
            if native
            else (Prototype.REMOTE_ENDPOINT, Prototype.REMOTE_NODE_ID)
        )
        for wire in capability.wires:
            endpoint, node = (_text(wire.properties.get(n)) for n in names)
            there = known.get(normalise(endpoint)) if endpoint else None
            if there is None or there.error is not None or not is_node_id(node):
                continue
            checked += 1
            ids = {canonical_node_id(n, there.namespaces) for n in there.node_ids}
            if canonical_node_id(node, there.namespaces) not in ids:
                problems.append(f"{_where(capability)}: {node} is not a node of {endpoint}")
    return _verdict(
        Cases.WIRE_TARGETS,
        "the RemoteNodeId of each wire is a node at its RemoteEndpoint",
        problems,
        checked,
        "wires to this server or a --remote",
    )


def _wiring_capabilities(scan: ServerScan) -> list[ScannedCapability]:
    return [c for c in _natives(scan) if _text(c.properties.get(Native.TYPE)) == WIRING_TYPE_URI]


def wiring_capability(scan: ServerScan) -> Result:
    """At most one Wiring capability per actor, each with Provided = true."""
    problems = []
    wirings = _wiring_capabilities(scan)
    by_actor: dict[str, list[ScannedCapability]] = {}
    for capability in wirings:
        by_actor.setdefault(capability.actor_node_id, []).append(capability)
        provided = capability.properties.get(Native.PROVIDED)
        if not (_is(provided, "Boolean") and provided is not None and provided.value is True):
            shown = provided.value if provided is not None else "missing"
            problems.append(f"{_where(capability)}: Provided is {shown}, not true")
    for actor, found in by_actor.items():
        if len(found) > 1:
            names = ", ".join(_where(c) for c in found)
            problems.append(f"actor {actor} has {len(found)} Wiring capabilities: {names}")
    return _verdict(
        Cases.WIRING_CAPABILITY,
        "one Wiring capability per actor at most, with Provided = true",
        problems,
        len(wirings),
        "Wiring capabilities",
    )


def wiring_methods(scan: ServerScan) -> Result:
    """A native Wiring capability has SetWiring and ClearWiring methods."""
    problems = []
    wirings = _wiring_capabilities(scan)
    for capability in wirings:
        missing = [
            m for m in (Native.SET_WIRING, Native.CLEAR_WIRING) if m not in capability.methods
        ]
        if missing:
            problems.append(f"{_where(capability)}: no {' and no '.join(missing)}")
    return _verdict(
        Cases.WIRING_METHODS,
        "SetWiring and ClearWiring methods under the Wiring capability",
        problems,
        len(wirings),
        "Wiring capabilities",
    )
