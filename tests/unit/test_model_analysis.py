"""The pure cross-server analysis: wires resolved and merged, findings judged, no sockets.

Scans are built by hand as the browser would report them; hypothesis generates whole
consistent cells to check that nothing is lost, invented or order-dependent.
"""

from __future__ import annotations

import random
from dataclasses import replace

from hypothesis import given, settings
from hypothesis import strategies as st

from wired.contract import WIRING_TYPE_URI, Dialect, Native
from wired.model import FindingKind, ReportedBy, ServerScan, Value, analyse
from wired.model.scan import ScannedActor, ScannedCapability, ScannedWire

T1, T2 = "urn:t:one:1", "urn:t:two:1"


def text(value: str) -> Value:
    """A String property."""
    return Value(type="String", value=value)


def wire(node: str, capability_id: str, endpoint: str, node_id: str) -> ScannedWire:
    """A native wire object naming its remote end."""
    return ScannedWire(
        node_id=node,
        browse_path=("Objects", "W", node),
        properties={
            Native.REMOTE_CAPABILITY_ID: text(capability_id),
            Native.REMOTE_ENDPOINT: text(endpoint),
            Native.REMOTE_NODE_ID: text(node_id),
        },
    )


def capability(
    node: str,
    capability_id: str,
    type_uri: str,
    provided: bool,
    *,
    actor: str = "ns=1;s=A",
    wires: tuple[ScannedWire, ...] = (),
    max_wirings: int | None = None,
) -> ScannedCapability:
    """A well-formed native capability with a Wirings folder."""
    properties = {
        Native.ID: text(capability_id),
        Native.TYPE: text(type_uri),
        Native.PROVIDED: Value(type="Boolean", value=provided),
    }
    if max_wirings is not None:
        properties[Native.MAX_WIRINGS] = Value(type="UInt32", value=max_wirings)
    return ScannedCapability(
        node_id=node,
        browse_path=("Objects", actor, "Capabilities", capability_id),
        actor_node_id=actor,
        dialect=Dialect.NATIVE,
        properties=properties,
        wires=wires,
        lists_wires=True,
    )


def server(
    endpoint: str, *caps: ScannedCapability, wiring: bool = True, actor: str = "ns=1;s=A"
) -> ServerScan:
    """A reachable server with one actor holding ``caps`` (and a Wiring endpoint if asked)."""
    extra: tuple[ScannedCapability, ...] = ()
    if wiring:
        wiring_cap = replace(
            capability(f"{actor}/Wiring", "Wiring", WIRING_TYPE_URI, True, actor=actor),
            methods=(Native.SET_WIRING, Native.CLEAR_WIRING),
        )
        extra = (wiring_cap,)
    all_caps = caps + extra
    return ServerScan(
        endpoint=endpoint,
        actors=(ScannedActor(node_id=actor, browse_path=("Objects", actor), display_name=actor),),
        capabilities=all_caps,
        node_ids=frozenset({actor, "ns=1;s=Vendor"} | {c.node_id for c in all_caps}),
    )


A, B, C = "opc.tcp://a:4840", "opc.tcp://b:4840", "opc.tcp://c:4840"


def test_wire_listed_by_both_ends_is_one_wire_reported_by_both() -> None:
    """A consumer and a provider listing each other give one wire, reported by both."""
    cell = analyse(
        [
            server(
                A, capability("ns=1;s=R", "R", T1, False, wires=(wire("w", "P", B, "ns=1;s=P"),))
            ),
            server(
                B, capability("ns=1;s=P", "P", T1, True, wires=(wire("w", "R", A, "ns=1;s=R"),))
            ),
        ]
    )
    [only] = cell.wires
    assert only.reported_by is ReportedBy.BOTH
    assert (only.consumer.capability_id, only.provider.capability_id) == ("R", "P")
    assert cell.findings == ()


def test_provider_without_wiring_endpoint_is_known_from_the_consumer() -> None:
    """A silent provider without a Wiring endpoint is the partial-information case, no finding."""
    cell = analyse(
        [
            server(
                A, capability("ns=1;s=R", "R", T1, False, wires=(wire("w", "P", B, "ns=1;s=P"),))
            ),
            server(B, capability("ns=1;s=P", "P", T1, True), wiring=False),
        ]
    )
    [only] = cell.wires
    assert only.reported_by is ReportedBy.REQUIRING
    assert only.resolved
    assert cell.findings == ()


