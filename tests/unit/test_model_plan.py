"""The planner: examples of each rule, and properties over random cells (hypothesis)."""

from __future__ import annotations

from dataclasses import dataclass, replace

from hypothesis import given, settings
from hypothesis import strategies as st

from wired.contract import WIRING_TYPE_URI, Dialect
from wired.model.actual import Actual, Facts, Remote, Rewire, actual_from_cell, remember
from wired.model.cell import Actor, Capability, Cell, ListedWire, Server, Summary, WiringEndpoint
from wired.model.desired import Desired, DesiredWire, Ref
from wired.model.plan import REPAIRABLE, Action, DriftKind, Op, apply, apply_all, capacity, plan

SYNC = "urn:test:sync"
OTHER = "urn:test:other"
NATIVE_REWIRE = frozenset({"SetWiring", "ClearWiring"})


def endpoint(server: str) -> str:
    return f"opc.tcp://{server}:4840"


def facts(
    server: str,
    cap: str,
    *,
    provided: bool,
    type_: str = SYNC,
    max_wirings: int | None = None,
    rewirable: bool = True,
) -> Facts:
    rewire = Rewire(f"ns=2;s={server}/Wiring", Dialect.NATIVE, NATIVE_REWIRE) if rewirable else None
    return Facts(
        ref=Ref(server, cap),
        endpoint=endpoint(server),
        node_id=f"ns=2;s=capability/{cap}",
        type=type_,
        provided=provided,
        max_wirings=max_wirings,
        rewire=rewire,
    )


def cell(
    *items: Facts,
    wires: dict[Ref, tuple[Remote, ...]] | None = None,
    down: frozenset[str] = frozenset(),
) -> Actual:
    return Actual({f.ref: f for f in items}, dict(wires or {}), down)


def desired(
    *pairs: tuple[str, str],
    servers: tuple[str, ...] = ("t1", "t2", "p1", "p2"),
    prune: bool = True,
    **kw: object,
) -> Desired:
    return Desired(
        endpoints={s: endpoint(s) for s in servers},
        wires=tuple(DesiredWire(Ref.parse(c), Ref.parse(p)) for c, p in pairs),
        prune=prune,
        **kw,  # type: ignore[arg-type]
    )


T1N = facts("t1", "NORTH_CLIENT", provided=False)
T1S = facts("t1", "SOUTH_CLIENT", provided=False)
P1 = facts("p1", "SyncServer", provided=True, max_wirings=1, rewirable=False)
P2 = facts("p2", "SyncServer", provided=True, max_wirings=1, rewirable=False)


def run(d: Desired, a: Actual) -> Actual:
    """Apply every action of the plan in the pure model."""
    for action in plan(d, a).actions:
        a = apply(a, action)
    return a


# ------------------------------------------------------------------------- examples


def test_missing_wire_is_planned_as_an_addition() -> None:
    """An unwired required capability gets one SetWiring to its provider, shown as '+'."""
    result = plan(desired(("t1/NORTH_CLIENT", "p1/SyncServer")), cell(T1N, P1))
    [action] = result.actions
    assert (action.op, action.target, action.symbol) == (Op.SET, T1N.ref, "+")
    assert action.remote == P1.remote
    assert [d.kind for d in result.drift] == [DriftKind.MISSING_WIRE]


def test_converged_cell_has_an_empty_plan() -> None:
    """A cell that matches the spec plans nothing and reports no drift."""
    a = cell(T1N, P1, wires={T1N.ref: (P1.remote,)})
    result = plan(desired(("t1/NORTH_CLIENT", "p1/SyncServer")), a)
    assert result.actions == ()
    assert result.drift == ()


def test_wrong_wire_is_a_rewire() -> None:
    """A capability wired to another provider is rewired ('~') and reported as WrongWire."""
    a = cell(T1N, P1, P2, wires={T1N.ref: (P2.remote,)})
    [action] = plan(desired(("t1/NORTH_CLIENT", "p1/SyncServer")), a).actions
    assert (action.symbol, action.kind) == ("~", DriftKind.WRONG_WIRE)


