"""Compatible providers: an example of each rule, and the index against the rules (hypothesis)."""

from __future__ import annotations

from dataclasses import dataclass

from hypothesis import given, settings
from hypothesis import strategies as st

from wired.model.actual import Actual, Facts, Remote
from wired.model.compatible import Candidate, candidate_index, candidates
from wired.model.desired import Desired, Ref
from wired.model.plan import capacity

SYNC = "urn:test:sync"
LEGACY = "urn:test:sync-legacy"
OTHER = "urn:test:other"


def endpoint(server: str) -> str:
    return f"opc.tcp://{server}:4840"


def facts(
    server: str,
    cap: str,
    *,
    provided: bool,
    type_: str = SYNC,
    max_wirings: int | None = None,
    actor: str = "",
) -> Facts:
    return Facts(
        ref=Ref(server, cap),
        endpoint=endpoint(server),
        node_id=f"ns=2;s=capability/{cap}",
        type=type_,
        provided=provided,
        max_wirings=max_wirings,
        actor=actor or f"ns=2;s={server}",
    )


def cell(
    *items: Facts,
    wires: dict[Ref, tuple[Remote, ...]] | None = None,
    down: frozenset[str] = frozenset(),
) -> Actual:
    return Actual({f.ref: f for f in items}, dict(wires or {}), down)


def spec(*servers: str, **kw: object) -> Desired:
    return Desired(endpoints={s: endpoint(s) for s in servers}, **kw)  # type: ignore[arg-type]


T1N = facts("t1", "NORTH_CLIENT", provided=False)
T1S = facts("t1", "SOUTH_CLIENT", provided=False)
P1 = facts("p1", "SyncServer", provided=True, max_wirings=1)
P2 = facts("p2", "SyncServer", provided=True, max_wirings=1)
D = spec("t1", "t2", "p1", "p2")


def refs(found: tuple[Candidate, ...]) -> list[str]:
    return [str(c.provider) for c in found]


# ------------------------------------------------------------------------- examples


def test_providers_of_the_same_type_are_candidates_and_required_ones_are_not() -> None:
    """Every provided capability of the consumer's type is offered; required ones never."""
    found = candidates(D, cell(T1N, T1S, P1, P2), T1N.ref)
    assert found == (
        Candidate(P1.ref, SYNC, 1, True),
        Candidate(P2.ref, SYNC, 1, True),
    )


def test_other_types_are_left_out_unless_declared_compatible() -> None:
    """A provider of another type is offered only when the spec declares the types compatible."""
    legacy = facts("p2", "LegacyServer", provided=True, type_=LEGACY)
    other = facts("p2", "OtherServer", provided=True, type_=OTHER)
    a = cell(T1N, P1, legacy, other)
    assert refs(candidates(D, a, T1N.ref)) == ["p1/SyncServer"]
    declared = spec("t1", "p1", "p2", compatible={LEGACY: frozenset({SYNC})})
    found = candidates(declared, a, T1N.ref)
    assert refs(found) == ["p1/SyncServer", "p2/LegacyServer"]
    assert [c.exact for c in found] == [True, False]


def test_exact_type_comes_before_more_room() -> None:
    """An exact-type provider with little room ranks above a compatible one with unlimited room."""
    legacy = facts("p2", "LegacyServer", provided=True, type_=LEGACY)
    declared = spec("t1", "p1", "p2", compatible={SYNC: frozenset({LEGACY})})
    assert refs(candidates(declared, cell(T1N, P1, legacy), T1N.ref)) == [
        "p1/SyncServer",
        "p2/LegacyServer",
    ]


def test_more_room_first_unlimited_counts_as_most_then_by_reference() -> None:
    """Among exact types: unlimited first, then the most consumers left, ties by reference."""
    unlimited = facts("p9", "SyncServer", provided=True)
    roomy = facts("p3", "SyncServer", provided=True, max_wirings=3)
    a = cell(T1N, P2, P1, roomy, unlimited)
    found = candidates(spec("t1", "p1", "p2", "p3", "p9"), a, T1N.ref)
    assert [(str(c.provider), c.free) for c in found] == [
        ("p9/SyncServer", None),
        ("p3/SyncServer", 3),
        ("p1/SyncServer", 1),
        ("p2/SyncServer", 1),
    ]


