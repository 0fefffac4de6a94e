"""The whole-cell view made from parts: folded from its components' plans and verdicts, and
kept from one view to the next, it is what planning and judging the whole cell give."""

from __future__ import annotations

from hypothesis import example, given, settings
from hypothesis import strategies as st

from tests.unit.test_controller_cache import DESIRED, SERVERS, endpoint, server
from tests.unit.test_model_plan import Scenario, moves, scenarios
from wired.controller.cache import CellCache
from wired.controller.publisher import ViewParts
from wired.model.actual import Actual
from wired.model.cell import Server
from wired.model.desired import Desired, DesiredWire, Ref
from wired.model.keys import component_index
from wired.model.plan import Action, DriftKind, Op, Plan, plan
from wired.model.verdict import Verdict, fold, judge, judge_part, split


def from_scratch(desired: Desired, actual: Actual) -> tuple[Plan, Verdict]:
    """The plan and verdict of the whole cell, as the view made them before parts."""
    the_plan = plan(desired, actual)
    return the_plan, judge(desired, actual, the_plan)


def folded_parts(s: Scenario) -> tuple[Plan, Verdict]:
    """Every component planned and judged alone, folded."""
    index = component_index(s.desired, s.actual)
    parts = [judge_part(s.desired, s.actual, refs, context=index.context) for refs in index.all()]
    return fold(
        s.desired,
        s.actual,
        [p for p in parts if not p.empty],
        context=index.context,
        whole_actions=lambda: plan(s.desired, s.actual).actions,
    )


@settings(max_examples=300, deadline=None)
@given(st.one_of(scenarios(), moves(), scenarios(30, typos=True)))
def test_the_components_parts_fold_into_the_whole_plan_and_verdict(s: Scenario) -> None:
    """Each component planned and judged alone, folded, gives the whole cell's plan (its
    drift, its calls in their order, its unresolved names) and its verdict."""
    assert folded_parts(s) == from_scratch(s.desired, s.actual)


@settings(max_examples=200, deadline=None)
@given(st.one_of(scenarios(), moves(), scenarios(30, typos=True)))
def test_the_whole_plan_cut_into_parts_folds_back_into_itself(s: Scenario) -> None:
    """The whole plan and verdict cut along the components and folded again are the same."""
    the_plan, verdict = from_scratch(s.desired, s.actual)
    index = component_index(s.desired, s.actual)
    parts = split(the_plan, verdict, index.of)
    got = fold(
        s.desired,
        s.actual,
        parts.values(),
        context=index.context,
        whole_actions=lambda: the_plan.actions,
    )
    assert got == (the_plan, verdict)


def test_a_cut_beside_another_components_make_leaves_the_order_to_the_whole_plan() -> None:
    """Two plotters swapped under one turntable (a cycle that a clear must cut) while
    another turntable is wired anew: the parts cannot tell the calls' order, and the whole
    plan's order is taken."""
    cache = CellCache()
    cache.set_desired(SWAPPED)
    for name in SERVERS:
        cache.update(name, server(name, 0, {}))
    cache.update("t1", server("t1", 0, {"NORTH": ("p1", 0), "SOUTH": ("p2", 0)}))
    cache.refresh()
    asked: list[int] = []
    index = cache.index
    parts = [judge_part(SWAPPED, cache.actual, refs, context=index.context) for refs in index.all()]

    def whole() -> tuple[Action, ...]:
        asked.append(1)
        return plan(SWAPPED, cache.actual).actions

    got = fold(
        SWAPPED,
        cache.actual,
        [p for p in parts if not p.empty],
        context=index.context,
        whole_actions=whole,
    )
    assert asked == [1]
    assert any(a.reason == "break before make" for a in got[0].actions)
    assert got == from_scratch(SWAPPED, cache.actual)


SWAPPED = Desired(
    endpoints={n: endpoint(n) for n in SERVERS},
    wires=(
        DesiredWire(Ref("t1", "NORTH"), Ref("p2", "Sync")),
        DesiredWire(Ref("t1", "SOUTH"), Ref("p1", "Sync")),
        DesiredWire(Ref("t2", "NORTH"), Ref("p3", "Sync")),
    ),
    prune=True,
)
APART = Desired(
    endpoints=SWAPPED.endpoints,
    wires=(
        DesiredWire(Ref("t1", "NORTH"), Ref("p1", "Sync")),
        DesiredWire(Ref("t2", "NORTH"), Ref("p3", "Sync")),
    ),
    prune=True,
)
SPECS = (
    DESIRED,
    SWAPPED,
    APART,
    Desired(endpoints=SWAPPED.endpoints, wires=SWAPPED.wires, prune=False),
    Desired(
        endpoints=SWAPPED.endpoints,
        wires=(
            DesiredWire(Ref("t1", "NORTH"), Ref("p1", "Sync")),
            DesiredWire(Ref("t2", "NORTH"), Ref("p1", "Sync")),  # more than p1 serves
            DesiredWire(Ref("t2", "SOUTH"), Ref("p3", "Sync")),
        ),
        prune=True,
        max_consumers={Ref("p3", "Sync"): 0},
    ),
    Desired(endpoints=SWAPPED.endpoints, wires=SWAPPED.wires, prune=True, suspended_servers={"t2"}),
)