def test_swap_of_two_exclusive_providers_breaks_before_making() -> None:
    """Swapping two consumers between exclusive providers clears one first: never two on one."""
    a = cell(T1N, T1S, P1, P2, wires={T1N.ref: (P1.remote,), T1S.ref: (P2.remote,)})
    d = desired(("t1/NORTH_CLIENT", "p2/SyncServer"), ("t1/SOUTH_CLIENT", "p1/SyncServer"))
    actions = plan(d, a).actions
    assert [x.op for x in actions] == [Op.CLEAR, Op.SET, Op.SET]
    cleared = actions[0].target
    assert [x.target for x in actions[1:]] == [*sorted({T1N.ref, T1S.ref} - {cleared}), cleared]
    for action in actions:
        a = apply(a, action)
        assert len(a.consumers(P1.ref)) <= 1
        assert len(a.consumers(P2.ref)) <= 1
    assert a.listed(T1N.ref) == (P2.remote,)
    assert a.listed(T1S.ref) == (P1.remote,)


def test_spec_giving_an_exclusive_provider_two_consumers_applies_only_one() -> None:
    """Discovered MaxWirings=1 with two desired consumers: one is wired, the other reported."""
    d = desired(("t1/NORTH_CLIENT", "p1/SyncServer"), ("t1/SOUTH_CLIENT", "p1/SyncServer"))
    result = plan(d, cell(T1N, T1S, P1))
    assert [a.target for a in result.actions] == [T1N.ref]
    assert any(x.kind is DriftKind.SPEC_EXCEEDS_CAPACITY and x.ref == T1S.ref for x in result.drift)


def test_unreachable_server_is_neither_wired_nor_unwired() -> None:
    """A wire whose server is down waits: no action, ServerUnreachable drift."""
    a = cell(T1N, P1, down=frozenset({"p1"}))
    result = plan(desired(("t1/NORTH_CLIENT", "p1/SyncServer")), a)
    assert result.actions == ()
    assert [x.kind for x in result.drift] == [DriftKind.SERVER_UNREACHABLE]


def test_prune_removes_unnamed_wires_and_no_prune_only_reports() -> None:
    """With prune an extra wire is cleared; without, it is reported and left alone."""
    a = cell(T1N, T1S, P1, P2, wires={T1S.ref: (P2.remote,)})
    pruned = plan(desired(("t1/NORTH_CLIENT", "p1/SyncServer")), a)
    assert [(x.op, x.target) for x in pruned.actions] == [(Op.CLEAR, T1S.ref), (Op.SET, T1N.ref)]
    kept = plan(desired(("t1/NORTH_CLIENT", "p1/SyncServer"), prune=False), a)
    assert [(x.op, x.target) for x in kept.actions] == [(Op.SET, T1N.ref)]
    assert any(x.kind is DriftKind.UNGOVERNED_WIRE and x.ref == T1S.ref for x in kept.drift)


def test_type_mismatch_and_missing_capability_are_reported_not_called() -> None:
    """A wire between incompatible types, or to a capability that is not there, calls nothing."""
    other = facts("p2", "SyncServer", provided=True, type_=OTHER, rewirable=False)
    result = plan(
        desired(("t1/NORTH_CLIENT", "p2/SyncServer"), ("t1/SOUTH_CLIENT", "p1/Nope")),
        cell(T1N, T1S, other),
    )
    assert result.actions == ()
    assert {x.kind for x in result.drift} == {DriftKind.TYPE_MISMATCH, DriftKind.CAPABILITY_MISSING}


def test_declared_compatibility_allows_a_wire() -> None:
    """Types declared compatible in the spec may be wired."""
    other = facts("p2", "SyncServer", provided=True, type_=OTHER, rewirable=False)
    d = desired(("t1/NORTH_CLIENT", "p2/SyncServer"), compatible={SYNC: frozenset({OTHER})})
    assert [a.op for a in plan(d, cell(T1N, other)).actions] == [Op.SET]