def test_the_consumers_own_actor_is_excluded_but_other_actors_of_its_server_are_not() -> None:
    """A turntable never hands over to itself; another actor on the same server may serve it."""
    own = facts("t1", "NORTH_SERVER", provided=True, actor="ns=2;s=t1")
    neighbour = facts("t1", "DeckServer", provided=True, actor="ns=2;s=t1/Deck")
    found = candidates(D, cell(T1N, own, neighbour), T1N.ref)
    assert refs(found) == ["t1/DeckServer"]


def test_the_same_actor_node_id_on_another_server_is_another_actor() -> None:
    """Two turntables built alike share NodeIds: the other one's WEST_SERVER is a candidate."""
    east = facts("t1", "EAST_CLIENT", provided=False, actor="ns=3;s=Turntable/Controller")
    west = facts("t2", "WEST_SERVER", provided=True, actor="ns=3;s=Turntable/Controller")
    assert refs(candidates(D, cell(east, west), east.ref)) == ["t2/WEST_SERVER"]


def test_unknown_actor_excludes_nothing() -> None:
    """Without the actor's NodeId from discovery, providers of the same server stay candidates."""
    consumer = Facts(Ref("t1", "IN"), endpoint("t1"), "ns=2;s=in", SYNC, provided=False)
    provider = Facts(Ref("t1", "OUT"), endpoint("t1"), "ns=2;s=out", SYNC, provided=True)
    assert refs(candidates(D, cell(consumer, provider), consumer.ref)) == ["t1/OUT"]


def test_a_full_provider_is_left_out() -> None:
    """An exclusive provider that another consumer uses has no room and is not offered."""
    a = cell(T1N, T1S, P1, P2, wires={T1S.ref: (P1.remote,)})
    assert refs(candidates(D, a, T1N.ref)) == ["p2/SyncServer"]


def test_a_provider_the_consumer_already_uses_has_room_for_it() -> None:
    """The consumer's own exclusive provider is offered, with its room not counting the consumer."""
    a = cell(T1N, P1, P2, wires={T1N.ref: (P1.remote,)})
    found = candidates(D, a, T1N.ref)
    assert found == (Candidate(P1.ref, SYNC, 1, True), Candidate(P2.ref, SYNC, 1, True))


def test_free_is_capacity_minus_the_consumers_that_use_it() -> None:
    """Room left is MaxWirings minus the requiring sides that list a wire to the provider."""
    shared = facts("p3", "SyncServer", provided=True, max_wirings=3)
    t2 = facts("t2", "NORTH_CLIENT", provided=False)
    a = cell(T1N, T1S, t2, shared, wires={T1S.ref: (shared.remote,), t2.ref: (shared.remote,)})
    [found] = candidates(spec("t1", "t2", "p3"), a, T1N.ref)
    assert found.free == 1
    assert capacity(D, a, shared.ref) == 3
    assert len(a.consumers(shared.ref)) == 2


def test_the_specs_max_consumers_overrides_max_wirings() -> None:
    """A maxConsumers override is the capacity: a provider limited to one, used, is full."""
    shared = facts("p3", "SyncServer", provided=True, max_wirings=4)
    a = cell(T1N, T1S, shared, wires={T1S.ref: (shared.remote,)})
    assert candidates(spec("t1", "p3"), a, T1N.ref)[0].free == 3
    limited = spec("t1", "p3", max_consumers={shared.ref: 1})
    assert candidates(limited, a, T1N.ref) == ()


def test_providers_on_a_down_server_are_left_out() -> None:
    """Nothing on a server that does not answer is offered: it can be neither checked nor called."""
    a = cell(T1N, P1, P2, down=frozenset({"p1"}))
    assert refs(candidates(D, a, T1N.ref)) == ["p2/SyncServer"]


def test_a_provided_or_unknown_capability_has_no_candidates() -> None:
    """Only a required capability of the cell gets candidates."""
    a = cell(T1N, P1, P2)
    assert candidates(D, a, P1.ref) == ()
    assert candidates(D, a, Ref("t1", "NOPE")) == ()


def test_one_index_answers_for_many_consumers() -> None:
    """The index built once gives each consumer the answer ``candidates`` gives it alone."""
    a = cell(T1N, T1S, P1, P2, wires={T1S.ref: (P1.remote,)})
    index = candidate_index(D, a)
    for consumer in (T1N.ref, T1S.ref, P1.ref):
        assert index.candidates(consumer) == candidates(D, a, consumer)
    assert refs(index.candidates(T1S.ref)) == ["p1/SyncServer", "p2/SyncServer"]