providers = st.sampled_from(("p1", "p2", "p3", "ghost"))
a_wire = st.one_of(st.none(), st.tuples(providers, st.integers(0, 1)))
scans = st.tuples(
    st.just("scan"), st.sampled_from(SERVERS), st.integers(0, 1), a_wire, a_wire, st.booleans()
)
downs = st.tuples(st.just("down"), st.sampled_from(SERVERS))
assumes = st.tuples(
    st.just("assume"),
    st.sampled_from(("t1", "t2")),
    st.sampled_from(("NORTH", "SOUTH")),
    st.one_of(st.none(), providers),
)
maybes = st.tuples(
    st.just("maybe"),
    st.sampled_from(("t1", "t2")),
    st.sampled_from(("NORTH", "SOUTH")),
    st.sampled_from(("p1", "p2", "p3")),
)
specs = st.tuples(st.just("spec"), st.integers(0, len(SPECS) - 1))
refreshes = st.just(("refresh",))
views = st.just(("view",))
histories = st.lists(
    st.one_of(scans, downs, assumes, maybes, specs, refreshes, views, views),
    min_size=1,
    max_size=40,
)

WIRED_T1 = ("scan", "t1", 0, ("p1", 0), None, False)
DOWN_WHILE_A_CALL_IS_IN_FLIGHT = [
    WIRED_T1,
    ("refresh",),
    ("view",),
    ("down", "t1"),  # its session is lost while a call of ours on it is under way
    ("assume", "t1", "SOUTH", "p2"),  # the call's Good answer lands after
    ("maybe", "t1", "NORTH", "p3"),  # another got no answer
    ("view",),
    ("refresh",),
    ("view",),
]
DOWN_AND_UP_WITHIN_ONE_DEBOUNCE = [
    ("view",),
    ("down", "p1"),
    ("refresh",),  # keyed in between: the snapshot has p1 down
    ("scan", "p1", 0, None, None, False),
    ("view",),
    ("down", "t2"),
    ("scan", "t2", 1, ("p3", 1), None, False),
    ("view",),
    ("refresh",),
    ("view",),
]
SCAN_FAILS_AFTER_A_CALL = [
    ("refresh",),
    ("view",),
    ("assume", "t1", "NORTH", "p1"),
    ("view",),
    ("down", "t1"),  # the scan the call asked for fails
    ("view",),
    ("refresh",),
    ("view",),
    ("scan", "t1", 0, ("p1", 0), None, False),
    ("refresh",),
    ("view",),
]


def assume_maybe(cache: CellCache, name: str, side: str, target: str) -> None:
    """A SetWiring of ours on ``name/side`` to ``target``'s provider got no answer."""
    ref, provider = Ref(name, side), Ref(target, "Sync")
    actual = cache.actual
    if ref not in actual.capabilities or provider not in actual.capabilities:
        return
    facts = actual.capabilities[ref]
    assert facts.rewire is not None
    remote = actual.capabilities[provider].remote
    cache.assume_maybe(Action(Op.SET, ref, remote, facts.rewire, "~", DriftKind.MISSING_WIRE, "t"))


def assume(cache: CellCache, name: str, side: str, target: str | None) -> None:
    """A call of ours on ``name/side`` succeeded (wired to ``target``'s provider, or cleared)."""
    ref = Ref(name, side)
    actual = cache.actual
    if ref not in actual.capabilities or name in actual.down:
        return
    provider = Ref(target, "Sync") if target is not None else None
    remote = actual.capabilities[provider].remote if provider in actual.capabilities else None
    facts = actual.capabilities[ref]
    assert facts.rewire is not None
    op = Op.CLEAR if remote is None else Op.SET
    cache.assume(Action(op, ref, remote, facts.rewire, "~", DriftKind.MISSING_WIRE, "test"))