def test_provider_with_wiring_endpoint_is_told_its_consumer() -> None:
    """Turntable to turntable: set the requiring side, then list the consumer on the provider."""
    east = facts("t1", "EAST_CLIENT", provided=False)
    west = facts("t2", "WEST_SERVER", provided=True, max_wirings=1)
    actions = plan(desired(("t1/EAST_CLIENT", "t2/WEST_SERVER")), cell(east, west)).actions
    assert [(a.op, a.target, a.remote) for a in actions] == [
        (Op.SET, east.ref, west.remote),
        (Op.SET, west.ref, east.remote),
    ]


def test_provider_keeps_its_consumer_while_the_consumers_server_is_down() -> None:
    """A provider's listing of a consumer on a server that does not answer is left alone."""
    east = facts("t1", "EAST_CLIENT", provided=False)
    west = facts("t2", "WEST_SERVER", provided=True, max_wirings=1)
    d = desired(("t1/EAST_CLIENT", "t2/WEST_SERVER"))
    # t1 is down: its capabilities are not seen, so t2's listing of t1 resolves to nothing.
    a = cell(west, wires={west.ref: (east.remote,)}, down=frozenset({"t1"}))
    result = plan(d, a)
    assert result.actions == ()
    assert DriftKind.EXTRA_WIRE not in {x.kind for x in result.drift}
    # A listing that points at a server the spec does not list is kept while t1 is down
    # (it may be t1 at a mistyped address), and removed once every server answers.
    stranger = Remote("opc.tcp://stranger:4840", "ns=2;s=capability/X", "X")
    a = cell(west, wires={west.ref: (east.remote, stranger)}, down=frozenset({"t1"}))
    assert plan(d, a).actions == ()
    a = cell(east, west, wires={east.ref: (west.remote,), west.ref: (east.remote, stranger)})
    assert [(x.op, x.remote) for x in plan(d, a).actions] == [(Op.CLEAR, stranger)]


def test_remembered_consumers_and_providers_of_a_down_server_are_left_alone() -> None:
    """A remembered consumer the spec does not govern stays listed by its provider; a
    remembered provider with two consumers is no drift of now (it is not seen)."""
    east = facts("t1", "EAST_CLIENT", provided=False)
    west = facts("t2", "WEST_SERVER", provided=True, max_wirings=1)
    south = facts("t3", "SOUTH_CLIENT", provided=False)
    d = desired(("t3/SOUTH_CLIENT", "t2/WEST_SERVER"), servers=("t1", "t2", "t3", "p1"))
    seen = cell(east, west, south, wires={west.ref: (east.remote,), east.ref: (west.remote,)})
    lost = cell(west, south, wires={west.ref: (east.remote,)}, down=frozenset({"t1"}))
    result = plan(d, remember(lost, seen, d))
    assert [a for a in result.actions if a.op is Op.CLEAR] == []
    assert [a for a in result.actions if a.target == south.ref] == []  # west is taken
    t2n = facts("t2", "NORTH_CLIENT", provided=False)
    crowded = cell(T1N, t2n, P1, wires={T1N.ref: (P1.remote,), t2n.ref: (P1.remote,)})
    gone = remember(cell(T1N, t2n, down=frozenset({"p1"})), crowded, desired())
    kinds = {x.kind for x in plan(desired(), gone).drift if x.ref == P1.ref}
    assert DriftKind.PROVIDER_OVERLOADED not in kinds


def test_a_down_server_is_remembered_as_last_seen_while_it_stays_down() -> None:
    """remember() carries a down server's last-seen capabilities and wires, and only those."""
    t2n = facts("t2", "NORTH_CLIENT", provided=False)
    seen = cell(T1N, t2n, P1, wires={t2n.ref: (P1.remote,)})
    d = desired(("t2/NORTH_CLIENT", "p1/SyncServer"))
    now = cell(T1N, P1, down=frozenset({"t2"}))
    kept = remember(now, seen, d)
    assert kept.remembered == {"t2"}
    assert kept.consumers(P1.ref) == {t2n.ref}
    assert kept.capabilities[T1N.ref] is now.capabilities[T1N.ref]
    assert remember(cell(T1N, t2n, P1), seen, d).remembered == frozenset()  # it is back
    moved = desired(("t2/NORTH_CLIENT", "p1/SyncServer"), servers=("t1", "p1", "p2"))
    assert remember(now, seen, replace(moved, endpoints={**moved.endpoints, "t2": "x"})) == now


