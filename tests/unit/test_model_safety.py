"""A spec that does not match the cell never unwires it, and the verdict on a plan is honest."""

from __future__ import annotations

import json
from dataclasses import replace

from hypothesis import given, settings

from tests.unit.test_model_plan import (
    P1,
    P2,
    T1N,
    T1S,
    Scenario,
    cell,
    desired,
    facts,
    scenarios,
)
from wired.model.actual import Actual, Remote
from wired.model.desired import Desired, DesiredWire, Ref
from wired.model.keys import component_index, plan_component, restrict
from wired.model.plan import DriftKind, Op, plan
from wired.model.resolution import frozen, unresolved
from wired.model.verdict import Reason, judge
from wired.render.plan_text import plan_json, plan_text

T2N = facts("t2", "NORTH_CLIENT", provided=False)
T2W = facts("t2", "WEST_CLIENT", provided=False)
P3 = facts("p3", "SyncServer", provided=True, max_wirings=1)
SERVERS = ("t1", "t2", "p1", "p2", "p3")


def with_origins(d: Desired) -> Desired:
    """The same spec, each wire at line 10 + its index of cell.yaml."""
    wires = tuple(replace(w, origin=f"cell.yaml:{10 + i}") for i, w in enumerate(d.wires))
    return replace(d, wires=wires)


def lab() -> tuple[Desired, Actual]:
    """t1 and t2 wired to p1 and p3 as the spec says."""
    d = desired(
        ("t1/NORTH_CLIENT", "p1/SyncServer"), ("t2/NORTH_CLIENT", "p3/SyncServer"), servers=SERVERS
    )
    a = cell(
        T1N,
        T2N,
        P1,
        P3,
        wires={T1N.ref: (P1.remote,), T2N.ref: (P3.remote,), P3.ref: (T2N.remote,)},
    )
    return d, a


def test_typo_in_a_required_id_removes_nothing_and_names_the_place() -> None:
    """`t2/NORTH_CLIENTT` with prune on: t2/NORTH_CLIENT and p3's listing of it stay; the error
    names cell.yaml's line and suggests NORTH_CLIENT; the verdict is UnknownCapability (exit 1)."""
    d = with_origins(
        desired(
            ("t1/NORTH_CLIENT", "p1/SyncServer"),
            ("t2/NORTH_CLIENTT", "p3/SyncServer"),
            servers=SERVERS,
        )
    )
    _, a = lab()
    result = plan(d, a)
    assert result.actions == ()
    [name] = result.unresolved
    assert (name.ref, name.side, name.origin, name.suggestions) == (
        Ref("t2", "NORTH_CLIENTT"),
        "required",
        "cell.yaml:11",
        ("NORTH_CLIENT",),
    )
    assert "cell.yaml:11: required t2/NORTH_CLIENTT" in name.message()
    assert "did you mean NORTH_CLIENT?" in name.message()
    verdict = judge(d, a, result)
    assert verdict.reason is Reason.UNKNOWN_CAPABILITY
    assert verdict.exit_code(detailed=True) == verdict.exit_code(detailed=False) == 1
    text = plan_text(result, title="t", verdict=verdict)
    assert "did you mean NORTH_CLIENT?" in text
    assert "- t2/NORTH_CLIENT" not in text
    assert "matches" not in text


def test_typo_in_a_provided_id_removes_nothing() -> None:
    """`p3/SyncServerr`: neither t2/NORTH_CLIENT's wire nor p3/SyncServer's listing is touched."""
    d = desired(
        ("t1/NORTH_CLIENT", "p1/SyncServer"), ("t2/NORTH_CLIENT", "p3/SyncServerr"), servers=SERVERS
    )
    _, a = lab()
    result = plan(d, a)
    assert result.actions == ()
    assert [u.suggestions for u in result.unresolved] == [("SyncServer",)]
    assert judge(d, a, result).reason is Reason.UNKNOWN_CAPABILITY