@settings(max_examples=300, deadline=None)
@given(histories)
@example(DOWN_WHILE_A_CALL_IS_IN_FLIGHT)
@example(DOWN_AND_UP_WITHIN_ONE_DEBOUNCE)
@example(SCAN_FAILS_AFTER_A_CALL)
def test_a_view_from_kept_parts_is_the_view_from_scratch(history: list[tuple[object, ...]]) -> None:
    """After any history of scans, servers going down, calls assumed or unanswered, spec
    changes and refreshes, each view made from the parts kept since the last one is the plan and the
    verdict of planning and judging the whole cell afresh; and views are made from parts."""
    cache = CellCache()
    cache.set_desired(DESIRED)
    for name in SERVERS:
        cache.update(name, server(name, 0, {}))
    parts = ViewParts()

    def view() -> None:
        desired = cache.desired
        assert desired is not None
        actual, index = cache.actual, cache.index
        got = parts.view(
            desired, actual, index, whole=cache.refreshes["whole"], settled=not cache.stale
        )
        assert got == from_scratch(desired, actual)

    view()
    for step in history:
        match step:
            case ("scan", str(name), int(array), north, south, bool(bare)):
                wires = {"NORTH": north, "SOUTH": south}
                cache.update(name, server(name, array, wires, bare=bare))  # type: ignore[arg-type]
            case ("down", str(name)):
                cache.update(name, Server(endpoint=endpoint(name), reachable=False, error="x"))
            case ("assume", str(name), str(side), target):
                assume(cache, name, side, target)  # type: ignore[arg-type]
            case ("maybe", str(name), str(side), str(target)):
                assume_maybe(cache, name, side, target)
            case ("spec", int(which)):
                cache.set_desired(SPECS[which])
            case ("refresh",):
                cache.refresh()
            case ("view",):
                view()
    for name in SERVERS:  # a resync: every server scanned again (assumed calls end)
        cache.update(name, server(name, 0, {"NORTH": ("p1", 0)}))
    cache.refresh()
    view()
    view()  # nothing changed: folded from the parts kept, none made again
    assert parts.made["parts"] >= 1
    assert parts.remade == 0


def test_one_scan_plans_again_only_the_components_of_that_server() -> None:
    """After a turntable's wire is removed, the next view plans only that turntable's
    components again, and says the drift as the whole plan does."""
    cache = CellCache()
    cache.set_desired(SWAPPED)
    for name in SERVERS:
        cache.update(name, server(name, 0, {}))
    cache.update("t1", server("t1", 0, {"NORTH": ("p2", 0), "SOUTH": ("p1", 0)}))
    cache.update("t2", server("t2", 0, {"NORTH": ("p3", 0)}))
    cache.refresh()
    parts = ViewParts()

    def view() -> tuple[Plan, Verdict]:
        assert cache.desired is not None
        return parts.view(
            cache.desired,
            cache.actual,
            cache.index,
            whole=cache.refreshes["whole"],
            settled=not cache.stale,
        )

    first, _ = view()
    assert first.drift == ()
    cache.update("t2", server("t2", 0, {}))
    cache.refresh()
    second, verdict = view()
    assert parts.made == {"whole": 1, "parts": 1}
    assert parts.remade == 2  # t2's NORTH (with p3) and SOUTH, not t1's
    assert [(d.ref, d.kind) for d in second.drift] == [(Ref("t2", "NORTH"), DriftKind.MISSING_WIRE)]
    assert (second, verdict) == from_scratch(SWAPPED, cache.actual)


def test_a_component_that_splits_is_planned_again_where_nothing_of_it_changed() -> None:
    """t2/NORTH sits on p1, which t1/NORTH waits for; when t2 is scanned unwired, the
    component parts in two, and t1/NORTH's half (none of whose capabilities changed) is
    planned again: its wire to p1 is now made at once."""
    cache = CellCache()
    cache.set_desired(APART)
    for name in SERVERS:
        cache.update(name, server(name, 0, {}))
    cache.update("t2", server("t2", 0, {"NORTH": ("p1", 0)}))
    cache.refresh()
    parts = ViewParts()

    def view() -> tuple[Plan, Verdict]:
        assert cache.desired is not None
        return parts.view(
            cache.desired,
            cache.actual,
            cache.index,
            whole=cache.refreshes["whole"],
            settled=not cache.stale,
        )

    view()
    cache.update("t2", server("t2", 0, {}))
    cache.refresh()
    assert Ref("t1", "NORTH") not in cache.index.of(Ref("t2", "NORTH"))
    got = view()
    assert parts.made["parts"] == 1
    assert got == from_scratch(APART, cache.actual)
    assert [a.target for a in got[0].actions] == [Ref("t1", "NORTH"), Ref("t2", "NORTH")]