def test_overloaded_provider_is_reported() -> None:
    """Two consumers on an exclusive provider right now is ProviderOverloaded (the crash case)."""
    a = cell(T1N, T1S, P1, wires={T1N.ref: (P1.remote,), T1S.ref: (P1.remote,)})
    result = plan(desired(("t1/NORTH_CLIENT", "p1/SyncServer")), a)
    assert any(x.kind is DriftKind.PROVIDER_OVERLOADED and x.ref == P1.ref for x in result.drift)
    assert [(x.op, x.target) for x in result.actions] == [(Op.CLEAR, T1S.ref)]


def test_dangling_wire_is_replaced() -> None:
    """A wire to an endpoint where nothing listed answers is DanglingEndpoint and is rewired."""
    ghost = Remote("opc.tcp://elsewhere:1", "ns=1;i=1", "Ghost")
    result = plan(
        desired(("t1/NORTH_CLIENT", "p1/SyncServer")), cell(T1N, P1, wires={T1N.ref: (ghost,)})
    )
    assert [x.kind for x in result.drift] == [DriftKind.DANGLING_ENDPOINT]
    assert [a.symbol for a in result.actions] == ["~"]


# ------------------------------------------------------------------------- properties

SERVERS = ("s0", "s1", "s2", "s3")


@dataclass(frozen=True)
class Scenario:
    desired: Desired
    actual: Actual


@st.composite
def scenarios(draw: st.DrawFn, servers: int | None = None, *, typos: bool = False) -> Scenario:
    """A random cell and spec on ``SERVERS``, or on 1 to ``servers`` servers ``s0``, ``s1``, ...

    With ``servers``, wires stay mostly between neighbouring servers (a cell of many small
    components, as a plant is); with ``typos``, some names of the spec do not resolve and
    some wires point at a listed server's node that is not there.
    """
    names = (
        SERVERS if servers is None else tuple(f"s{i}" for i in range(draw(st.integers(1, servers))))
    )
    items: list[Facts] = []
    for server in names:
        rewirable = draw(st.booleans())
        for i in range(draw(st.integers(0, 3))):
            items.append(
                facts(
                    server,
                    f"R{i}",
                    provided=False,
                    type_=draw(st.sampled_from([SYNC, SYNC, OTHER])),
                    rewirable=rewirable,
                )
            )
        for i in range(draw(st.integers(0, 2))):
            items.append(
                facts(
                    server,
                    f"P{i}",
                    provided=True,
                    type_=draw(st.sampled_from([SYNC, SYNC, OTHER])),
                    max_wirings=draw(st.sampled_from([None, 1, 1, 2])),
                    rewirable=rewirable,
                )
            )
    required = [f for f in items if not f.provided]
    provided = [f for f in items if f.provided]
    position = {name: i for i, name in enumerate(names)}

    def near(f: Facts, pool: list[Facts]) -> list[Facts]:
        """``pool``, or with ``servers`` mostly those on ``f``'s server and its neighbours."""
        if servers is None or draw(st.integers(0, 9)) == 0:
            return pool
        here = position[f.ref.server]
        return [g for g in pool if abs(position[g.ref.server] - here) <= 1] or pool

    ghost = Remote("opc.tcp://ghost:1", "ns=1;i=9", "Ghost")
    wires: dict[Ref, tuple[Remote, ...]] = {}
    for f in required:
        choices = ["none", "wired", "wired", "ghost", *(["gone"] if typos else [])]
        choice = draw(st.sampled_from(choices))
        if choice == "wired" and provided:
            wires[f.ref] = (draw(st.sampled_from(near(f, provided))).remote,)
        elif choice == "ghost":
            wires[f.ref] = (ghost,)
        elif choice == "gone":  # a listed server, a node it does not have
            server = draw(st.sampled_from(names))
            wires[f.ref] = (Remote(endpoint(server), "ns=2;s=capability/Gone", "Gone"),)
    for f in provided:
        if f.rewire is not None and required:
            pool = near(f, required)
            wires[f.ref] = tuple(
                {draw(st.sampled_from(pool)).remote for _ in range(draw(st.integers(0, 2)))}
            )
    pairs = []
    for f in required:
        if provided and draw(st.booleans()):
            consumer, provider = f.ref, draw(st.sampled_from(near(f, provided))).ref
            if typos and draw(st.integers(0, 9)) == 0:
                if draw(st.booleans()):
                    consumer = Ref(consumer.server, consumer.capability + "X")
                else:
                    provider = Ref(provider.server, provider.capability + "X")
            pairs.append(
                DesiredWire(
                    consumer,
                    provider,
                    suspended=draw(st.sampled_from([False] * 9 + [True])),
                )
            )
    few = 1 if servers is None else 3
    d = Desired(
        endpoints={s: endpoint(s) for s in names},
        wires=tuple(pairs),
        prune=draw(st.booleans()),
        suspended_servers=frozenset(draw(st.sets(st.sampled_from(names), max_size=few))),
    )
    down = frozenset(draw(st.sets(st.sampled_from(names), max_size=few)))
    return Scenario(d, Actual({f.ref: f for f in items}, wires, down))