def test_the_rest_of_the_cell_is_reconciled_around_an_unresolved_name() -> None:
    """A typo freezes its neighbourhood only: an unrelated missing wire is still made."""
    d = desired(
        ("t1/NORTH_CLIENT", "p1/SyncServer"),
        ("t1/SOUTH_CLIENT", "p2/SyncServer"),
        ("t2/NORTH_CLIENTT", "p3/SyncServer"),
        servers=SERVERS,
    )
    _, base = lab()
    a = cell(T1N, T1S, T2N, P1, P2, P3, wires=dict(base.wires))
    result = plan(d, a)
    assert [(x.op, x.target) for x in result.actions] == [(Op.SET, T1S.ref)]
    held = {x.ref for x in result.drift if x.kind is DriftKind.SPEC_UNRESOLVED}
    assert held == {T2N.ref, P3.ref}
    assert set(frozen(d, a, unresolved(d, a))) == {T2N.ref, P3.ref}


def test_far_ids_are_listed_when_none_is_close() -> None:
    """An Id like nothing on its server lists the server's Ids instead of a suggestion."""
    d = desired(("t2/XYZ", "p3/SyncServer"), servers=SERVERS)
    _, a = lab()
    [name] = plan(d, a).unresolved
    assert name.suggestions == ()
    assert "it has NORTH_CLIENT" in name.message()


def test_wire_to_an_unlisted_endpoint_is_kept_while_a_server_is_silent() -> None:
    """t2's endpoint mistyped (t2 down): t1's EAST_SERVER listing of the real t2 is not
    removed even with prune on; the plan is blocked (ServerUnreachable)."""
    east = facts("t1", "EAST_SERVER", provided=True, max_wirings=1)
    real_t2 = Remote("opc.tcp://t2-real:4840", "ns=2;s=capability/WEST_CLIENT", "WEST_CLIENT")
    d = desired(("t2/WEST_CLIENT", "t1/EAST_SERVER"), servers=SERVERS)
    a = cell(east, wires={east.ref: (real_t2,)}, down=frozenset({"t2"}))
    result = plan(d, a)
    assert result.actions == ()
    [kept] = [x for x in result.drift if x.kind is DriftKind.EXTRA_WIRE]
    assert "not removed while server(s) t2 of the spec do not answer" in kept.message
    verdict = judge(d, a, result)
    assert verdict.reason is Reason.SERVER_UNREACHABLE
    assert verdict.exit_code(detailed=False) == 1


def test_prune_off_leaves_unnamed_wires_and_still_matches() -> None:
    """Without prune, a wire the spec does not name is held, not drift: the verdict is
    Converged (exit 0), and the text says what is left alone."""
    d = desired(("t1/NORTH_CLIENT", "p1/SyncServer"), prune=False)
    a = cell(T1N, T1S, P1, P2, wires={T1N.ref: (P1.remote,), T1S.ref: (P2.remote,)})
    result = plan(d, a)
    assert result.actions == ()
    verdict = judge(d, a, result)
    assert verdict.matches
    assert verdict.exit_code(detailed=True) == 0
    assert [x.kind for x in verdict.held] == [DriftKind.UNGOVERNED_WIRE]
    assert "Left alone as the spec says" in plan_text(result, title="t", verdict=verdict)


def test_spec_over_a_providers_capacity_is_reported_once_naming_every_consumer() -> None:
    """Two consumers for an exclusive provider, one of them wired elsewhere: reported once on
    the provider with both consumers and their lines; never 'matches', never 'not ours'."""
    d = with_origins(
        desired(("t1/NORTH_CLIENT", "p1/SyncServer"), ("t1/SOUTH_CLIENT", "p1/SyncServer"))
    )
    a = cell(T1N, T1S, P1, P2, wires={T1S.ref: (P2.remote,), T1N.ref: (P1.remote,)})
    result = plan(d, a)
    assert result.actions == ()
    [on_provider] = [x for x in result.drift if x.ref == P1.ref]
    assert on_provider.kind is DriftKind.SPEC_EXCEEDS_CAPACITY
    assert "t1/NORTH_CLIENT (cell.yaml:10), t1/SOUTH_CLIENT (cell.yaml:11)" in on_provider.message
    assert "at most 1 consumer(s) (MaxWirings)" in on_provider.message
    assert all("not ours" not in x.message for x in result.drift)
    verdict = judge(d, a, result)
    assert verdict.reason is Reason.SPEC_EXCEEDS_CAPACITY
    assert verdict.exit_code(detailed=True) == 1
    text = plan_text(result, title="t", verdict=verdict)
    assert "matches" not in text
    assert "Drift no call can repair:" in text


