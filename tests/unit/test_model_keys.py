"""Keys of reconcile work: components, their restricted views, and their plans (hypothesis)."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from tests.unit.test_model_plan import (
    P1,
    P2,
    T1N,
    T1S,
    Scenario,
    cell,
    desired,
    facts,
    moves,
    scenarios,
)
from wired.model.actual import Actual, Remote
from wired.model.desired import Ref
from wired.model.keys import (
    PlanContext,
    component_index,
    plan_component,
    plan_context,
    restrict,
)
from wired.model.plan import Action, Plan, apply, capacity, plan

T2N = facts("t2", "NORTH_CLIENT", provided=False)
EAST = facts("t1", "EAST_CLIENT", provided=False)
WEST = facts("t2", "WEST_SERVER", provided=True, max_wirings=1)


def component_plans(s: Scenario) -> list[Plan]:
    """The plan of each component of ``s``, planned alone."""
    index = component_index(s.desired, s.actual)
    return [
        plan_component(s.desired, s.actual, refs, context=index.context) for refs in index.all()
    ]


def assert_union_is_the_whole_plan(s: Scenario) -> None:
    """The components' plans together are the whole cell's plan, each in its order."""
    whole = plan(s.desired, s.actual)
    parts = component_plans(s)
    actions = [a for p in parts for a in p.actions]
    assert sorted(map(repr, actions)) == sorted(map(repr, whole.actions))
    assert sorted(d for p in parts for d in p.drift) == list(whole.drift)
    assert sorted(u for p in parts for u in p.unresolved) == sorted(whole.unresolved)
    position = {a: i for i, a in enumerate(whole.actions)}
    for part in parts:
        at = [position[a] for a in part.actions]
        assert at == sorted(at), "a component's calls are out of the whole plan's order"


def assert_never_overfilled(s: Scenario, steps: list[Action]) -> None:
    """No step raises a provider's consumers above its capacity."""
    a = s.actual
    for action in steps:
        ends = [*a.listed(action.target)]
        after = apply(a, action)
        ends += after.listed(action.target)
        for provider in {p for p in map(a.resolve, ends) if p is not None}:
            before, now = len(a.consumers(provider)), len(after.consumers(provider))
            limit = capacity(s.desired, after, provider)
            if now > before:
                assert limit is None or now <= limit, f"{action.describe()} overfilled {provider}"
        a = after


# ------------------------------------------------------------------------- examples


def test_a_consumer_and_its_provider_are_one_component_apart_from_the_rest() -> None:
    """Two consumers wired to two providers by the spec make two components."""
    d = desired(("t1/NORTH_CLIENT", "p1/SyncServer"), ("t1/SOUTH_CLIENT", "p2/SyncServer"))
    index = component_index(d, cell(T1N, T1S, P1, P2))
    assert index.of(T1N.ref) == {T1N.ref, P1.ref}
    assert index.of(P2.ref) == {T1S.ref, P2.ref}
    assert index.all() == [frozenset({P1.ref, T1N.ref}), frozenset({P2.ref, T1S.ref})]


def test_listed_wires_join_both_ways() -> None:
    """A consumer listing a provider, and a provider listing a consumer, join the two."""
    a = cell(T1N, T1S, P1, P2, EAST, WEST, wires={T1N.ref: (P2.remote,), WEST.ref: (T1S.remote,)})
    index = component_index(desired(("t1/NORTH_CLIENT", "p1/SyncServer")), a)
    assert index.of(P1.ref) == {T1N.ref, P1.ref, P2.ref}
    assert index.of(WEST.ref) == {WEST.ref, T1S.ref}
    assert index.of(EAST.ref) == {EAST.ref}


def test_a_wire_that_does_not_resolve_joins_nothing() -> None:
    """A wire to an endpoint where no capability is found leaves its capability alone."""
    ghost = Remote("opc.tcp://elsewhere:1", "ns=1;i=1", "Ghost")
    index = component_index(desired(), cell(T1N, P1, wires={T1N.ref: (ghost,)}))
    assert index.of(T1N.ref) == {T1N.ref}


def test_a_ref_the_cell_does_not_know_is_its_own_component() -> None:
    """``of`` a capability neither the spec nor the cell names is that capability alone."""
    index = component_index(desired(), cell(T1N))
    stranger = Ref("nowhere", "Nothing")
    assert index.of(stranger) == {stranger}
    assert index.all() == [frozenset({T1N.ref})]


def test_an_unresolved_name_joins_the_ungoverned_capabilities_of_its_server() -> None:
    """A typo's server's unnamed capabilities (one of them is meant) are in its component,
    and with prune on they stay wired: planned apart they would be pruned."""
    d = desired(("t1/NORTH_CLIENTT", "p1/SyncServer"), ("t2/NORTH_CLIENT", "p2/SyncServer"))
    a = cell(T1N, T1S, T2N, P1, P2, wires={T1N.ref: (P1.remote,), T1S.ref: (P2.remote,)})
    index = component_index(d, a)
    typo = Ref("t1", "NORTH_CLIENTT")
    assert index.of(typo) == {typo, T1N.ref, T1S.ref, P1.ref, P2.ref, T2N.ref}
    [name] = index.context.unresolved
    assert name.ref == typo
    part = plan_component(d, a, index.of(T1N.ref), context=index.context)
    assert [x for x in part.actions if x.target in {T1N.ref, T1S.ref}] == []
    assert part.unresolved == (name,)