def test_two_thousand_servers_are_answered_by_one_index() -> None:
    """A cell of 2,000 servers: one index answers every unwired consumer with every other
    turntable's free side and every plotter (its speed is measured in bench/planner.py)."""
    items: list[Facts] = []
    for i in range(1000):
        items.append(facts(f"t{i}", "EAST_CLIENT", provided=False, actor="ns=3;s=Controller"))
        items.append(facts(f"t{i}", "WEST_SERVER", provided=True, actor="ns=3;s=Controller"))
        items.append(facts(f"p{i}", "SyncServer", provided=True, max_wirings=1))
    a = cell(*items)
    d = spec(*{f.ref.server for f in items})
    index = candidate_index(d, a)
    answers = [index.candidates(f.ref) for f in items if not f.provided]
    assert all(len(found) == 1999 for found in answers)


# ------------------------------------------------------------------------- properties

SERVERS = ("a", "b", "c")
ACTORS = ("ns=2;s=x", "ns=2;s=y")
TYPES = (SYNC, SYNC, LEGACY, OTHER)


@dataclass(frozen=True)
class Scenario:
    desired: Desired
    actual: Actual


@st.composite
def scenarios(draw: st.DrawFn) -> Scenario:
    items: list[Facts] = []
    for server in SERVERS:
        for i in range(draw(st.integers(0, 4))):
            provided = draw(st.booleans())
            items.append(
                facts(
                    server,
                    f"{'P' if provided else 'R'}{i}",
                    provided=provided,
                    type_=draw(st.sampled_from(TYPES)),
                    max_wirings=draw(st.sampled_from([None, 1, 1, 2])) if provided else None,
                    actor=draw(st.sampled_from(ACTORS)),
                )
            )
    providers = [f for f in items if f.provided]
    wires: dict[Ref, tuple[Remote, ...]] = {}
    for f in items:
        if not f.provided and bool(providers) and draw(st.booleans()):
            wires[f.ref] = (draw(st.sampled_from(providers)).remote,)
    compatible = {LEGACY: frozenset({SYNC})} if draw(st.booleans()) else {}
    overrides: dict[Ref, int] = {}
    if bool(providers) and draw(st.booleans()):
        overrides[draw(st.sampled_from(providers)).ref] = draw(st.integers(1, 2))
    desired = spec(*SERVERS, compatible=compatible, max_consumers=overrides)
    down = frozenset(draw(st.sets(st.sampled_from(SERVERS), max_size=1)))
    return Scenario(desired, cell(*items, wires=wires, down=down))


def reference(d: Desired, a: Actual, consumer: Ref) -> list[Candidate]:
    """The rules read plainly: filter every capability, then sort."""
    me = a.capabilities.get(consumer)
    if me is None or me.provided:
        return []
    found = []
    for ref, f in a.capabilities.items():
        if not f.provided or ref.server in a.down:
            continue
        if not d.types_compatible(me.type, f.type):
            continue
        if ref.server == consumer.server and f.actor == me.actor:
            continue
        limit = capacity(d, a, ref)
        free = None if limit is None else limit - len(a.consumers(ref) - {consumer})
        if free is not None and free <= 0 and consumer not in a.consumers(ref):
            continue
        found.append(Candidate(ref, f.type, free, f.type == me.type))
    return sorted(
        found, key=lambda c: (not c.exact, c.free is not None, -(c.free or 0), c.provider)
    )


@settings(max_examples=300, deadline=None)
@given(scenarios())
def test_the_index_gives_what_the_rules_read_plainly_give(s: Scenario) -> None:
    """For every capability of a random cell, the index's answer equals filtering and sorting."""
    index = candidate_index(s.desired, s.actual)
    for ref in s.actual.capabilities:
        assert list(index.candidates(ref)) == reference(s.desired, s.actual, ref)


@settings(max_examples=200, deadline=None)
@given(scenarios())
def test_wiring_a_consumer_to_a_new_candidate_keeps_the_provider_within_capacity(
    s: Scenario,
) -> None:
    """A candidate the consumer does not use yet still has room once the consumer is wired to it."""
    for ref in s.actual.capabilities:
        for found in candidates(s.desired, s.actual, ref):
            if ref in s.actual.consumers(found.provider):
                continue
            provider = s.actual.capabilities[found.provider]
            wired = s.actual.with_wires(ref, (provider.remote,))
            limit = capacity(s.desired, wired, found.provider)
            assert limit is None or len(wired.consumers(found.provider)) <= limit