def test_consumer_already_on_an_overcommitted_provider_keeps_it() -> None:
    """The consumer that uses the provider now keeps it, whatever the spec's order."""
    d = desired(("t1/NORTH_CLIENT", "p1/SyncServer"), ("t1/SOUTH_CLIENT", "p1/SyncServer"))
    a = cell(T1N, T1S, P1, P2, wires={T1S.ref: (P1.remote,), T1N.ref: (P2.remote,)})
    result = plan(d, a)
    assert result.actions == ()
    [waits] = [x for x in result.drift if x.ref == T1N.ref]
    assert "t1/SOUTH_CLIENT keep(s) it" in waits.message


def test_verdict_of_each_unrepairable_kind_is_exit_1() -> None:
    """Type mismatch, wrong direction, missing capability, no Wiring endpoint, silent server:
    each makes plan exit 1 with and without --detailed-exitcode."""
    other = facts("p2", "SyncServer", provided=True, type_="urn:test:other")
    fixed = facts("t1", "NORTH_CLIENT", provided=False, rewirable=False)
    cases = [
        (desired(("t1/NORTH_CLIENT", "p2/SyncServer")), cell(T1N, other)),
        (desired(("t1/NORTH_CLIENT", "t1/SOUTH_CLIENT")), cell(T1N, T1S)),
        (desired(("t1/NORTH_CLIENT", "p1/Gone")), cell(T1N, P1)),
        (desired(("t1/NORTH_CLIENT", "p1/SyncServer")), cell(fixed, P1)),
        (desired(("t1/NORTH_CLIENT", "p1/SyncServer")), cell(T1N, down=frozenset({"p1"}))),
    ]
    for d, a in cases:
        result = plan(d, a)
        verdict = judge(d, a, result)
        assert verdict.blocked, result
        assert verdict.exit_code(detailed=True) == verdict.exit_code(detailed=False) == 1


def test_repairable_drift_is_exit_2_and_converged_is_exit_0() -> None:
    """A missing wire: exit 2 with --detailed-exitcode (0 without); once wired, 0 and the
    text says the cell matches."""
    d = desired(("t1/NORTH_CLIENT", "p1/SyncServer"))
    a = cell(T1N, P1)
    result = plan(d, a)
    verdict = judge(d, a, result)
    assert (verdict.reason, len(verdict.repaired)) == (Reason.CHANGES, 1)
    assert (verdict.exit_code(detailed=True), verdict.exit_code(detailed=False)) == (2, 0)
    done = cell(T1N, P1, wires={T1N.ref: (P1.remote,)})
    again = plan(d, done)
    assert judge(d, done, again).exit_code(detailed=True) == 0
    assert plan_text(again, title="t", verdict=judge(d, done, again)).endswith(
        "No changes. The cell matches the spec."
    )


def test_suspended_server_does_not_block() -> None:
    """A server the spec suspends may be silent: the verdict is not blocked by it."""
    d = desired(("t1/NORTH_CLIENT", "p1/SyncServer"), suspended_servers=frozenset({"p1"}))
    a = cell(T1N, down=frozenset({"p1"}))
    verdict = judge(d, a, plan(d, a))
    assert not verdict.blocked
    assert verdict.exit_code(detailed=True) == 0