@st.composite
def moves(draw: st.DrawFn) -> Scenario:
    """Consumers wired one to one to exclusive providers, and a spec that permutes them:
    cycles of moves that only a break before make can untie."""
    n = draw(st.integers(1, 8))
    consumers = [facts(f"t{i % 3}", f"R{i}", provided=False) for i in range(n)]
    providers = [
        facts(f"p{i}", "SyncServer", provided=True, max_wirings=draw(st.sampled_from([1, 1, 2])))
        for i in range(n)
    ]
    now = draw(st.permutations(range(n)))
    wanted = draw(st.permutations(range(n)))
    wires = {
        c.ref: (providers[now[i]].remote,) for i, c in enumerate(consumers) if draw(st.booleans())
    }
    d = Desired(
        endpoints={s: endpoint(s) for s in {f.ref.server for f in consumers + providers}},
        wires=tuple(
            DesiredWire(c.ref, providers[wanted[i]].ref)
            for i, c in enumerate(consumers)
            if draw(st.integers(0, 5))
        ),
    )
    return Scenario(d, Actual({f.ref: f for f in consumers + providers}, wires))


@settings(max_examples=300, deadline=None)
@given(scenarios())
def test_planning_is_deterministic(s: Scenario) -> None:
    """The same desired and actual state always give the same plan."""
    assert plan(s.desired, s.actual) == plan(s.desired, s.actual)


@settings(max_examples=300, deadline=None)
@given(scenarios())
def test_applying_the_plan_converges(s: Scenario) -> None:
    """After applying the plan, planning again calls nothing (idempotence), and a capability
    the plan worked on has drift left only with the reason it cannot be repaired."""
    first = plan(s.desired, s.actual)
    second = plan(s.desired, run(s.desired, s.actual))
    assert second.actions == ()
    touched = {a.target for a in first.actions}
    repairable = {x.ref for x in second.drift if x.kind in REPAIRABLE and x.ref in touched}
    explained = {x.ref for x in second.drift if x.kind is DriftKind.PROVIDER_OVERLOADED}
    assert repairable <= explained


@settings(max_examples=300, deadline=None)
@given(st.one_of(scenarios(), moves()))
def test_no_step_overfills_a_provider(s: Scenario) -> None:
    """No action ever raises a provider's consumers above its capacity (break before make)."""
    a = s.actual
    for action in plan(s.desired, a).actions:
        before = {p: len(a.consumers(p)) for p, f in a.capabilities.items() if f.provided}
        a = apply(a, action)
        for p, n in before.items():
            limit = capacity(s.desired, a, p)
            after = len(a.consumers(p))
            if after > n:
                assert limit is None or after <= limit, f"{action.describe()} overfilled {p}"