def test_restrict_keeps_the_spec_settings_and_only_the_components_wires() -> None:
    """The restricted spec keeps endpoints, prune, suspension and capacities; the wiring
    keeps down servers and resolves addresses as the whole cell does."""
    d = desired(
        ("t1/NORTH_CLIENT", "p1/SyncServer"),
        ("t1/SOUTH_CLIENT", "p2/SyncServer"),
        prune=False,
        suspended_servers=frozenset({"t2"}),
        max_consumers={P1.ref: 2},
    )
    a = cell(T1N, T1S, P1, P2, wires={T1N.ref: (P1.remote,)}, down=frozenset({"p3"}))
    part_d, part_a = restrict(d, a, frozenset({T1N.ref, P1.ref}))
    assert [(w.consumer, w.provider) for w in part_d.wires] == [(T1N.ref, P1.ref)]
    assert (part_d.endpoints, part_d.prune, part_d.suspended_servers, part_d.max_consumers) == (
        d.endpoints,
        False,
        frozenset({"t2"}),
        {P1.ref: 2},
    )
    assert part_d.server_of("opc.tcp://t1:4840") == "t1"
    assert set(part_a.capabilities) == {T1N.ref, P1.ref}
    assert part_a.down == {"p3"}
    assert part_a.consumers(P1.ref) == {T1N.ref}
    assert part_a.resolve(P2.remote) == P2.ref  # addresses resolve as in the whole cell


def test_plan_with_the_cells_own_context_is_plan_without_one() -> None:
    """``plan(d, a, context=plan_context(d, a))`` is ``plan(d, a)``."""
    d = desired(("t1/NORTH_CLIENTT", "p1/SyncServer"), ("t1/SOUTH_CLIENT", "p2/SyncServer"))
    a = cell(T1N, T1S, P1, wires={T1N.ref: (P1.remote,)}, down=frozenset({"p2"}))
    context = plan_context(d, a)
    assert context.uncertain == (
        "server(s) p2 of the spec do not answer and names of the spec do not resolve"
    )
    assert plan(d, a, context=context) == plan(d, a)


def test_the_context_decides_whether_an_unlisted_endpoint_is_cleared() -> None:
    """A component whose own servers all answer still keeps a wire to an unlisted endpoint
    when the context says some other server of the spec is down."""
    stranger = Remote("opc.tcp://stranger:4840", "ns=2;s=capability/X", "X")
    d = desired(("t1/NORTH_CLIENT", "p1/SyncServer"))
    a = cell(T1N, T1S, P1, wires={T1N.ref: (P1.remote,), T1S.ref: (stranger,)})
    refs = frozenset({T1S.ref})
    assert [x.target for x in plan_component(d, a, refs, context=PlanContext()).actions] == [
        T1S.ref
    ]
    uncertain = PlanContext(uncertain="server(s) p2 of the spec do not answer")
    assert plan_component(d, a, refs, context=uncertain).actions == ()


# ------------------------------------------------------------------------- properties


@settings(max_examples=300, deadline=None)
@given(st.one_of(scenarios(), moves()))
def test_the_components_plans_are_the_whole_plan(s: Scenario) -> None:
    """On small cells the union of the components' plans is the whole-cell plan: the same
    calls, the same drift, each component's calls in the whole plan's order."""
    assert_union_is_the_whole_plan(s)


@settings(max_examples=150, deadline=None)
@given(scenarios(50, typos=True))
def test_the_components_plans_are_the_whole_plan_on_cells_of_up_to_50_servers(
    s: Scenario,
) -> None:
    """On cells of up to 50 servers, with typos and dangling wires, the components' plans
    together are the whole-cell plan, each component's calls in the whole plan's order."""
    assert_union_is_the_whole_plan(s)


@settings(max_examples=150, deadline=None)
@given(scenarios(50, typos=True), st.data())
def test_interleaved_component_plans_never_overfill_a_provider(
    s: Scenario, data: st.DataObject
) -> None:
    """The components' plans run in any interleaving (each in its order): no step gives a
    provider more consumers than it serves (break before make holds across components)."""
    parts = [list(p.actions) for p in component_plans(s) if p.actions]
    turns = data.draw(st.permutations([i for i, actions in enumerate(parts) for _ in actions]))
    steps = [parts[i].pop(0) for i in turns]
    assert_never_overfilled(s, steps)


@settings(max_examples=100, deadline=None)
@given(scenarios(50, typos=True))
def test_components_partition_the_cell(s: Scenario) -> None:
    """Every capability and every name of the spec is in exactly one component, and each
    ref's component is the one ``of`` gives for every member."""
    index = component_index(s.desired, s.actual)
    components = index.all()
    members = [ref for c in components for ref in c]
    assert len(members) == len(set(members))
    named = {w.consumer for w in s.desired.wires} | {w.provider for w in s.desired.wires}
    assert set(s.actual.capabilities) | named <= set(members)
    for component in components:
        for ref in component:
            assert index.of(ref) == component


def test_an_actual_with_no_capabilities_has_no_components() -> None:
    """An empty cell and spec have no components and plan nothing, alone or in parts."""
    index = component_index(desired(), Actual())
    assert index.all() == []
    assert plan(desired(), Actual()).actions == ()