def test_provider_with_wiring_endpoint_that_is_silent_disagrees() -> None:
    """A provider that keeps a wire list but omits a consumer naming it is a disagreement."""
    cell = analyse(
        [
            server(
                A, capability("ns=1;s=R", "R", T1, False, wires=(wire("w", "P", B, "ns=1;s=P"),))
            ),
            server(B, capability("ns=1;s=P", "P", T1, True)),
        ]
    )
    assert [(f.kind, f.reason) for f in cell.findings] == [
        (FindingKind.SIDES_DISAGREE, "ProviderSilent")
    ]


def test_endpoint_and_node_spellings_are_normalised_when_resolving() -> None:
    """OPC.TCP://A:4840/ and ns=0-free NodeIds resolve to the same capability."""
    cell = analyse(
        [
            server(
                A,
                capability(
                    "ns=1;s=R",
                    "R",
                    T1,
                    False,
                    wires=(wire("w", "P", "OPC.TCP://B:4840/", "ns=1;s=P"),),
                ),
            ),
            server(B, capability("ns=1;s=P", "P", T1, True), wiring=False),
        ]
    )
    assert cell.wires[0].resolved
    assert cell.findings == ()


def test_compatible_types_are_not_a_mismatch() -> None:
    """A pair declared compatible joins two different type URIs without a finding."""
    scans = [
        server(A, capability("ns=1;s=R", "R", T1, False, wires=(wire("w", "P", B, "ns=1;s=P"),))),
        server(B, capability("ns=1;s=P", "P", T2, True), wiring=False),
    ]
    assert [f.kind for f in analyse(scans).findings] == [FindingKind.TYPE_MISMATCH]
    assert analyse(scans, compatible_types=[(T2, T1)]).findings == ()


def test_exclusive_provider_with_two_consumers_is_over_its_limit() -> None:
    """Two consumers of a MaxWirings=1 provider are one over_max_wirings finding on it."""
    cell = analyse(
        [
            server(
                A,
                capability("ns=1;s=R1", "R1", T1, False, wires=(wire("w1", "P", B, "ns=1;s=P"),)),
                capability("ns=1;s=R2", "R2", T1, False, wires=(wire("w2", "P", B, "ns=1;s=P"),)),
            ),
            server(B, capability("ns=1;s=P", "P", T1, True, max_wirings=1), wiring=False),
        ]
    )
    assert [(f.kind, f.capability_id) for f in cell.findings] == [
        (FindingKind.OVER_MAX_WIRINGS, "P")
    ]
    assert all(FindingKind.OVER_MAX_WIRINGS in w.findings for w in cell.wires)


def test_two_provided_ends_listing_each_other_are_one_wrong_direction_wire() -> None:
    """Both ends listing a provided-to-provided wire give one wire and one finding."""
    cell = analyse(
        [
            server(
                A, capability("ns=1;s=X", "X", T1, True, wires=(wire("w", "Y", B, "ns=1;s=Y"),))
            ),
            server(
                B, capability("ns=1;s=Y", "Y", T1, True, wires=(wire("w", "X", A, "ns=1;s=X"),))
            ),
        ]
    )
    assert len(cell.wires) == 1
    assert [f.kind for f in cell.findings] == [FindingKind.WRONG_DIRECTION]


def test_wire_into_an_unreachable_server_is_dangling_and_never_foreign() -> None:
    """A listed but unreachable server makes its wires dangling (RemoteUnreachable)."""
    cell = analyse(
        [
            server(
                A, capability("ns=1;s=R", "R", T1, False, wires=(wire("w", "P", B, "ns=1;s=P"),))
            ),
            ServerScan(endpoint=B, error="connection refused"),
        ]
    )
    assert sorted((f.kind, f.reason) for f in cell.findings) == [
        (FindingKind.DANGLING_WIRE, "RemoteUnreachable"),
        (FindingKind.SERVER_UNREACHABLE, "Unreachable"),
    ]
    assert not cell.servers[1].reachable