@settings(max_examples=300, deadline=None)
@given(scenarios())
def test_untouchable_capabilities_are_never_called(s: Scenario) -> None:
    """No action targets a down or suspended server, or an ungoverned capability without prune."""
    governed = {w.consumer for w in s.desired.wires} | {w.provider for w in s.desired.wires}
    for action in plan(s.desired, s.actual).actions:
        assert action.target.server not in s.actual.down
        assert action.target.server not in s.desired.suspended_servers
        if not s.desired.prune:
            assert action.target in governed
        assert action.target in s.actual.capabilities
        assert action.rewire == s.actual.capabilities[action.target].rewire


# ------------------------------------------------------------------------- NodeId forms

CAPABILITIES_URI = "urn:test:capabilities"
NAMESPACES = ("http://opcfoundation.org/UA/", "urn:test:server", CAPABILITIES_URI)


def by_uri(cap: str) -> str:
    """The NodeId of capability ``cap`` written with its namespace URI."""
    return f"nsu={CAPABILITIES_URI};s=capability/{cap}"


def discovered(
    name: str,
    cap: str,
    *,
    provided: bool,
    wires: tuple[tuple[str, str, str], ...] = (),
    rewirable: bool = True,
    reachable: bool = True,
) -> Server:
    """A discovered server with one capability listing ``wires`` (id, server, node id)."""
    if not reachable:
        return Server(endpoint=endpoint(name), reachable=False, error="down")
    listed = tuple(
        ListedWire(
            remote_capability_id=rid,
            remote_endpoint=endpoint(server),
            remote_node_id=node,
            node_id=f"ns=2;s=capability/{cap}/Wirings/{i}",
            browse_path=f"/Objects/{name}/Capabilities/{cap}/Wirings/{i}",
        )
        for i, (rid, server, node) in enumerate(wires)
    )
    capabilities = [
        Capability(
            id=cap,
            type=SYNC,
            provided=provided,
            max_wirings=1 if provided else None,
            dialect=Dialect.NATIVE,
            node_id=f"ns=2;s=capability/{cap}",
            browse_path=f"/Objects/{name}/Capabilities/{cap}",
            wires=listed,
            lists_wires=rewirable,
        )
    ]
    wiring = None
    if rewirable:
        capabilities.append(
            Capability(
                id="Wiring",
                type=WIRING_TYPE_URI,
                provided=True,
                dialect=Dialect.NATIVE,
                node_id=f"ns=2;s={name}/Wiring",
                browse_path=f"/Objects/{name}/Capabilities/Wiring",
            )
        )
        wiring = WiringEndpoint(capability_id="Wiring", methods=tuple(sorted(NATIVE_REWIRE)))
    actor = Actor(
        node_id=f"ns=1;s={name}",
        browse_path=f"/Objects/{name}",
        display_name=name,
        capabilities=tuple(capabilities),
        wiring=wiring,
    )
    return Server(endpoint=endpoint(name), reachable=True, actors=(actor,), namespaces=NAMESPACES)


def discovered_cell(*servers: Server) -> Cell:
    """A cell of ``servers`` (the planner reads only the servers)."""
    summary = Summary(
        servers=len(servers), reachable=0, actors=0, capabilities=0, wires=0, findings=0
    )
    return Cell(servers=servers, summary=summary)


def test_a_consumer_wired_by_namespace_uri_is_in_place() -> None:
    """A wire naming the provider as ``nsu=<uri>;...`` is the wire the spec wants: no drift."""
    d = desired(("t1/NORTH_CLIENT", "p1/SyncServer"), servers=("t1", "p1"))
    a = actual_from_cell(
        discovered_cell(
            discovered(
                "t1",
                "NORTH_CLIENT",
                provided=False,
                wires=(("SyncServer", "p1", by_uri("SyncServer")),),
            ),
            discovered("p1", "SyncServer", provided=True, rewirable=False),
        ),
        d,
    )
    result = plan(d, a)
    assert result.drift == ()
    assert result.actions == ()
    assert a.consumers(Ref("p1", "SyncServer")) == {Ref("t1", "NORTH_CLIENT")}