def test_json_carries_the_classification_and_the_reason() -> None:
    """--json: each drift's repair (call/none/held) and fix, unresolved names, the result."""
    d = desired(("t1/NORTH_CLIENT", "p1/SyncServer"), ("t1/SOUTH_CLIENT", "p1/Nope"))
    a = cell(T1N, T1S, P1)
    result = plan(d, a)
    verdict = judge(d, a, result)
    document = json.loads(plan_json(result, name="x", generation=1, verdict=verdict, exit_code=1))
    repairs = {(x["capability"], x["kind"]): x["repair"] for x in document["drift"]}
    assert repairs[("t1/NORTH_CLIENT", "MissingWire")] == "call"
    assert repairs[("t1/SOUTH_CLIENT", "CapabilityMissing")] == "none"
    assert document["unresolved"][0]["capability"] == "p1/Nope"
    assert document["result"] == {
        "reason": "UnknownCapability",
        "matches": False,
        "message": verdict.summary(),
        "exitCode": 1,
    }


@settings(max_examples=300, deadline=None)
@given(scenarios())
def test_frozen_capabilities_are_never_called(s: Scenario) -> None:
    """With a name of the spec that does not resolve, no action targets or points at a
    capability it freezes."""
    wires = (*s.desired.wires, DesiredWire(Ref("s0", "TYPO"), Ref("s1", "P0")))
    d = replace(s.desired, wires=wires)
    names = unresolved(d, s.actual)
    held = frozen(d, s.actual, names)
    for action in plan(d, s.actual).actions:
        assert action.target not in held
        if action.remote is not None and action.op is Op.SET:
            assert s.actual.resolve(action.remote) not in held


@settings(max_examples=300, deadline=None)
@given(scenarios())
def test_a_matching_verdict_means_nothing_to_do(s: Scenario) -> None:
    """Whenever the verdict says the cell matches, the plan has no call and no drift
    other than what the spec holds."""
    result = plan(s.desired, s.actual)
    verdict = judge(s.desired, s.actual, result)
    if verdict.matches:
        assert result.actions == ()
        assert not verdict.repaired
        assert not verdict.unrepairable


def test_a_typo_planned_in_its_component_removes_nothing_and_is_judged_the_same() -> None:
    """Planned alone, the typo's component still removes nothing (prune on) and its verdict,
    with the cell's context, is UnknownCapability as for the whole cell; the other
    component converges on its own."""
    d = desired(
        ("t1/NORTH_CLIENT", "p1/SyncServer"), ("t2/NORTH_CLIENTT", "p3/SyncServer"), servers=SERVERS
    )
    _, a = lab()
    index = component_index(d, a)
    typo = index.of(T2N.ref)
    assert Ref("t2", "NORTH_CLIENTT") in typo
    context = index.context.only(typo)
    part = plan_component(d, a, typo, context=index.context)
    assert part.actions == ()
    assert judge(*restrict(d, a, typo), part, context=context).reason is Reason.UNKNOWN_CAPABILITY
    other = index.of(T1N.ref)
    rest = plan_component(d, a, other, context=index.context)
    verdict = judge(*restrict(d, a, other), rest, context=index.context.only(other))
    assert verdict.matches


@settings(max_examples=200, deadline=None)
@given(scenarios(50, typos=True))
def test_the_verdicts_of_the_components_sort_drift_as_the_whole_verdict(s: Scenario) -> None:
    """Each component judged alone (with the cell's context) calls the same drift repaired,
    unrepairable or held as the verdict on the whole cell."""
    whole = judge(s.desired, s.actual, plan(s.desired, s.actual))
    index = component_index(s.desired, s.actual)
    repaired, unrepairable, held = [], [], []
    for refs in index.all():
        context = index.context.only(refs)
        part = plan_component(s.desired, s.actual, refs, context=index.context)
        verdict = judge(*restrict(s.desired, s.actual, refs), part, context=context)
        repaired += verdict.repaired
        unrepairable += verdict.unrepairable
        held += verdict.held
    assert sorted(repaired) == sorted(whole.repaired)
    assert sorted(unrepairable) == sorted(whole.unrepairable)
    assert sorted(held) == sorted(whole.held)