def test_required_wiring_type_and_provided_capabilities_are_not_unwired() -> None:
    """Only required capabilities without any wire are unwired; providers may wait."""
    cell = analyse(
        [server(A, capability("ns=1;s=P", "P", T1, True), capability("ns=1;s=R", "R", T1, False))]
    )
    assert [(f.kind, f.capability_id) for f in cell.findings] == [
        (FindingKind.UNWIRED_REQUIRED, "R")
    ]


def test_same_server_listed_twice_counts_once() -> None:
    """Two scans of one normalised endpoint are one server."""
    cell = analyse([server(A), server("OPC.TCP://a:4840/")])
    assert len(cell.servers) == 1


# ---------------------------------------------------------------------- generated cells


@st.composite
def consistent_cells(draw: st.DrawFn) -> tuple[list[ServerScan], int, int]:
    """A cell where every wire is valid: (scans, wires expected, unwired required expected)."""
    servers = draw(st.integers(min_value=1, max_value=4))
    shapes = [
        [
            (draw(st.booleans()), draw(st.sampled_from([T1, T2])))
            for _ in range(draw(st.integers(min_value=0, max_value=4)))
        ]
        for _ in range(servers)
    ]
    speaks = [draw(st.booleans()) for _ in range(servers)]
    endpoints = [f"opc.tcp://host{i}:4840" for i in range(servers)]
    providers = [(i, j, t) for i, shape in enumerate(shapes) for j, (p, t) in enumerate(shape) if p]
    listed: dict[tuple[int, int], list[ScannedWire]] = {}
    wires = unwired = 0
    for i, shape in enumerate(shapes):
        for j, (provided, type_uri) in enumerate(shape):
            if provided:
                continue
            options = [p for p in providers if p[2] == type_uri]
            if not options or not draw(st.booleans()):
                unwired += 1
                continue
            pi, pj, _ = draw(st.sampled_from(options))
            wires += 1
            listed.setdefault((i, j), []).append(
                wire(f"w{i}.{j}", f"C{pi}.{pj}", endpoints[pi], f"ns=1;s=C{pi}.{pj}")
            )
            if speaks[pi]:
                listed.setdefault((pi, pj), []).append(
                    wire(f"w{pi}.{pj}.{i}.{j}", f"C{i}.{j}", endpoints[i], f"ns=1;s=C{i}.{j}")
                )
    scans = [
        server(
            endpoints[i],
            *(
                capability(
                    f"ns=1;s=C{i}.{j}",
                    f"C{i}.{j}",
                    type_uri,
                    provided,
                    wires=tuple(listed.get((i, j), ())),
                )
                for j, (provided, type_uri) in enumerate(shape)
            ),
            wiring=speaks[i],
        )
        for i, shape in enumerate(shapes)
    ]
    return scans, wires, unwired


@settings(max_examples=150, deadline=None)
@given(consistent_cells())
def test_consistent_cell_keeps_every_wire_and_finds_only_unwired(
    case: tuple[list[ServerScan], int, int],
) -> None:
    """A valid cell loses no wire, invents none, and only its unwired consumers are findings."""
    scans, wires, unwired = case
    cell = analyse(scans)
    assert len(cell.wires) == wires
    assert all(w.resolved and not w.findings for w in cell.wires)
    assert [f.kind for f in cell.findings] == [FindingKind.UNWIRED_REQUIRED] * unwired


@settings(max_examples=100, deadline=None)
@given(consistent_cells(), st.randoms(use_true_random=False))
def test_analysis_does_not_depend_on_server_order(
    case: tuple[list[ServerScan], int, int], shuffle: random.Random
) -> None:
    """Shuffling the servers changes neither the wires nor the findings."""
    scans = case[0]
    shuffled = list(scans)
    shuffle.shuffle(shuffled)
    first, second = analyse(scans), analyse(shuffled)
    assert first.wires == second.wires
    assert first.findings == second.findings