def test_a_provider_listing_its_consumer_by_namespace_uri_is_in_place() -> None:
    """A provider's listing in ``nsu=`` form matches its consumer found as ``ns=2``: no calls."""
    d = desired(("t1/NORTH_CLIENT", "p1/SyncServer"), servers=("t1", "p1"))
    a = actual_from_cell(
        discovered_cell(
            discovered(
                "t1",
                "NORTH_CLIENT",
                provided=False,
                wires=(("SyncServer", "p1", "ns=2;s=capability/SyncServer"),),
            ),
            discovered(
                "p1",
                "SyncServer",
                provided=True,
                wires=(("NORTH_CLIENT", "t1", by_uri("NORTH_CLIENT")),),
            ),
        ),
        d,
    )
    result = plan(d, a)
    assert result.drift == ()
    assert result.actions == ()


def test_calls_carry_node_ids_as_the_servers_wrote_them() -> None:
    """SET sends the provider's NodeId as discovered; CLEAR sends the listed text to remove."""
    d = desired(("t1/NORTH_CLIENT", "p1/SyncServer"), servers=("t1", "t2", "p1"))
    a = actual_from_cell(
        discovered_cell(
            discovered("t1", "NORTH_CLIENT", provided=False),
            discovered(
                "t2",
                "SOUTH_CLIENT",
                provided=False,
                wires=(("SyncServer", "p1", by_uri("SyncServer")),),
            ),
            discovered(
                "p1",
                "SyncServer",
                provided=True,
                wires=(("SOUTH_CLIENT", "t2", by_uri("SOUTH_CLIENT")),),
            ),
        ),
        d,
    )
    sent = {(x.op, str(x.target)): x.remote.node_id for x in plan(d, a).actions if x.remote}
    assert sent[(Op.SET, "t1/NORTH_CLIENT")] == "ns=2;s=capability/SyncServer"
    assert sent[(Op.CLEAR, "p1/SyncServer")] == by_uri("SOUTH_CLIENT")
    assert sent[(Op.SET, "p1/SyncServer")] == "ns=2;s=capability/NORTH_CLIENT"


def test_a_remembered_provider_keeps_its_consumer_while_its_namespaces_are_unknown() -> None:
    """A down provider, remembered as last seen, still resolves a consumer's ``ns=2`` wire."""
    d = desired(("t1/NORTH_CLIENT", "p1/SyncServer"), servers=("t1", "p1"))
    t1 = discovered(
        "t1",
        "NORTH_CLIENT",
        provided=False,
        wires=(("SyncServer", "p1", "ns=2;s=capability/SyncServer"),),
    )
    seen = actual_from_cell(
        discovered_cell(t1, discovered("p1", "SyncServer", provided=True, rewirable=False)), d
    )
    now = actual_from_cell(
        discovered_cell(t1, discovered("p1", "SyncServer", provided=True, reachable=False)), d
    )
    kept = remember(now, seen, d)
    assert kept.consumers(Ref("p1", "SyncServer")) == {Ref("t1", "NORTH_CLIENT")}
    assert plan(d, kept).actions == ()


# ------------------------------------------------------------------------- cost per change


def fresh(a: Actual) -> Actual:
    """The same wiring as a new ``Actual`` built from plain dicts (no index, no overlay)."""
    return Actual(dict(a.capabilities), dict(a.wires.items()), a.down, a.remembered)


@settings(max_examples=200, deadline=None)
@given(scenarios(), st.data())
def test_a_changed_copy_answers_as_a_fresh_one(s: Scenario, data: st.DataObject) -> None:
    """After any sequence of ``with_wires`` (indexes built or not), the copy lists, resolves,
    counts consumers and compares equal exactly as an ``Actual`` built afresh; the original
    is unchanged."""
    refs = sorted(s.actual.capabilities) or [Ref("s0", "R0")]
    remotes = [f.remote for f in s.actual.capabilities.values()]
    before = fresh(s.actual)
    a = s.actual
    if data.draw(st.booleans()):
        a.consumers(refs[0])  # build the indexes first: they are then updated, not rebuilt
    for _ in range(data.draw(st.integers(0, 40))):
        ref = data.draw(st.sampled_from(refs))
        listed = tuple(data.draw(st.lists(st.sampled_from(remotes), max_size=2))) if remotes else ()
        a = a.with_wires(ref, listed)
    again = fresh(a)
    assert a == again
    assert list(a.wires) == list(again.wires)
    assert len(a.wires) == len(again.wires)
    for ref in refs:
        assert a.listed(ref) == again.listed(ref)
        assert a.consumers(ref) == again.consumers(ref)
    assert s.actual == before
    for ref in refs:
        assert s.actual.consumers(ref) == before.consumers(ref)


def test_many_changes_are_folded_and_still_answer() -> None:
    """Hundreds of changes to one cell (past the overlay's fold) list and count as expected."""
    consumers = [facts("t1", f"R{i}", provided=False) for i in range(300)]
    providers = [facts("p1", f"P{i}", provided=True, max_wirings=1) for i in range(300)]
    a = cell(*consumers, *providers)
    a.consumers(providers[0].ref)
    for c, p in zip(consumers, providers, strict=True):
        a = a.with_wires(c.ref, (p.remote,))
    assert all(a.consumers(p.ref) == {c.ref} for c, p in zip(consumers, providers, strict=True))
    assert a == fresh(a)
    assert len(a.wires) == 300


@settings(max_examples=300, deadline=None)
@given(st.one_of(scenarios(), moves()))
def test_each_make_is_the_first_pending_one_that_fits(s: Scenario) -> None:
    """The plan's SETs of required capabilities come in ``(target, endpoint, node)`` order
    except where an earlier one has no room yet, and a cycle is cut (a CLEAR "break before
    make") only when no pending SET fits: the rule the planner's indexed loop keeps."""
    actions = plan(s.desired, s.actual).actions
    required = {r for r, f in s.actual.capabilities.items() if not f.provided}

    def makes(action: Action) -> bool:
        return (action.op is Op.SET and action.target in required) or (
            action.reason == "break before make"
        )

    def key(action: Action) -> tuple[str, str, str]:
        assert action.remote is not None
        return (str(action.target), *action.remote.address)

    start = next((i for i, x in enumerate(actions) if makes(x)), len(actions))
    phase = [x for x in actions[start:] if makes(x)]
    a = s.actual
    for x in actions[:start]:
        a = apply(a, x)
    pending = {x.target: x for x in phase if x.op is Op.SET}

    def fits(x: Action) -> bool:
        assert x.remote is not None
        provider = a.resolve(x.remote)
        if provider is None:
            return True
        limit, users = capacity(s.desired, a, provider), a.consumers(provider)
        return limit is None or x.target in users or len(users) < limit

    for x in phase:
        fitting = sorted((p for p in pending.values() if fits(p)), key=key)
        if x.op is Op.CLEAR:
            assert fitting == [], f"cut {x.target} while {fitting[0].describe()} fits"
        else:
            assert fitting, f"{x.describe()} made without room"
            assert fitting[0].target == x.target, f"{x.describe()} out of order"
            del pending[x.target]
        a = apply(a, x)


@settings(max_examples=200, deadline=None)
@given(scenarios(), st.booleans())
def test_applying_all_at_once_is_applying_one_by_one(s: Scenario, indexed: bool) -> None:
    """``apply_all`` (one draft of the wiring) lists, counts and compares as the calls
    applied one after another, whether or not the indexes were built before."""
    if indexed:
        s.actual.consumers(Ref("s0", "P0"))
    actions = plan(s.desired, s.actual).actions
    one_by_one = s.actual
    for action in actions:
        one_by_one = apply(one_by_one, action)
    at_once = apply_all(s.actual, actions)
    assert at_once == one_by_one
    assert list(at_once.wires) == list(one_by_one.wires)
    for ref in s.actual.capabilities:
        assert at_once.consumers(ref) == one_by_one.consumers(ref) == fresh(at_once).consumers(ref)