@settings(max_examples=100, deadline=None)
@given(consistent_cells(), st.data())
def test_losing_a_server_turns_its_wires_dangling_without_hiding_others(
    case: tuple[list[ServerScan], int, int], data: st.DataObject
) -> None:
    """An unreachable server dangles exactly the wires listed into it; the others stay."""
    scans = case[0]
    lost = data.draw(st.integers(min_value=0, max_value=len(scans) - 1))
    broken = list(scans)
    broken[lost] = ServerScan(endpoint=scans[lost].endpoint, error="gone")
    before, after = analyse(scans), analyse(broken)
    gone = scans[lost].endpoint
    into = [w for w in before.wires if w.provider.endpoint == gone != w.consumer.endpoint]
    back = [
        w
        for w in before.wires
        if w.consumer.endpoint == gone != w.provider.endpoint and w.reported_by is ReportedBy.BOTH
    ]
    dangling = [f for f in after.findings if f.reason == "RemoteUnreachable"]
    assert len(dangling) == len(into) + len(back)
    assert [s.reachable for s in after.servers].count(False) == 1


# ------------------------------------------------------------------------- NodeId forms

B_NAMESPACES = ("http://opcfoundation.org/UA/", "urn:b:vendor", "urn:b:capabilities")


def test_wire_written_with_a_namespace_uri_reaches_the_capability_found_by_index() -> None:
    """``nsu=<uri>;s=P`` names the capability discovered as ``ns=2;s=P``: one resolved wire."""
    cell = analyse(
        [
            server(
                A,
                capability(
                    "ns=1;s=R",
                    "R",
                    T1,
                    False,
                    wires=(wire("w", "P", B, "nsu=urn:b:capabilities;s=P"),),
                ),
            ),
            replace(
                server(B, capability("ns=2;s=P", "P", T1, True), wiring=False),
                namespaces=B_NAMESPACES,
            ),
        ]
    )
    [only] = cell.wires
    assert only.provider.discovered
    assert (only.provider.capability_id, only.provider.node_id) == ("P", "ns=2;s=P")
    assert cell.findings == ()


def test_both_ends_in_different_forms_merge_into_one_wire() -> None:
    """A consumer writing ``nsu=`` and a provider writing ``ns=`` list one wire, by both."""
    a_namespaces = ("http://opcfoundation.org/UA/", "urn:a:capabilities")
    cell = analyse(
        [
            replace(
                server(
                    A,
                    capability(
                        "ns=1;s=R",
                        "R",
                        T1,
                        False,
                        wires=(wire("w", "P", B, "nsu=urn:b:capabilities;s=P"),),
                    ),
                ),
                namespaces=a_namespaces,
            ),
            replace(
                server(
                    B,
                    capability(
                        "ns=2;s=P",
                        "P",
                        T1,
                        True,
                        wires=(wire("w", "R", A, "nsu=urn:a:capabilities;s=R"),),
                    ),
                ),
                namespaces=B_NAMESPACES,
            ),
        ]
    )
    [only] = cell.wires
    assert only.reported_by is ReportedBy.BOTH
    assert (only.consumer.node_id, only.provider.node_id) == ("ns=1;s=R", "ns=2;s=P")
    assert cell.findings == ()


def test_a_namespace_uri_the_server_lacks_is_a_dangling_wire() -> None:
    """A URI missing from the target's namespace array names no node: RemoteNodeMissing."""
    cell = analyse(
        [
            server(
                A,
                capability(
                    "ns=1;s=R", "R", T1, False, wires=(wire("w", "P", B, "nsu=urn:nope;s=P"),)
                ),
            ),
            replace(server(B, capability("ns=2;s=P", "P", T1, True)), namespaces=B_NAMESPACES),
        ]
    )
    [only] = cell.wires
    assert not only.provider.discovered
    assert [(f.kind, f.reason) for f in cell.findings] == [
        (FindingKind.DANGLING_WIRE, "RemoteNodeMissing")
    ]


def test_a_namespace_uri_naming_a_plain_node_is_not_a_capability() -> None:
    """``nsu=<entry 1>;s=Vendor`` is the browsed ``ns=1;s=Vendor``: NotACapability."""
    cell = analyse(
        [
            server(
                A,
                capability(
                    "ns=1;s=R",
                    "R",
                    T1,
                    False,
                    wires=(wire("w", "P", B, "nsu=urn:b:vendor;s=Vendor"),),
                ),
            ),
            replace(server(B, capability("ns=2;s=P", "P", T1, True)), namespaces=B_NAMESPACES),
        ]
    )
    assert [f.reason for f in cell.findings if f.kind is FindingKind.DANGLING_WIRE] == [
        "NotACapability"
    ]
